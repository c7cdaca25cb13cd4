"""Benchmark: how evenly a grasp primitive's time centres cover time, and what it costs.

Run: ``.venv/bin/python benchmarks/bench_time_centres.py`` (``--clusters C``, default 10).

1. For every demo grasp (``sessions/demo``, 12 demonstrations x 33 steps) and finger, the
   spacing CV = std(diff(t_i)) / mean(diff(t_i)) of the time centres of the primitive's
   ``fingertip_model_`` (the trajectory model of replay, plots and the page), fitted with
   the default spec at c = C, and of its ``joint_model_``. The paper's 33-step grasp at
   c = 10 has CV 0.004 (2.04, 5.43, ..., 32.94).
2. Ways to fit the trajectory model, compared on all 15 grasps x 5 fingers:

   - ``pooled``: one fit of the D x N pooled samples (the studio until this benchmark);
   - ``pooled ts=20``: the same with time weighing twice as much in the clustering
     (``time_scale=20``, not a spec parameter);
   - ``mean traj``: one fit of the mean trajectory of the demonstrations (N samples, like
     the paper's single 33-step grasp).

   With the global (or local) estimator the least-squares consequents on the pooled
   samples equal those on the mean trajectory for the same memberships (the pooled sum of
   squares is D times the mean's plus a constant), so "pooled clustering, mean
   consequents" is not a separate variant: only the clustering differs.

   Columns: spacing CV (median / max over the 75 fingers); approximation error [mm] = RMS
   of model - mean demonstration over the N steps and x, y, z (mean / max over fingers);
   held-out RMS [mm] = RMS of the model against held-out demonstrations, 6-fold (fit on
   10, test on 2; mean over folds and fingers); |V - v| = largest distance [mm] between
   the trajectory model's own output centres and the V recognition uses (combine mean:
   mean of the demonstrations' time-sorted centres); |dt| = largest distance [steps]
   between the trajectory model's time centres and the mean of the demonstrations'; fit
   time of the 15 fingertip models [ms].
3. The errors the summary reports, against c: approximation falls with c, the spread of
   the demonstrations around their mean does not depend on c.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from studio.fuzzy import TimeClusterModel
from studio.hand.joints import FINGERS
from studio.primitives import GraspPrimitive
from studio.primitives.normalise import step_times
from studio.spec import ModelSpec

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_primitives import N_STEPS, load_arrays  # noqa: E402 - the same demo arrays

FOLDS = 6


def spacing_cv(time_centres: np.ndarray) -> np.ndarray:
    """std(diff) / mean(diff) of sorted time centres along the last axis."""
    gaps = np.diff(time_centres, axis=-1)
    return gaps.std(axis=-1) / gaps.mean(axis=-1)


def fit_variant(name: str, params: dict, tips: np.ndarray) -> TimeClusterModel:
    """The fingertip trajectory model of demonstrations ``tips`` (D, 5, N, 3), one way."""
    t = step_times(N_STEPS)
    n_demos = tips.shape[0]
    if name == "mean traj":
        return TimeClusterModel(**params).fit(t, tips.mean(axis=0))
    pooled = tips.transpose(1, 0, 2, 3).reshape(5, n_demos * N_STEPS, 3)
    extra = {"time_scale": 20.0} if name == "pooled ts=20" else {}
    return TimeClusterModel(**params, **extra).fit(np.tile(t, n_demos), pooled)


def rms_mm(model: TimeClusterModel, targets: np.ndarray) -> np.ndarray:
    """RMS [mm] per finger of the model against targets (D, 5, N, 3) over D, N, x, y, z."""
    pred = model.predict(step_times(N_STEPS))  # (5, N, 3)
    return 1e3 * np.sqrt(np.mean((pred[None] - targets) ** 2, axis=(0, 2, 3)))


def compare(arrays, params: dict) -> None:
    t = step_times(N_STEPS)
    print(
        f"\n{'variant':14s} {'CV med':>7s} {'CV max':>7s} {'approx':>7s} {'max':>6s} "
        f"{'held':>8s} {'|V-v|':>6s} {'|dt|':>5s} {'ms':>6s}"
    )
    per_demo = {  # each demonstration's own fit (what combine mean averages)
        label: TimeClusterModel(**params).fit(t, tips.reshape(-1, N_STEPS, 3))
        for label, (tips, _) in arrays.items()
    }
    for name in ("pooled", "pooled ts=20", "mean traj"):
        cvs, approx, held, dv, dt, seconds = [], [], [], [], [], 0.0
        for label, (tips, _) in arrays.items():
            n_demos = tips.shape[0]
            start = time.perf_counter()
            model = fit_variant(name, params, tips)
            seconds += time.perf_counter() - start
            cvs.append(spacing_cv(model.time_centers_))
            approx.append(rms_mm(model, tips.mean(axis=0)[None]))
            own = per_demo[label]
            v = own.output_centers_.reshape(n_demos, 5, -1, 3).mean(axis=0)
            dv.append(1e3 * np.linalg.norm(model.output_centers_ - v, axis=-1).max())
            tc = own.time_centers_.reshape(n_demos, 5, -1).mean(axis=0)
            dt.append(np.abs(model.time_centers_ - tc).max())
            folds = np.array_split(np.arange(n_demos), FOLDS)
            for fold in folds:
                train = np.setdiff1d(np.arange(n_demos), fold)
                held.append(rms_mm(fit_variant(name, params, tips[train]), tips[fold]))
        cv = np.concatenate(cvs)
        ap = np.concatenate(approx)
        print(
            f"{name:14s} {np.median(cv):7.3f} {cv.max():7.3f} {ap.mean():7.3f} {ap.max():6.3f} "
            f"{np.mean(held):8.5f} {max(dv):6.2f} {max(dt):5.2f} {1e3 * seconds:6.1f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clusters", type=int, default=10)
    args = parser.parse_args()
    arrays = load_arrays()
    spec = ModelSpec(n_clusters=args.clusters)
    print(
        f"Time-centre spacing CV of the primitive's trajectory models, demo data, "
        f"c = {args.clusters}, default spec ({spec.method}, combine {spec.combine})"
    )
    print(f"{'grasp':22s} " + " ".join(f"{f:>7s}" for f in FINGERS) + "   joints max")
    worst = worst_joint = 0.0
    for label, (tips, q) in arrays.items():
        prim = GraspPrimitive(label, spec).fit_arrays(tips, q)
        cv = spacing_cv(prim.fingertip_model_.time_centers_)
        cv_joint = spacing_cv(prim.joint_model_.time_centers_)
        worst, worst_joint = max(worst, cv.max()), max(worst_joint, cv_joint.max())
        print(f"{label:22s} " + " ".join(f"{x:7.3f}" for x in cv) + f"   {cv_joint.max():7.3f}")
    print(f"{'largest':22s} {worst:7.3f} (fingertips)   {worst_joint:.3f} (joint angles)")

    compare(arrays, spec.model_params())

    if "approximation_mm" not in GraspPrimitive("x", spec).fit_arrays(*arrays["cylinder"]).summary(
        joints=False
    ):
        print("\n(this studio's summary reports no approximation_mm / spread_mm)")
        return
    print("\nErrors of the summary against c (mean over grasps and fingers) [mm]")
    print(f"{'c':>3s} {'approximation':>14s} {'spread':>8s} {'RMS vs demos':>13s}")
    for c in (4, 6, 8, 10, 14, 20):
        rows = []
        for label, (tips, q) in arrays.items():
            s = (
                GraspPrimitive(label, spec.replace(n_clusters=c))
                .fit_arrays(tips, q)
                .summary(joints=False)
            )
            rows.append(
                [
                    np.mean(list(s[key].values()))
                    for key in ("approximation_mm", "spread_mm", "fingertip_rms_mm")
                ]
            )
        a, s, r = np.mean(rows, axis=0)
        print(f"{c:3d} {a:14.3f} {s:8.3f} {r:13.3f}")


if __name__ == "__main__":
    main()
