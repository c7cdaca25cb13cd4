"""The outcome of :func:`studio.sim.replay.replay`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from studio.hand.joints import FINGERS, finger_joint_indices
from studio.sim.placement import ObjectPlacement


@dataclass(frozen=True)
class ReplayResult:
    """A replayed grasp: the simulated motion and each finger's contact.

    Signed distances are negative when a finger penetrates the object.

    Attributes:
        t: simulation times [s], shape (m,), from the trajectory's first time.
        q: simulated joint angles [rad], shape (m, 20), JOINT_NAMES order.
        q_target: the joint targets actually commanded [rad], shape (m, 20) (a held
            joint's target is its angle when it was frozen).
        contact_time: per finger, the time it first touched [s], or None if it never did.
        distance_at_contact: per finger, its exact signed distance to the object at that
            moment (``mj_geomDistance``, min over its geoms) [m], or None.
        distance_at_end: per finger, its signed distance at the end [m] (capped at 0.05).
        reported_distance: least finger-object contact distance MuJoCo reported per step
            [m], shape (m, 5) in FINGERS order; NaN where none was within the margin.
        placement: where the object was.
        mode: ``"actuated"`` or ``"kinematic"``.
        joint_hold_time: per joint, when it was frozen because a link it moves touched [s],
            shape (20,), NaN where it never was.
    """

    t: np.ndarray
    q: np.ndarray
    q_target: np.ndarray
    contact_time: dict[str, float | None]
    distance_at_contact: dict[str, float | None]
    distance_at_end: dict[str, float]
    reported_distance: np.ndarray
    placement: ObjectPlacement
    mode: str
    joint_hold_time: np.ndarray

    def hold_time(self, finger: str) -> float | None:
        """When all four joints of ``finger`` held (its distal phalanx touched) [s], or None."""
        times = self.joint_hold_time[finger_joint_indices(finger)]
        return None if np.isnan(times).any() else float(times.max())

    @property
    def touched(self) -> tuple[str, ...]:
        """The fingers that touched the object, in FINGERS order."""
        return tuple(f for f in FINGERS if self.contact_time[f] is not None)

    @property
    def all_touched(self) -> bool:
        """Whether every finger touched."""
        return len(self.touched) == len(FINGERS)

    def max_penetration(self) -> dict[str, float]:
        """Deepest penetration per finger over the whole replay [m] (0 if never inside),
        from the contact distances MuJoCo reported at every step."""
        deepest = np.nanmin(
            np.where(np.isnan(self.reported_distance), np.inf, self.reported_distance), axis=0
        )
        return {f: float(max(0.0, -d)) for f, d in zip(FINGERS, deepest, strict=True)}

    def hold_drift(self) -> dict[str, float | None]:
        """Per joint group of a finger, the largest change of a joint after it was frozen
        [rad]: per finger the worst of its held joints (None: none of them held)."""
        out: dict[str, float | None] = {}
        for f in FINGERS:
            drifts = []
            for j in finger_joint_indices(f):
                since = self.joint_hold_time[j]
                if np.isnan(since):
                    continue
                after = self.q[self.t >= since, j]
                drifts.append(float(np.abs(after - after[0]).max()))
            out[f] = max(drifts) if drifts else None
        return out

    def tracking_error(self) -> float:
        """Largest |simulated - commanded| angle of the joints not yet frozen [rad]."""
        since = np.where(np.isnan(self.joint_hold_time), np.inf, self.joint_hold_time)
        free = self.t[:, None] < since[None, :]
        error = np.abs(self.q - self.q_target)[free]
        return float(error.max()) if error.size else 0.0
