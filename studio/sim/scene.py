"""One MuJoCo scene: the generated hand (palm fixed at the origin) and one static object.

The hand comes from the one definition, :func:`studio.hand.mjcf_from_spec`; the object's
static body (:func:`studio.sim.objects.object_body_mjcf`) is added to its worldbody at the
object's pose in the hand base frame (= the world frame: the palm sits at the origin), and
the scene settings below are applied through ``mujoco.MjSpec`` before compiling.

Scene choices:

* gravity is off: the palm is welded to the world and the paper's simulation imitates
  kinematics, so gravity would only make the fingers sag against their actuators;
* timestep 1 ms (``implicitfast``, as in the hand MJCF): a fingertip closing at 0.2 m/s
  moves 0.2 mm per step, far below the 2-3 mm contact tolerances;
* the position actuators keep the spec's stiffness unless ``actuator_kp`` is given; an
  actuator damping ``actuator_kv`` can be added (MuJoCo ``biasprm[2] = -kv``);
* the object's geoms get ``margin = touch_margin`` (default 0): MuJoCo reports a hand-object
  contact, with its signed distance, once the geoms are closer than that. In MuJoCo 4.0 a
  reported contact is also active (pushes) within the margin, ``gap`` does not change
  that (checked on 4.0.1), so keep the margin 0 when simulating dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco  # type: ignore[import-untyped]
import numpy as np

from studio.errors import ParameterError
from studio.hand.generate import mjcf_from_spec
from studio.hand.joints import FINGER_JOINTS, FINGERS, JOINT_NAMES
from studio.hand.spec import DEFAULT_HAND, HandSpec
from studio.objects.catalogue import GraspObject
from studio.sim.objects import OBJECT_BODY, object_body_mjcf

DEFAULT_TIMESTEP = 0.001
"""Simulation timestep [s]."""
DEFAULT_TOUCH_MARGIN = 0.0
"""Distance [m] below which MuJoCo reports (and, with dynamics, resolves) a contact."""
DISTANCE_CAP = 0.05
"""Signed distances are computed up to this value [m]; farther pairs report the cap."""


@dataclass
class Scene:
    """A compiled hand + object scene and the index maps the replay needs.

    Attributes:
        model: the compiled ``mujoco.MjModel``.
        data: its ``mujoco.MjData``.
        obj: the object in the scene.
        qpos_index: ``qpos`` address of each joint, in JOINT_NAMES order, shape (20,).
        dof_index: ``qvel`` address of each joint, shape (20,).
        actuator_index: actuator id driving each joint, shape (20,).
        finger_of_geom: finger index (FINGERS order) of every geom, -1 for the palm and the
            object, shape (ngeom,).
        link_of_geom: position of a finger geom's link in its chain (0 the knuckle, 1-3 the
            phalanges, proximal to distal), -1 for the palm and the object, shape (ngeom,).
        object_geoms: geom ids of the object's parts, shape (k,).
        hand_geoms: geom ids of the hand, palm included, shape (21,).
        object_body: body id of the object.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    obj: GraspObject
    qpos_index: np.ndarray
    dof_index: np.ndarray
    actuator_index: np.ndarray
    finger_of_geom: np.ndarray
    link_of_geom: np.ndarray
    object_geoms: np.ndarray
    hand_geoms: np.ndarray
    object_body: int

    def set_q(self, q) -> None:
        """Set the joint angles [rad], shape (20,), zero velocities, and run the kinematics
        and collision detection (``mj_fwdPosition``)."""
        self.data.qpos[self.qpos_index] = np.asarray(q, dtype=float)
        self.data.qvel[:] = 0.0
        mujoco.mj_fwdPosition(self.model, self.data)

    def q(self) -> np.ndarray:
        """Current joint angles [rad], shape (20,), in JOINT_NAMES order."""
        return self.data.qpos[self.qpos_index].copy()

    def set_object_pose(self, position, wxyz) -> None:
        """Move the (static) object to ``position`` [m], shape (3,), orientation ``wxyz``."""
        self.model.body_pos[self.object_body] = np.asarray(position, dtype=float)
        self.model.body_quat[self.object_body] = np.asarray(wxyz, dtype=float)
        mujoco.mj_fwdPosition(self.model, self.data)

    def geom_distance(self, geom: int, distmax: float = DISTANCE_CAP) -> float:
        """Smallest signed distance [m] from one geom to the object (negative: penetration)."""
        return min(
            mujoco.mj_geomDistance(self.model, self.data, int(geom), int(g), distmax, None)
            for g in self.object_geoms
        )

    def finger_distances(self, distmax: float = DISTANCE_CAP) -> np.ndarray:
        """Signed distance [m] from each finger (all its geoms) to the object, shape (5,).

        Uses ``mj_geomDistance`` on the current kinematics; values are capped at ``distmax``.
        """
        out = np.full(len(FINGERS), distmax)
        for geom in self.hand_geoms:
            finger = self.finger_of_geom[geom]
            if finger >= 0:
                out[finger] = min(out[finger], self.geom_distance(geom, distmax))
        return out

    def hand_clearance(self, distmax: float = DISTANCE_CAP) -> float:
        """Smallest signed distance [m] from any hand geom (palm included) to the object."""
        return min(self.geom_distance(g, distmax) for g in self.hand_geoms)


def _named_ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names) -> np.ndarray:
    return np.array([mujoco.mj_name2id(model, kind, name) for name in names], dtype=int)


def scene_mjcf(
    obj: GraspObject, position, wxyz, *, spec: HandSpec = DEFAULT_HAND, hand_scale: float = 1.0
) -> str:
    """The hand's generated MJCF with the object's static body added to its worldbody.

    Args:
        obj: the object.
        position: object frame origin in the hand base frame [m], shape (3,).
        wxyz: object frame orientation, unit quaternion (w, x, y, z).
        spec: the hand definition.
        hand_scale: hand-size factor applied to ``spec``.

    Returns:
        MJCF XML text (the hand's options and actuators as generated; :func:`build_scene`
        applies the scene settings on top).
    """
    hand = mjcf_from_spec(spec.scaled(hand_scale))
    if hand.count("  </worldbody>") != 1:
        raise ParameterError("the hand MJCF must have exactly one worldbody")
    return hand.replace("  </worldbody>", object_body_mjcf(obj, position, wxyz) + "  </worldbody>")


def build_scene(
    obj: GraspObject,
    position,
    wxyz,
    *,
    spec: HandSpec = DEFAULT_HAND,
    hand_scale: float = 1.0,
    timestep: float = DEFAULT_TIMESTEP,
    actuator_kp: float | None = None,
    actuator_kv: float = 0.0,
    touch_margin: float = DEFAULT_TOUCH_MARGIN,
) -> Scene:
    """Compose the hand and the object into one compiled scene.

    Args:
        obj: the object (kind and dimensions [m]).
        position: object frame origin in the hand base frame [m], shape (3,).
        wxyz: object frame orientation in the hand base frame, unit quaternion (w, x, y, z).
        spec: the hand definition.
        hand_scale: hand-size factor applied to ``spec`` (the object keeps its size).
        timestep: simulation timestep [s].
        actuator_kp: position-actuator stiffness [N m / rad]; None keeps the spec's.
        actuator_kv: position-actuator damping [N m s / rad] added to the joint damping.
        touch_margin: distance [m] up to which hand-object contacts are reported.

    Returns:
        The :class:`Scene`, with ``mj_fwdPosition`` run at q = 0.
    """
    root = mujoco.MjSpec.from_string(
        scene_mjcf(obj, position, wxyz, spec=spec, hand_scale=hand_scale)
    )
    root.option.gravity = [0.0, 0.0, 0.0]
    root.option.timestep = float(timestep)
    for actuator in root.actuators:
        kp = float(actuator.gainprm[0]) if actuator_kp is None else float(actuator_kp)
        actuator.gainprm[0] = kp
        actuator.biasprm[1] = -kp
        actuator.biasprm[2] = -float(actuator_kv)
    for geom in root.body(OBJECT_BODY).geoms:
        geom.margin = float(touch_margin)
    model = root.compile()
    data = mujoco.MjData(model)

    geom_body = model.geom_bodyid
    object_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    finger_of_body, link_of_body = np.full(model.nbody, -1), np.full(model.nbody, -1)
    for f, finger in enumerate(FINGERS):
        joints = _named_ids(model, mujoco.mjtObj.mjOBJ_JOINT, FINGER_JOINTS[finger])
        finger_of_body[model.jnt_bodyid[joints]] = f
        link_of_body[model.jnt_bodyid[joints]] = np.arange(len(joints))
    joint_ids = _named_ids(model, mujoco.mjtObj.mjOBJ_JOINT, JOINT_NAMES)
    actuators = _named_ids(model, mujoco.mjtObj.mjOBJ_ACTUATOR, JOINT_NAMES)
    scene = Scene(
        model=model,
        data=data,
        obj=obj,
        qpos_index=model.jnt_qposadr[joint_ids].copy(),
        dof_index=model.jnt_dofadr[joint_ids].copy(),
        actuator_index=actuators,
        finger_of_geom=finger_of_body[geom_body],
        link_of_geom=link_of_body[geom_body],
        object_geoms=np.flatnonzero(geom_body == object_body),
        hand_geoms=np.flatnonzero(geom_body != object_body),
        object_body=object_body,
    )
    mujoco.mj_fwdPosition(model, data)
    return scene
