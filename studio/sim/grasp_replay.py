"""From a learned grasp primitive to a simulated grasp: TS fingertip targets at a speed
factor, forward or backward, TS inverse kinematics, and MuJoCo until the fingers touch.

Normalised time 1..N of a primitive maps to real time through the mean duration of its
demonstrations: at speed factor s the motion lasts ``duration / s``. Backward ("open the
hand") evaluates the models from N down to 1; it is not simulated against the object (the
hand starts in the grasp and moves away from it), so it reports no contacts.

The object comes from the grasp-to-object table (:mod:`studio.objects`): the primitive's own
label, or the entry named by ``object_label`` (``--object``). A forward simulated replay of
a grasp that has no entry, with no ``object_label``, raises
:class:`~studio.objects.MissingObjectError` listing the valid labels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from studio.errors import ParameterError
from studio.hand.joints import FINGERS
from studio.objects.catalogue import catalogue, missing_object
from studio.primitives.normalise import step_times
from studio.primitives.primitive import GraspPrimitive

SPEED_RANGE = (0.25, 4.0)
PLAYBACK_RATE_HZ = 100.0


def playback_times(
    n_steps: int,
    duration: float,
    speed: float = 1.0,
    reverse: bool = False,
    rate_hz: float = PLAYBACK_RATE_HZ,
) -> tuple[np.ndarray, np.ndarray]:
    """Real times [s] and the normalised model times (1..N) they evaluate.

    Args:
        n_steps: N of the primitive.
        duration: duration of the motion at speed 1 [s].
        speed: speed factor s in [0.25, 4] (2 = twice as fast, half the duration).
        reverse: evaluate backwards (the hand opens).
        rate_hz: playback rate [Hz].

    Returns:
        t_real shape (m,) from 0 to duration / s, and t_model shape (m,).
    """
    lo, hi = SPEED_RANGE
    if not (lo <= speed <= hi):
        raise ParameterError(f"speed factor must be within [{lo}, {hi}], got {speed}")
    if not (np.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration must be > 0 s, got {duration}")
    length = duration / speed
    m = max(2, int(round(length * rate_hz)) + 1)
    t_real = np.linspace(0.0, length, m)
    u = t_real / length
    steps = step_times(n_steps)
    t_model = steps[0] + (steps[-1] - steps[0]) * (1.0 - u if reverse else u)
    return t_real, t_model


@dataclass
class GraspReplay:
    """A primitive played on the hand.

    Attributes:
        t: times [s], shape (m,) (with an object: the motion, then the closing until contact).
        motion_s: duration of the primitive's motion [s] (the demonstrations' mean / speed).
        q: joint trajectory [rad], shape (m, 20) (simulated when an object was used).
        targets: fingertip targets of the TS model [m], shape (5, m, 3).
        ik_error_mm: mean fingertip error of the inverse kinematics [mm].
        contact_time: per finger, when it touched the object [s] (None: never / not simulated).
        touched: fingers that touched.
        object_label: catalogue grasp whose object and placement were used ('' if none).
    """

    t: np.ndarray
    q: np.ndarray
    targets: np.ndarray
    ik_error_mm: float
    motion_s: float = 0.0
    contact_time: dict[str, float | None] = field(default_factory=dict)
    touched: tuple[str, ...] = ()
    object_label: str = ""

    def to_dict(self) -> dict:
        return {
            "motion_s": self.motion_s,
            "duration_s": float(self.t[-1] - self.t[0]),
            "samples": int(self.t.size),
            "ik_error_mm": self.ik_error_mm,
            "object": self.object_label,
            "contact_time_s": self.contact_time,
            "touched": list(self.touched),
        }


def _object_label(grasp: str, object_label: str | None, needed: bool) -> str:
    """The table label whose object a replay uses ('' for none: not simulated)."""
    table = catalogue()
    if object_label is not None:
        return table.object_for(grasp, object_label).label
    if grasp in table.grasps:
        return grasp
    if needed:
        raise missing_object(grasp, table.labels)
    return ""


def replay_primitive(
    prim: GraspPrimitive,
    speed: float = 1.0,
    reverse: bool = False,
    object_label: str | None = None,
    simulate: bool = True,
) -> GraspReplay:
    """Play a primitive: TS targets -> TS IK -> (forward) MuJoCo until contact.

    Args:
        prim: a fitted grasp primitive.
        speed: speed factor in [0.25, 4].
        reverse: play backwards (open the hand; never simulated against the object).
        object_label: label of the grasp-to-object table whose object to grasp, placed as
            in that grasp (default: the primitive's own label).
        simulate: run MuJoCo (forward only).

    Raises:
        ParameterError: ``object_label`` is not a label of the table.
        MissingObjectError: a forward simulated replay of a grasp without an entry in the
            table and no ``object_label`` (the message asks for ``--object``).
    """
    from studio.ik import TSInverseKinematics
    from studio.sim.replay import replay

    label = _object_label(prim.label, object_label, needed=simulate and not reverse)

    t_real, t_model = playback_times(prim.n_steps, prim.duration_, speed, reverse)
    targets = prim.fingertips(t_model)
    guesses = prim.joint_angles(t_model)
    samples = prim.joint_angles(np.linspace(1.0, prim.n_steps, 4 * prim.n_steps))
    ik = TSInverseKinematics().fit(samples).solve(targets, guesses)
    result = GraspReplay(t_real, ik.q, targets, 1e3 * ik.mean_error, float(t_real[-1]))
    if not (simulate and label and not reverse):
        result.contact_time = {f: None for f in FINGERS}
        result.object_label = label if (simulate and label) else ""
        return result
    sim = replay(ik.q, t_real, label, close_until_contact=True)
    result.t, result.q = sim.t, sim.q
    result.contact_time = dict(sim.contact_time)
    result.touched = tuple(sim.touched)
    result.object_label = label
    return result
