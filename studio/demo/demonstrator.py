"""The seeded synthetic demonstrator: grasp trajectories -> raw glove samples -> Recordings.

One demonstration is made in three steps:

1. postures: the catalogue's pre-grasp and final postures, adapted to the operator (hand
   size, grip, joint bias, the operator's own way of doing this grasp) and to this one
   demonstration (small random differences), kept inside the hand's joint limits;
2. motion: a still phase, the motion from pre-grasp to final grasp with the operator's
   timing (profile, hesitation, per-joint lags, a bend of the joint path), a still phase;
3. glove: the true joint angles through the operator's CyberGlove (see
   :mod:`studio.demo.glove`) and back through the nominal sensor map with
   ``recording_from_raw``, exactly as an imported recording.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from studio.demo.glove import cyberglove18, simulate_glove
from studio.demo.grasps import OPEN_HAND, Grasp
from studio.demo.operators import DURATION_SPREAD, STREAM_DEMO, STREAM_STYLE, Operator, stream
from studio.demo.timing import joint_progress
from studio.gloves.sensor_map import SensorMap
from studio.hand.joints import JOINT_INDEX, JOINT_NAMES, N_JOINTS
from studio.recordings.from_glove import recording_from_raw
from studio.recordings.recording import Recording

FLEXION_JOINTS = np.array(
    [n.endswith(("_mcp", "_pip", "_dip", "_ip")) for n in JOINT_NAMES], dtype=bool
)
"""Mask, shape (20,): the flexion joints (the rest are abduction / thumb rotation)."""

STYLE_SD_DEG = 1.0
"""How much an operator's own way of doing one grasp differs from the catalogue [deg]."""
DEMO_SD_DEG = {"final": 3.5, "pregrasp": 3.0, "path_bend": 1.5}
"""Per-demonstration posture scatter [deg]."""
SIZE_FLEXION_GAIN = 1.0
"""Relative extra flexion per relative extra hand size, for grasps around an object."""
LIMIT_MARGIN_DEG = 5.0
"""True postures stay this far inside the joint limits."""


@lru_cache(maxsize=1)
def joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """Joint limits (lower, upper) [rad], each shape (20,): the hand spec's, shrunk by the
    margin (or the glove's measurable range where the hand spec is unavailable)."""
    try:
        from studio.hand.spec import DEFAULT_HAND
    except ImportError:  # the hand model not yet installed: the glove range only
        lower, upper = np.full(N_JOINTS, -0.45), np.full(N_JOINTS, 1.5)
    else:
        lower, upper = DEFAULT_HAND.limits()
    margin = np.radians(LIMIT_MARGIN_DEG)
    return lower + margin, upper - margin


def demo_postures(
    grasp: Grasp, operator: Operator, style: np.random.Generator, demo: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The pre-grasp and final posture of one demonstration.

    The catalogue postures are adapted in this order: the operator's grip (a tighter or
    looser flexion, and for grasps around an object more flexion for a bigger hand, which
    keeps the fingertips on the same object), the operator's joint bias, the operator's own
    way of doing this grasp, and this demonstration's scatter; then clipped to the limits.

    Args:
        grasp: the catalogue entry.
        operator: who demonstrates.
        style: the (operator, grasp) stream: this operator's own way of doing the grasp.
        demo: this demonstration's stream.

    Returns:
        (pregrasp, final) true joint angles [rad], each shape (20,).
    """
    open_hand = np.radians(OPEN_HAND)
    pre, final = grasp.pregrasp_posture, grasp.final_posture
    gain = operator.grip_gain
    if grasp.kind != "extension":
        gain *= 1.0 + SIZE_FLEXION_GAIN * (operator.hand_scale - 1.0)
    final = np.where(FLEXION_JOINTS, open_hand + gain * (final - open_hand), final)
    scatter = lambda rng, sd_deg: rng.normal(0.0, np.radians(sd_deg), N_JOINTS)  # noqa: E731
    final = final + operator.joint_bias + scatter(style, STYLE_SD_DEG)
    pre = pre + operator.joint_bias + scatter(style, STYLE_SD_DEG)
    final = final + scatter(demo, DEMO_SD_DEG["final"])
    pre = pre + scatter(demo, DEMO_SD_DEG["pregrasp"])
    reference = JOINT_INDEX["middle_abd"]  # the glove's reference finger stays on its line
    pre[reference] = final[reference] = 0.0
    lower, upper = joint_limits()
    return np.clip(pre, lower, upper), np.clip(final, lower, upper)


def demo_trajectory(
    grasp: Grasp, operator: Operator, style: np.random.Generator, demo: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Sample times and true joint angles of one demonstration.

    The true DIP joints move with their PIP joints (both postures hold DIP ~ coupled to PIP
    and the DIP starts a little later), as the glove's coupling rule assumes.

    Args:
        grasp: the catalogue entry.
        operator: who demonstrates.
        style: the (operator, grasp) stream.
        demo: this demonstration's stream.

    Returns:
        t: sample times [s], shape (n,), starting at a small offset (< 50 ms).
        q: true joint angles [rad], shape (n, 20), pre-grasp first, final grasp last.
        info: JSON-able description of this demonstration's timing.
    """
    pre, final = demo_postures(grasp, operator, style, demo)
    stretch = np.clip(np.exp(demo.normal(0.0, 0.08)), 1 - DURATION_SPREAD, 1 + DURATION_SPREAD)
    duration = operator.duration * float(stretch)
    hold_before, hold_after = demo.uniform(0.05, 0.15), demo.uniform(0.10, 0.20)
    t0 = round(float(demo.uniform(0.0, 0.04)), 3)
    n = int((hold_before + duration + hold_after) * operator.sample_rate) + 1
    t = t0 + np.arange(n) / operator.sample_rate
    u = (t - t0 - hold_before) / duration
    lags = np.clip(operator.joint_lags + demo.normal(0.0, 0.015, pre.size), 0.0, 0.5)
    depth, at, width = operator.hesitation
    hesitation = (
        float(np.clip(depth * demo.uniform(0.7, 1.1), 0.0, 0.95)),
        float(np.clip(at + demo.normal(0.0, 0.05), 0.2, 0.8)),
        width,
    )
    s = joint_progress(u, lags, operator.profile, operator.profile_parameter, hesitation)
    bend = operator.path_bend + demo.normal(0.0, np.radians(DEMO_SD_DEG["path_bend"]), pre.size)
    bend[JOINT_INDEX["middle_abd"]] = 0.0
    q = pre + s * (final - pre) + bend * np.sin(np.pi * s)
    lower, upper = joint_limits()
    info = {
        "duration_s": round(duration, 4),
        "hold_before_s": round(float(hold_before), 4),
        "hold_after_s": round(float(hold_after), 4),
        "hesitation_depth": round(hesitation[0], 4),
    }
    return t, np.clip(q, lower, upper), info


def demonstrate(
    seed: int,
    grasp: Grasp,
    operator: Operator,
    operator_index: int,
    demo_index: int,
    sensor_map: SensorMap | None = None,
) -> Recording:
    """One demonstration of ``grasp`` by ``operator``, as a Recording imported from raw
    glove samples.

    Args:
        seed: the dataset's seed.
        grasp: the catalogue entry (its ``number`` keys the random streams).
        operator: who demonstrates.
        operator_index: the operator's 0-based index (keys the random streams).
        demo_index: 0-based index of this demonstration of this grasp by this operator.
        sensor_map: the glove's nominal map (default: CyberGlove 18).

    Returns:
        The Recording: ``raw`` holds the integer glove counts, ``q`` the joint angles the
        nominal map gives for them, ``extra`` the generator's parameters.
    """
    sensor_map = sensor_map or cyberglove18()
    style = stream(seed, STREAM_STYLE, operator_index, grasp.number)
    demo = stream(seed, STREAM_DEMO, operator_index, grasp.number, demo_index)
    t, q_true, info = demo_trajectory(grasp, operator, style, demo)
    raw = simulate_glove(q_true, operator, sensor_map, demo)
    extra = {
        "generator": "studio.demo",
        "seed": int(seed),
        "grasp_number": grasp.number,
        "grasp_title": grasp.title,
        "object": grasp.object.kind,
        "operator": operator.summary(),
        "demo": info,
    }
    return recording_from_raw(
        t,
        raw,
        sensor_map,
        label=grasp.label,
        subject=operator.name,
        demo_index=demo_index,
        hand_scale=operator.hand_scale,
        source=f"demo:seed={seed}",
        extra=extra,
    )
