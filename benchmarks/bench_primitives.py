"""Benchmark: refit of grasp primitives on the demo data (the studio's slider refit).

Run: ``.venv/bin/python benchmarks/bench_primitives.py`` (``--repeats N``, default 30).
Each of the 15 demo grasps is refitted from its first 10 demonstrations x 33 steps, c = 10,
fce: the whole primitive (fingertip and joint-angle models, ``combine="pooled"``) for every
grasp - the median over ``repeats`` refits, taken in interleaved rounds so that a burst of
load on the machine spreads over all grasps - with the overall median and maximum; then the
``combine="mean"`` / ``"nearest"`` refits (which add one fit per demonstration), and the
whole 15-grasp library. Normalisation and forward kinematics are done once up front, as the
studio caches them. Last, the modelling errors: training RMS on the 10 fitted
demonstrations and held-out RMS on the 2 further demonstrations of each grasp.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from studio.primitives import COMBINE_MODES, GraspPrimitive
from studio.primitives.library import KinematicsCache
from studio.primitives.normalise import normalised_demo, step_times
from studio.primitives.primitive import FINGER_JOINT_COLUMNS
from studio.recordings.dataset import load_dataset
from studio.spec import ModelSpec

DEMO = Path(__file__).resolve().parents[1] / "sessions" / "demo"
SPEC = ModelSpec(n_clusters=10, m=2.0, m_proj=2.0, method="fce", combine="pooled")
N_FIT = 10  # demonstrations fitted per grasp; the others are held out
N_STEPS = 33


def load_arrays() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Fingertips (D, 5, N, 3) and joint angles (D, N, 20) of every demo grasp."""
    kin = KinematicsCache()
    by_label: dict[str, list] = defaultdict(list)
    for rec in load_dataset(DEMO).recordings.values():
        by_label[rec.label].append(normalised_demo(rec, kin, N_STEPS))
    return {
        label: (np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs]))
        for label, pairs in sorted(by_label.items())
    }


def refit_medians(arrays, combine: str, repeats: int) -> dict[str, float]:
    """Median refit time [ms] of each grasp's primitive, in interleaved rounds."""
    times: dict[str, list[float]] = {label: [] for label in arrays}
    for label, (tips, q) in arrays.items():  # warm-up
        GraspPrimitive(label, SPEC.replace(combine=combine)).fit_arrays(tips[:N_FIT], q[:N_FIT])
    for _ in range(repeats):
        for label, (tips, q) in arrays.items():
            start = time.perf_counter()
            GraspPrimitive(label, SPEC.replace(combine=combine)).fit_arrays(tips[:N_FIT], q[:N_FIT])
            times[label].append(1e3 * (time.perf_counter() - start))
    return {label: float(np.median(t)) for label, t in times.items()}


def pooled_errors(prim: GraspPrimitive, tips: np.ndarray, q: np.ndarray) -> tuple[float, ...]:
    """Mean over fingers of training and held-out RMS: tips [mm], joints [deg]."""
    held_t = np.tile(step_times(N_STEPS), tips.shape[0] - N_FIT)
    held_tips = tips[N_FIT:].transpose(1, 0, 2, 3).reshape(5, -1, 3)
    held_q = q[N_FIT:][:, :, FINGER_JOINT_COLUMNS].transpose(2, 0, 1, 3).reshape(5, -1, 4)
    tip_model, joint_model = prim.fingertip_model_, prim.joint_model_
    return (
        1e3 * float(np.mean(tip_model.modelling_error_)),
        1e3 * float(np.mean(tip_model.modelling_error(held_t, held_tips))),
        float(np.degrees(np.mean(joint_model.modelling_error_))),
        float(np.degrees(np.mean(joint_model.modelling_error(held_t, held_q)))),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    arrays = load_arrays()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(
        f"Refit on the demo data: {N_FIT} demonstrations x {N_STEPS} steps, c = 10, fce; "
        f"{os.cpu_count()} CPUs, load average {load}"
    )
    pooled = refit_medians(arrays, "pooled", args.repeats)
    others = {c: refit_medians(arrays, c, max(args.repeats // 3, 5)) for c in ("mean", "nearest")}
    print(
        f"\nWhole primitive (fingertip + joint models), median ms over {args.repeats} refits "
        f"(mean / nearest: {max(args.repeats // 3, 5)})"
    )
    print(f"{'grasp':22s} {'pooled':>8s} {'mean':>8s} {'nearest':>8s} {'steps':>6s}")
    for label, (tips, q) in arrays.items():
        prim = GraspPrimitive(label, SPEC).fit_arrays(tips[:N_FIT], q[:N_FIT])
        steps = max(prim.fingertip_model_.n_iter_.max(), prim.joint_model_.n_iter_.max())
        print(
            f"{label:22s} {pooled[label]:8.2f} {others['mean'][label]:8.2f} "
            f"{others['nearest'][label]:8.2f} {steps:6d}"
        )
    for name, values in [("pooled", pooled)] + list(others.items()):
        v = np.array(list(values.values()))
        print(f"{'all grasps, ' + name:22s} median {np.median(v):7.2f}   max {v.max():7.2f}")
    print("steps: clustering steps of the slowest of the grasp's 10 problems (pooled)")

    print(f"\n{'15-grasp library':22s} {'ms':>8s}")
    for combine in COMBINE_MODES:
        times = []
        for _ in range(5):
            start = time.perf_counter()
            for label, (tips, q) in arrays.items():
                GraspPrimitive(label, SPEC.replace(combine=combine)).fit_arrays(
                    tips[:N_FIT], q[:N_FIT]
                )
            times.append(1e3 * (time.perf_counter() - start))
        print(f"{'combine=' + combine:22s} {np.median(times):8.2f}")

    print("\nModelling error (pooled): mean over fingers; held out: the 2 further demonstrations")
    print(f"{'grasp':22s} {'tip mm':>8s} {'held':>8s} {'joint deg':>10s} {'held':>8s}")
    rows = []
    for label, (tips, q) in arrays.items():
        prim = GraspPrimitive(label, SPEC).fit_arrays(tips[:N_FIT], q[:N_FIT])
        rows.append(pooled_errors(prim, tips, q))
        tip, tip_held, joint, joint_held = rows[-1]
        print(f"{label:22s} {tip:8.4f} {tip_held:8.4f} {joint:10.4f} {joint_held:8.4f}")
    mean = np.mean(rows, axis=0)
    print(f"{'mean':22s} {mean[0]:8.4f} {mean[1]:8.4f} {mean[2]:10.4f} {mean[3]:8.4f}")


if __name__ == "__main__":
    main()
