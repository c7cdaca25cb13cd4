"""Joint-target trajectories for the replay: interpolation, approach motions, closing.

"Closing" is how the paper's grasp motions "continue until all fingers establish contact":
the flexion joints (long-finger MCP, PIP, DIP; thumb MCP, IP) keep flexing towards their
upper limits at a closing speed while the abduction joints and the thumb's CMC rotation /
abduction hold still (:data:`FLEXION`). Flexing moves each fingertip pad along its normal,
into the object; continuing a trajectory's last velocity (``"extrapolate"``) is offered too.
"""

from __future__ import annotations

import numpy as np

from studio.errors import ParameterError, choices
from studio.hand.joints import JOINT_NAMES, N_JOINTS
from studio.hand.spec import DEFAULT_HAND
from studio.objects.catalogue import Grasp, grasp_by_label

FLEXION = np.array(
    [not (name.endswith("_abd") or name == "thumb_rot") for name in JOINT_NAMES], dtype=float
)
"""1 for the flexion joints, 0 for abduction and the thumb's CMC rotation, shape (20,)."""
CLOSING_MODES = ("flex", "extrapolate")


def check_trajectory(q_traj, t) -> tuple[np.ndarray, np.ndarray]:
    """Validate joint targets [rad] (n, 20) at strictly increasing times [s] (n,)."""
    q = np.asarray(q_traj, dtype=float)
    times = np.asarray(t, dtype=float)
    if q.ndim != 2 or q.shape[1] != N_JOINTS or q.shape[0] < 2:
        raise ParameterError(f"q_traj must have shape (n >= 2, {N_JOINTS}) [rad]; got {q.shape}")
    if times.shape != (q.shape[0],):
        raise ParameterError(f"t must have shape ({q.shape[0]},) [s]; got {times.shape}")
    if not (np.isfinite(q).all() and np.isfinite(times).all()):
        raise ParameterError("q_traj and t must be finite")
    if np.any(np.diff(times) <= 0.0):
        raise ParameterError("t must be strictly increasing")
    return q, times


def interpolate(q_traj: np.ndarray, t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of joint targets, all joints and samples at once.

    Args:
        q_traj: joint targets [rad], shape (n, 20).
        t: their times [s], shape (n,), strictly increasing.
        times: query times [s], shape (m,); clamped to [t[0], t[-1]].

    Returns:
        Targets [rad], shape (m, 20).
    """
    clamped = np.clip(times, t[0], t[-1])
    right = np.clip(np.searchsorted(t, clamped, side="right"), 1, len(t) - 1)
    share = ((clamped - t[right - 1]) / (t[right] - t[right - 1]))[:, None]
    return (1.0 - share) * q_traj[right - 1] + share * q_traj[right]


def closing_velocity(q_traj: np.ndarray, t: np.ndarray, mode: str, speed: float) -> np.ndarray:
    """Joint velocity [rad/s], shape (20,), with which targets continue after ``t[-1]``.

    Args:
        q_traj: joint targets [rad], shape (n, 20).
        t: their times [s], shape (n,).
        mode: ``"flex"`` (flexion joints at ``speed``, the others held) or
            ``"extrapolate"`` (the last segment's velocity).
        speed: closing speed of each flexion joint for ``"flex"`` [rad/s].
    """
    if mode == "flex":
        return speed * FLEXION
    if mode == "extrapolate":
        return (q_traj[-1] - q_traj[-2]) / (t[-1] - t[-2])
    raise ParameterError(f"unknown closing mode {mode!r}; valid modes: {choices(CLOSING_MODES)}")


def minimum_jerk(share: np.ndarray) -> np.ndarray:
    """The minimum-jerk time profile 10 s^3 - 15 s^4 + 6 s^5 of a share s in [0, 1]."""
    s = np.clip(share, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def approach_trajectory(
    grasp: Grasp | str,
    duration: float = 0.8,
    n_samples: int = 81,
    closing: float = 0.0,
    closing_time: float = 0.3,
) -> tuple[np.ndarray, np.ndarray]:
    """The catalogue's pre-grasp -> final posture motion, optionally closing further.

    Args:
        grasp: a catalogue grasp or its label.
        duration: time of the pre-grasp -> final motion [s] (minimum-jerk profile).
        n_samples: samples of that motion.
        closing: extra flexion [rad] added to the flexion joints after the final posture
            (the paper's "continue until contact"), clipped to the joint limits.
        closing_time: time over which that extra flexion is added [s] (constant speed).

    Returns:
        Joint targets [rad] (m, 20) and their times [s] (m,) from 0, in the argument order
        of :func:`studio.sim.replay.replay`: ``replay(*approach_trajectory(g), g)``.
    """
    grasp = grasp_by_label(grasp) if isinstance(grasp, str) else grasp
    share = np.linspace(0.0, 1.0, n_samples)
    start, final = grasp.pregrasp_posture, grasp.final_posture
    q = start + minimum_jerk(share)[:, None] * (final - start)
    t = duration * share
    if closing > 0.0:
        extra = np.linspace(0.0, 1.0, max(2, int(round(n_samples * closing_time / duration))))[1:]
        lower, upper = DEFAULT_HAND.limits()
        q = np.vstack([q, np.clip(final + closing * extra[:, None] * FLEXION, lower, upper)])
        t = np.concatenate([t, duration + closing_time * extra])
    return q, t
