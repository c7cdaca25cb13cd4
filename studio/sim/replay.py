"""Replay a grasp on the simulated hand until each finger touches the object.

Contact logic (paper, section 2.2: "the grasp motions continue until all fingers establish
contact with the object"), per finger and link: a finger follows its joint targets until
MuJoCo reports a contact between one of its links (knuckle, phalanges) and the object with
signed distance <= ``touch_distance`` (default 0: the geoms meet; contacts are reported from
that distance on, see :mod:`studio.sim.scene`). That is the finger's contact time. From that
step on the joints that move the touching link (those from the finger's base up to that
link) are frozen at their angles of that moment, and the joints beyond it go on: a finger
whose proximal phalanx meets a cylinder first keeps curling its middle and distal phalanges
round it, as a hand does, instead of stopping on top of it. A finger *holds* (all four
targets frozen) once its distal phalanx touched; its remaining free joints also stop
counting once their targets reached the joint limit. With ``close_until_contact`` the
targets continue past the trajectory's last sample (see :mod:`studio.sim.trajectory`:
flexion at ``closing_speed`` or the last velocity) until every finger holds (or its free
joints are at their limits) or ``timeout`` passed; the result always covers the
trajectory's time span and ends ``settle_time`` after that (or after the timeout). A finger
already touching at the first sample holds from the start.

Modes:

* ``"actuated"`` (default): MuJoCo dynamics with the hand's position actuators (gravity
  off); per step ``mj_step1`` (kinematics + collision at the current state), contact check
  and freezing, ``ctrl`` set, ``mj_step2``. A finger that touches is already pushed back
  by the contact; holding its targets stops it pressing on.
* ``"kinematic"``: ``qpos`` is set to the targets each step, ``mj_fwdPosition`` finds the
  contacts; no dynamics, the held posture is exact.
"""

from __future__ import annotations

from functools import lru_cache

import mujoco  # type: ignore[import-untyped]
import numpy as np

from studio.errors import ParameterError, choices
from studio.hand.joints import FINGERS, finger_joint_indices
from studio.objects.catalogue import Grasp, GraspObject, grasp_by_label
from studio.sim.placement import ObjectPlacement, place_object
from studio.sim.replay_result import ReplayResult
from studio.sim.scene import DEFAULT_TIMESTEP, DEFAULT_TOUCH_MARGIN, Scene, build_scene
from studio.sim.trajectory import check_trajectory, closing_velocity, interpolate

MODES = ("actuated", "kinematic")
TOUCH_DISTANCE = 0.0
"""A finger touches when a geom of it is this close to the object [m] (0: at contact)."""
_FINGER_COLUMNS = np.array([finger_joint_indices(f) for f in FINGERS])  # (5, 4)


@lru_cache(maxsize=64)
def _placement(label: str, hand_scale: float) -> ObjectPlacement:
    return place_object(label, hand_scale=hand_scale)


def cached_placement(label: str, hand_scale: float = 1.0) -> ObjectPlacement:
    """:func:`place_object` with the default settings, computed once per grasp and scale."""
    return _placement(str(label), float(hand_scale))


def _resolve(target, placement, hand_scale) -> tuple[GraspObject, ObjectPlacement]:
    if isinstance(target, GraspObject):
        if placement is None:
            raise ParameterError("replaying on a bare GraspObject needs a placement")
        return target, placement
    grasp = grasp_by_label(target) if isinstance(target, str) else target
    if not isinstance(grasp, Grasp):
        raise ParameterError(
            f"grasp must be a label, Grasp or GraspObject; got {type(target).__name__}"
        )
    return grasp.object, placement or cached_placement(grasp.label, float(hand_scale))


def _targets(
    q, t, lower, upper, dt, close, closing, speed, timeout, settle
) -> tuple[np.ndarray, np.ndarray]:
    """Simulation times (m,) and joint targets (m, 20), closing continued past t[-1]."""
    horizon = t[-1] + (timeout if close else 0.0) + settle
    times = t[0] + dt * np.arange(int(np.floor((horizon - t[0]) / dt + 1e-9)) + 1)
    targets = interpolate(q, t, times)
    if close:
        beyond = np.maximum(times - t[-1], 0.0)[:, None]
        targets = targets + beyond * closing_velocity(q, t, closing, speed)
    return times, np.clip(targets, lower, upper)


def _contact_distances(scene: Scene, object_mask: np.ndarray) -> np.ndarray:
    """Least reported contact distance [m] per finger and link (inf: no contact reported),
    shape (5, 4): links in chain order (knuckle, then the three phalanges)."""
    out = np.full((len(FINGERS), 4), np.inf)
    contact = scene.data.contact
    if scene.data.ncon == 0:
        return out
    geoms = contact.geom
    first_is_object = object_mask[geoms[:, 0]]
    hand = np.where(first_is_object, geoms[:, 1], geoms[:, 0])
    finger, link = scene.finger_of_geom[hand], scene.link_of_geom[hand]
    valid = (first_is_object ^ object_mask[geoms[:, 1]]) & (finger >= 0)
    np.minimum.at(out, (finger[valid], link[valid]), contact.dist[valid])
    return out


def replay(
    q_traj,
    t,
    grasp: str | Grasp | GraspObject,
    *,
    placement: ObjectPlacement | None = None,
    hand_scale: float = 1.0,
    mode: str = "actuated",
    timestep: float = DEFAULT_TIMESTEP,
    touch_distance: float = TOUCH_DISTANCE,
    close_until_contact: bool = False,
    closing: str = "flex",
    closing_speed: float = 1.0,
    timeout: float = 1.0,
    settle_time: float = 0.05,
    actuator_kp: float | None = None,
    actuator_kv: float = 0.0,
) -> ReplayResult:
    """Replay joint targets on the hand with the grasp's object, stopping fingers at contact.

    Args:
        q_traj: joint targets [rad], shape (n, 20), JOINT_NAMES order (clipped to limits).
        t: their times [s], shape (n,), strictly increasing.
        grasp: a catalogue label or :class:`Grasp` (its object, placed by
            :func:`place_object` unless ``placement`` is given), or a bare object with a
            ``placement``.
        placement: the object pose; default the grasp's cached placement.
        hand_scale: hand-size factor (the object keeps its size).
        mode: ``"actuated"`` or ``"kinematic"`` (module docstring).
        timestep: simulation timestep [s].
        touch_distance: a finger touches at this signed distance [m] or less (> 0 also
            makes MuJoCo push from that distance in the actuated mode).
        close_until_contact: continue closing after ``t[-1]`` until all fingers touched.
        closing: ``"flex"`` or ``"extrapolate"`` (:func:`studio.sim.trajectory.closing_velocity`).
        closing_speed: flexion speed of the ``"flex"`` closing [rad/s].
        timeout: longest closing after ``t[-1]`` [s].
        settle_time: simulated time after the last target (or after all fingers touched) [s].
        actuator_kp: position-actuator stiffness [N m / rad]; None keeps the hand's.
        actuator_kv: extra actuator damping [N m s / rad].

    Returns:
        The :class:`ReplayResult` (simulated trajectory, contact times and distances).
    """
    if mode not in MODES:
        raise ParameterError(f"unknown mode {mode!r}; valid modes: {choices(MODES)}")
    q, times_in = check_trajectory(q_traj, t)
    obj, placement = _resolve(grasp, placement, hand_scale)
    scene = build_scene(
        obj,
        placement.position,
        placement.wxyz,
        hand_scale=hand_scale,
        timestep=timestep,
        actuator_kp=actuator_kp,
        actuator_kv=actuator_kv,
        touch_margin=max(DEFAULT_TOUCH_MARGIN, touch_distance),
    )
    model, data = scene.model, scene.data
    lower, upper = model.actuator_ctrlrange[scene.actuator_index].T
    times, targets = _targets(
        q,
        times_in,
        lower,
        upper,
        model.opt.timestep,
        close_until_contact,
        closing,
        closing_speed,
        timeout,
        settle_time,
    )
    object_mask = np.zeros(model.ngeom, dtype=bool)
    object_mask[scene.object_geoms] = True

    n = len(times)
    q_sim, q_cmd = np.empty((n, len(lower))), np.empty((n, len(lower)))
    reported = np.empty((n, len(FINGERS)))
    held = np.zeros(len(lower), dtype=bool)
    hold = np.zeros(len(lower))
    held_since = np.full(len(lower), np.nan)
    at_limit = targets >= upper - 1e-12  # (n, 20): a free joint there has nowhere to go
    contact_time: list[float | None] = [None] * len(FINGERS)
    contact_distance: list[float | None] = [None] * len(FINGERS)
    scene.set_q(targets[0])
    data.ctrl[scene.actuator_index] = targets[0]
    end = n
    settle_steps = int(round(settle_time / model.opt.timestep))
    main_steps = int(np.searchsorted(times, times_in[-1], side="right"))
    for k in range(n):
        command = np.where(held, hold, targets[k])
        if mode == "kinematic":
            data.qpos[scene.qpos_index] = command
            mujoco.mj_fwdPosition(model, data)
        else:
            mujoco.mj_step1(model, data)
        links = _contact_distances(scene, object_mask)
        reported[k] = links.min(axis=1)
        current = data.qpos[scene.qpos_index]
        touching = links <= touch_distance  # (5, 4)
        if touching.any():
            first = [
                f for f in range(len(FINGERS)) if contact_time[f] is None and touching[f].any()
            ]
            if first:
                exact = scene.finger_distances()
                for f in first:
                    contact_time[f], contact_distance[f] = float(times[k]), float(exact[f])
            # freeze every joint that moves a touching link: the base up to that link
            reach = np.where(touching.any(axis=1), 3 - np.argmax(touching[:, ::-1], axis=1), -1)
            freeze = (np.arange(4)[None, :] <= reach[:, None]).ravel()
            columns = _FINGER_COLUMNS.ravel()[freeze]
            columns = columns[~held[columns]]
            if columns.size:
                held[columns] = True
                hold[columns] = current[columns]
                held_since[columns] = times[k]
                command = np.where(held, hold, targets[k])
        q_sim[k], q_cmd[k] = current, command
        if mode == "actuated":
            data.ctrl[scene.actuator_index] = command
            mujoco.mj_step2(model, data)
        done = all(
            contact_time[f] is not None and (held | at_limit[k])[_FINGER_COLUMNS[f]].all()
            for f in range(len(FINGERS))
        )
        if close_until_contact and done and end == n:  # all touched and wrapped: settle, stop
            end = min(n, max(k + 1 + settle_steps, main_steps))
        if k + 1 >= end:
            break
    stop = k + 1
    mujoco.mj_fwdPosition(model, data)
    return ReplayResult(
        t=times[:stop],
        q=q_sim[:stop],
        q_target=q_cmd[:stop],
        contact_time=dict(zip(FINGERS, contact_time, strict=True)),
        distance_at_contact=dict(zip(FINGERS, contact_distance, strict=True)),
        distance_at_end=dict(zip(FINGERS, map(float, scene.finger_distances()), strict=True)),
        reported_distance=np.where(np.isinf(reported[:stop]), np.nan, reported[:stop]),
        placement=placement,
        mode=mode,
        joint_hold_time=held_since,
    )
