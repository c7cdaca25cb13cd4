"""Benchmark: refitting time-clustering TS models of grasp primitives.

Run with ``python benchmarks/bench_fuzzy.py`` (``--quick``: sections 1-3 without the
1500-grasp library).
All data are synthetic and generated from a seed here: minimum-jerk fingertip closing arcs,
five fingers per grasp, 10 demonstrations x 33 steps per grasp that differ in size, end
posture and timing, plus 0.5 mm sensor noise. Printed figures:

1. one grasp primitive refitted (B = 5 fingers, n = 330 pooled samples each, c = 10):
   median wall time over 50 runs, clustering steps, training and held-out RMS error and
   how far the time centres are from a fully converged clustering;
2. the same TS model built from scikit-fuzzy's ``cmeans`` (a loop over the five fingers)
   and numpy least squares, started from the same initial partition, once with the same
   ``error`` value (scikit-fuzzy stops on the Frobenius norm of the change, which is
   stricter than our max-abs rule) and once with the loosest ``error`` whose centres are
   as accurate as ours;
3. libraries of 15 and 1500 grasps, fitted grasp by grasp and in batched calls;
4. the paper's time centres of a 33-step grasp, reproduced on a closing arc;
5. the defaults of :class:`~studio.fuzzy.TimeClusterModel` against their alternatives on
   the 15-grasp library (errors, roughness, time-centre spacing, steps, time), how close
   ``tol=1e-4`` gets to a converged clustering, the drift of ``extrapolation="model"`` and
   the effect of the global estimator's ridge;
6. accelerated against plain clustering: same fixed points, fewer steps;
7. the work arrays and row-wise column statistics that speed up a refit;
8. on the demo recordings (``sessions/demo``): ``tol=1e-4`` against converged clusterings,
   the fuzzifier of the initial partition, and ``fit_jointly`` against separate fits.

The old/new comparison of the refit timings is ``benchmarks/bench_fuzzy_versions.py``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable

import numpy as np

from studio.fuzzy import TimeClusterModel
from studio.fuzzy._partition import time_spread_partition

N_STEPS, N_DEMOS, N_FINGERS, N_CLUSTERS = 33, 10, 5, 10


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def grasp_library(n_grasps: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training and held-out demonstrations of ``n_grasps`` synthetic grasps.

    Returns:
        t (n,) with n = 10 * 33 (1..33 repeated), training outputs (n_grasps, 5, n, 3) [m]
        and held-out outputs of the same shape (10 further demonstrations per grasp).
    """
    rng = np.random.default_rng(seed)
    steps = np.arange(1.0, N_STEPS + 1)
    radius = rng.uniform(0.045, 0.10, (n_grasps, N_FINGERS, 1, 1))
    start = rng.uniform(0.0, 0.4, (n_grasps, N_FINGERS, 1, 1))
    sweep = rng.uniform(0.5, 1.6, (n_grasps, N_FINGERS, 1, 1))
    spread = rng.uniform(-0.015, 0.015, (n_grasps, N_FINGERS, 1, 1))

    def demos() -> np.ndarray:
        shape = (n_grasps, N_FINGERS, N_DEMOS, 1)
        r = radius * (1 + 0.03 * rng.standard_normal(shape))
        end = sweep * (1 + 0.05 * rng.standard_normal(shape))
        lag = rng.normal(0.0, 0.7, shape)
        speed = rng.uniform(0.9, 1.1, shape)
        s = minimum_jerk(((steps - 1 - lag) * speed) / (N_STEPS - 1))
        angle = start + end * s
        xyz = np.stack([r * np.cos(angle), spread * s, -r * np.sin(angle)], axis=-1)
        xyz += rng.normal(0.0, 5e-4, xyz.shape)
        return xyz.reshape(n_grasps, N_FINGERS, N_DEMOS * N_STEPS, 3)

    return np.tile(steps, N_DEMOS), demos(), demos()


def median_ms(run: Callable[[], object], repeats: int) -> float:
    run()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


# -- the scikit-fuzzy pipeline ------------------------------------------------------------


def skfuzzy_ts_fit(t: np.ndarray, y: np.ndarray, error: float, time_scale: float = 10.0):
    """TS model from scikit-fuzzy cmeans per finger + numpy least squares.

    Same scaled product space and initial partition as TimeClusterModel(method="fcm"):
    columns standardised, time weighted by ``time_scale``; FCM memberships (5) on t with
    m_proj = 2; global least squares of the affine consequents.

    Returns:
        time centres (B, c), slopes A (B, c, k), offsets d (B, c, k), steps (B,).
    """
    import skfuzzy

    centres_all, slopes, offsets, steps = [], [], [], []
    for finger in range(y.shape[0]):
        z = np.column_stack([t, y[finger]])
        mean, std = z.mean(axis=0), z.std(axis=0)
        std[0] /= time_scale
        zs = (z - mean) / std
        u0 = time_spread_partition(zs[None], N_CLUSTERS, 2.0)[0]
        cntr, *_, n_steps, _ = skfuzzy.cluster.cmeans(zs.T, N_CLUSTERS, 2.0, error, 1000, init=u0)
        centres = np.sort(cntr[:, 0] * std[0] + mean[0])
        d2 = np.fmax((t[:, None] - centres[None, :]) ** 2, np.finfo(float).eps)
        w = (1.0 / d2) / (1.0 / d2).sum(axis=1, keepdims=True)
        design = np.column_stack([w * (t[:, None] - centres), w])
        theta = np.linalg.lstsq(design, y[finger], rcond=None)[0]
        a = theta[:N_CLUSTERS]
        centres_all.append(centres)
        slopes.append(a)
        offsets.append(theta[N_CLUSTERS:] - a * centres[:, None])
        steps.append(n_steps)
    return np.array(centres_all), np.array(slopes), np.array(offsets), np.array(steps)


def ts_rms(t, y, centres, slopes, offsets) -> np.ndarray:
    """RMS error per finger of x(t) = sum_i w_i(t) (A_i t + d_i) with FCM memberships."""
    d2 = np.fmax((t[None, :, None] - centres[:, None, :]) ** 2, np.finfo(float).eps)
    w = (1.0 / d2) / (1.0 / d2).sum(axis=2, keepdims=True)
    pred = t[None, :, None] * (w @ slopes) + w @ offsets
    return np.sqrt(((pred - y) ** 2).mean(axis=(1, 2)))


# -- the report ---------------------------------------------------------------------------


def row(
    name: str,
    ms: float,
    steps: np.ndarray,
    train: np.ndarray,
    held: np.ndarray,
    centre_error: float,
    speedup: str = "",
) -> str:
    return (
        f"{name:<60s} {ms:8.2f} {int(np.max(steps)):5d} {1e3 * train.mean():8.3f} "
        f"{1e3 * held.mean():8.3f} {'-' if np.isnan(centre_error) else f'{centre_error:.4f}':>9s} "
        f"{speedup:>10s}"
    )


def refit_section(t: np.ndarray, y: np.ndarray, held: np.ndarray, repeats: int) -> None:
    print(
        f"\n1-2. Refit of one grasp primitive: B={N_FINGERS} fingers, n={t.size} samples "
        f"each ({N_DEMOS} demos x {N_STEPS} steps), c={N_CLUSTERS}; median of {repeats} runs "
        f"({max(repeats // 5, 5)} for GK and scikit-fuzzy)"
    )
    print(
        f"{'pipeline':<60s} {'ms':>8s} {'steps':>5s} {'train mm':>8s} {'held mm':>8s} "
        f"{'|dt_i|max':>9s} {'vs ours':>10s}"
    )
    reference = {
        m: TimeClusterModel(method=m, tol=1e-12, max_iter=20000).fit(t, y) for m in ("fce", "fcm")
    }
    results = {}
    for label, params in [
        ("ours, default (fce, alpha=0.5), 1 call", {}),
        ("ours, method='fcm', 1 call", {"method": "fcm"}),
        ("ours, method='gk', 1 call", {"method": "gk"}),
    ]:
        model = TimeClusterModel(**params)
        runs = repeats if "gk" not in label else max(repeats // 5, 5)
        ms = median_ms(lambda model=model: model.fit(t, y), runs)
        ref = reference.get(params.get("method", "fce"))
        err = np.abs(model.time_centers_ - ref.time_centers_).max() if ref is not None else np.nan
        results[label] = ms
        print(
            row(
                label,
                ms,
                model.n_iter_,
                model.modelling_error_,
                model.modelling_error(t, held),
                err,
            )
        )
    ours_fcm = results["ours, method='fcm', 1 call"]
    ours_default = results["ours, default (fce, alpha=0.5), 1 call"]
    ours_err = np.abs(
        TimeClusterModel(method="fcm").fit(t, y).time_centers_ - reference["fcm"].time_centers_
    ).max()
    try:
        import skfuzzy  # noqa: F401
    except ImportError:
        print("scikit-fuzzy not installed: comparison skipped")
        return
    matched = None
    for error in (1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 2e-3, 3e-3, 5e-3):
        centres = skfuzzy_ts_fit(t, y, error)[0]
        if np.abs(centres - reference["fcm"].time_centers_).max() <= ours_err:
            matched = error
    for error, note in [(1e-4, "same error value"), (matched, "accuracy matched")]:
        if error is None:
            continue
        ms = median_ms(lambda error=error: skfuzzy_ts_fit(t, y, error), max(repeats // 5, 5))
        centres, a, d, steps = skfuzzy_ts_fit(t, y, error)
        err = np.abs(centres - reference["fcm"].time_centers_).max()
        label = f"skfuzzy cmeans x5 + lstsq, error={error:g} ({note})"
        print(
            row(
                label,
                ms,
                steps,
                ts_rms(t, y, centres, a, d),
                ts_rms(t, held, centres, a, d),
                err,
                f"{ms / ours_fcm:.1f}x/{ms / ours_default:.1f}x",
            )
        )
    print(
        "vs ours: scikit-fuzzy time / ours 'fcm', / ours default. steps: most clustering steps of\n"
        "the five fingers. |dt_i|max: largest time-centre difference from the same method\n"
        "converged to tol=1e-12 (fcm reference for scikit-fuzzy)."
    )


def library_section(n_grasps: int, seed: int, layouts: tuple[int, ...]) -> None:
    """Fit every finger of a synthetic library; ``layouts`` are fingers per call."""
    t, y, _ = grasp_library(n_grasps, seed)
    flat = y.reshape(-1, t.size, 3)
    model = TimeClusterModel()
    for per_call in layouts:
        errors = []
        start = time.perf_counter()
        for first in range(0, flat.shape[0], per_call):
            errors.append(model.fit(t, flat[first : first + per_call]).modelling_error_)
        seconds = time.perf_counter() - start
        layout = {1: "finger by finger (B=1)", N_FINGERS: "grasp by grasp (B=5)"}.get(
            per_call, f"B={per_call} per call"
        )
        print(
            f"{n_grasps:7d} {flat.shape[0]:8d}  {layout:<24s} {seconds:9.3f} "
            f"{1e3 * seconds / n_grasps:9.2f} {1e3 * np.concatenate(errors).mean():10.3f}"
        )


# -- 4-9: the figures behind the docstrings' defaults ---------------------------------------


def closing_arc(t: np.ndarray, n_steps: int) -> np.ndarray:
    """The minimum-jerk closing arc of the tests (radius 0.09 m), shape (n, 3)."""
    s = minimum_jerk((t - 1) / (n_steps - 1))
    angle = 0.2 + 1.4 * s
    return np.stack([0.09 * np.cos(angle), 0.01 * s, -0.09 * np.sin(angle)], axis=-1)


def roughness(model: TimeClusterModel, t: np.ndarray) -> np.ndarray:
    """RMS second difference of the model on a 0.1-step grid [mm/step^2], per problem."""
    h = 0.1
    grid = np.arange(t.min() + h, t.max() - h / 2, h)
    pred = model.predict(grid)
    second = (pred[:, 2:] - 2 * pred[:, 1:-1] + pred[:, :-2]) / h**2
    return 1e3 * np.sqrt(np.mean(second**2, axis=(1, 2)))


def spacing_cv(centres: np.ndarray) -> np.ndarray:
    """Coefficient of variation of the time-centre spacing, per problem."""
    spacing = np.diff(centres, axis=1)
    return spacing.std(axis=1) / spacing.mean(axis=1)


def objective(result, z: np.ndarray, alpha: float = 0.0) -> np.ndarray:
    """J = sum u^m D^2 of a clustering in its scaled space (D^2 of FCE with ``alpha``)."""
    scale, offset = result.scale[:, None, :], result.offset[:, None, :]
    zs = (z - offset) / scale
    v = (result.centers - offset) / scale
    diff = zs[:, None, :, :] - v[:, :, None, :]  # (B, c, n, p)
    d2 = np.einsum("bcnp,bcnp->bcn", diff, diff)
    if alpha > 0.0:
        e = result.directions / result.scale[:, None, :]
        e /= np.linalg.norm(e, axis=-1, keepdims=True)
        d2 -= alpha * np.einsum("bcnp,bcp->bcn", diff, e) ** 2
    return np.einsum("bcn,bcn->b", result.partition**result.m, d2)


def paper_section() -> None:
    from studio.fuzzy import fcm

    t = np.arange(1.0, 35.0)
    paper = np.array([2.04, 5.43, 8.87, 12.30, 15.75, 19.19, 22.65, 26.09, 29.53, 32.94])
    print("\n4. The paper's 33-step grasp (section 4, c=10), as a 34-sample closing arc t=1..34")
    for label, params in [("default (fce)", {}), ("method='fcm'", {"method": "fcm"})]:
        model = TimeClusterModel(**params).fit(t, closing_arc(t, 34))
        err = np.abs(model.time_centers_[0] - paper).max()
        cv = spacing_cv(model.time_centers_)[0]
        print(f"   {label:<16s} max |t_i - paper| {err:.3f} steps, spacing CV {100 * cv:.1f} %")
    pure = np.sort(fcm(t[:, None], 10, tol=1e-12, max_iter=5000).centers[0, :, 0])
    print(
        "   pure time clustering (fcm on t alone): max |t_i - paper| "
        f"{np.abs(pure - paper).max():.3f}"
    )


VARIANTS: list[tuple[str, dict]] = [
    ("default (fce, alpha=0.5, time_scale=10, global)", {}),
    ("time_scale=1", {"time_scale": 1.0}),
    ("alpha=0.9", {"alpha": 0.9}),
    ("alpha=1", {"alpha": 1.0}),
    ("method='fcm'", {"method": "fcm"}),
    ("method='gk'", {"method": "gk"}),
    ("method='gk', gamma=0.5", {"method": "gk", "gamma": 0.5}),
    ("estimator='local'", {"estimator": "local"}),
    ("estimator='local', m_proj=1.5", {"estimator": "local", "m_proj": 1.5}),
    ("estimator='local', m_proj=3", {"estimator": "local", "m_proj": 3.0}),
    ("projection='variance'", {"projection": "variance"}),
]


def defaults_section() -> None:
    t, y, held = grasp_library(15, seed=7)
    flat, held = y.reshape(-1, t.size, 3), held.reshape(-1, t.size, 3)
    mean_demo = flat.reshape(flat.shape[0], N_DEMOS, N_STEPS, 3).mean(axis=1)
    demo_rough = 1e3 * np.sqrt(
        np.mean((mean_demo[:, 2:] - 2 * mean_demo[:, 1:-1] + mean_demo[:, :-2]) ** 2)
    )
    print(
        f"\n5. Defaults and alternatives: the 15-grasp library ({flat.shape[0]} fingers, "
        f"one call each). rough: RMS second difference on a 0.1-step grid [mm/step^2] (mean "
        f"of the training demonstrations: {demo_rough:.2f}); CV: time-centre spacing, "
        "median / max over the fingers"
    )
    print(
        f"{'variant':<48s} {'train mm':>8s} {'held mm':>8s} {'rough':>6s} {'CV med':>7s} "
        f"{'CV max':>7s} {'steps':>6s} {'s':>6s} {'time':>6s}"
    )
    base_s = None
    for label, params in VARIANTS:
        model = TimeClusterModel(**params)
        start = time.perf_counter()
        model.fit(t, flat)
        seconds = time.perf_counter() - start
        base_s = seconds if base_s is None else base_s
        cv = spacing_cv(model.time_centers_)
        print(
            f"{label:<48s} {1e3 * model.modelling_error_.mean():8.3f} "
            f"{1e3 * model.modelling_error(t, held).mean():8.3f} "
            f"{roughness(model, t).mean():6.2f} {100 * np.median(cv):6.1f}% "
            f"{100 * cv.max():6.1f}% {model.n_iter_.mean():6.1f} {seconds:6.2f} "
            f"{seconds / base_s:5.2f}x"
        )
    print("   steps: mean clustering steps; time: relative to the default")

    ref = TimeClusterModel(tol=1e-12, max_iter=20000).fit(t, flat)
    fast = TimeClusterModel().fit(t, flat)
    plain = TimeClusterModel(accelerate=False, max_iter=20000).fit(t, flat)
    dt = np.abs(fast.time_centers_ - ref.time_centers_).max(axis=1)
    print(
        f"   tol=1e-4, accelerated: |t_i - t_i(tol=1e-12)| median {np.median(dt):.4f}, max "
        f"{dt.max():.4f} steps; steps mean {fast.n_iter_.mean():.1f}, max {fast.n_iter_.max()}; "
        f"plain iteration at tol=1e-4: mean {plain.n_iter_.mean():.1f} steps"
    )

    ends = []
    for steps_past in (10, 33):
        drift = TimeClusterModel(extrapolation="model").fit(t, flat)
        tip = drift.predict(np.array([t.max(), t.max() + steps_past]))
        ends.append(1e3 * np.linalg.norm(tip[:, 1] - tip[:, 0], axis=-1))
    span = 1e3 * np.linalg.norm(mean_demo - mean_demo[:, :1], axis=-1).max()
    print(
        f"   extrapolation='model': distance from the last posture 10 steps past the end "
        f"median {np.median(ends[0]):.1f}, max {ends[0].max():.1f} mm; 33 steps past: "
        f"median {np.median(ends[1]):.1f}, max {ends[1].max():.1f} mm (motions span at most "
        f"{span:.0f} mm)"
    )

    from studio.fuzzy import local_models

    ridge = local_models.GLOBAL_RIDGE
    try:
        local_models.GLOBAL_RIDGE = 0.0
        no_ridge = TimeClusterModel().fit(t, flat)
        degenerate = {"alpha": 1.0, "time_scale": 1.0}
        no_ridge_a = 1e3 * np.abs(TimeClusterModel(**degenerate).fit(t, flat).A_).max()
    finally:
        local_models.GLOBAL_RIDGE = ridge
    with_ridge_a = 1e3 * np.abs(TimeClusterModel(**degenerate).fit(t, flat).A_).max()
    change = no_ridge.modelling_error_.mean() / fast.modelling_error_.mean() - 1.0
    print(
        f"   global estimator's ridge ({ridge:g}): training RMS {100 * -change:+.3f} % against "
        f"none; fuzzy c-lines with collapsing centres (alpha=1, time_scale=1): max |A| "
        f"{with_ridge_a:.3g} with, {no_ridge_a:.3g} without [mm/step]"
    )


def acceleration_section() -> None:
    """Accelerated vs plain iteration: same fixed point? how many fewer steps?"""
    from studio.fuzzy import fce, fcm, gk

    t, y, _ = grasp_library(15, seed=7)
    flat = y.reshape(-1, t.size, 3)
    z = np.concatenate([np.broadcast_to(t[None, :, None], flat.shape[:2] + (1,)), flat], axis=2)
    print(
        "\n6. Accelerated vs plain clustering (tol=1e-6, 15-grasp library: 75 problems, GK 25): "
        "problems whose time centres end within 1e-3 steps of the plain iteration's, and the "
        "mean steps"
    )
    print(f"{'configuration':<34s} {'same':>8s} {'plain':>7s} {'accel':>7s} {'ratio':>6s}")
    methods = {"fcm": fcm, "fce": fce, "gk": gk}
    for name, method in methods.items():
        for m in (1.5, 2.0, 3.0):
            # GK is affine invariant: the time weight changes nothing for it
            for time_scale in (1.0, 10.0) if name != "gk" else (1.0,):
                kwargs = dict(m=m, time_scale=time_scale, tol=1e-6, max_iter=3000)
                problems = z if name != "gk" else z[::3]
                acc = method(problems, N_CLUSTERS, **kwargs)
                plain = method(problems, N_CLUSTERS, accelerate=False, **kwargs)
                same = np.abs(acc.centers[..., 0] - plain.centers[..., 0]).max(axis=1) < 1e-3
                label = f"{name}, m={m:g}, time_scale={time_scale:g}"
                print(
                    f"{label:<34s} {int(same.sum()):3d}/{same.size:<4d} {plain.n_iter.mean():7.1f} "
                    f"{acc.n_iter.mean():7.1f} {plain.n_iter.mean() / acc.n_iter.mean():5.1f}x"
                )


def work_array_section(repeats: int) -> None:
    """The refit with and without the per-thread work arrays and with both column statistics."""
    import resource

    from studio.fuzzy import _fce, _scaling, local_models

    t, y, _ = grasp_library(1, seed=2024)
    model = TimeClusterModel()

    def faults_and_ms() -> tuple[float, float]:
        model.fit(t, y[0])
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(repeats):
            model.fit(t, y[0])
        faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / repeats
        return faults, median_ms(lambda: model.fit(t, y[0]), repeats)

    pooled = faults_and_ms()
    kept = _fce.scratch, local_models.scratch
    try:
        _fce.scratch = local_models.scratch = lambda name, shape: np.empty(shape)
        fresh = faults_and_ms()
    finally:
        _fce.scratch, local_models.scratch = kept
    print(
        f"\n7. Work arrays (studio.fuzzy._workspace), default refit of section 1: "
        f"{pooled[0]:.0f} page faults and {pooled[1]:.2f} ms per refit with the pool, "
        f"{fresh[0]:.0f} and {fresh[1]:.2f} ms with fresh arrays"
    )
    z = np.concatenate([np.broadcast_to(t[None, :, None], y[0].shape[:2] + (1,)), y[0]], axis=2)
    times = {}
    for by_rows in (False, True):
        times[by_rows] = median_ms(
            lambda by_rows=by_rows: _scaling.column_scaling(z, "std", 10.0, by_rows), 200
        )
    diff = np.abs(
        np.concatenate(_scaling.column_scaling(z, "std", 10.0, True))
        - np.concatenate(_scaling.column_scaling(z, "std", 10.0, False))
    ).max()
    print(
        f"   column statistics: {1e3 * times[False]:.1f} us by columns, "
        f"{1e3 * times[True]:.1f} us by rows ({times[False] / times[True]:.1f}x), "
        f"max difference {diff:.1e}"
    )


def demo_problems(folder: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Fingertips (G, D, 5, N, 3) [m] and per-finger joint angles (G, D, 5, N, 4) [rad] of
    the demo grasps (label = file stem before ``__``), with t = 1..N; and D."""
    from collections import defaultdict

    from studio.primitives.library import KinematicsCache
    from studio.primitives.normalise import normalised_demo
    from studio.primitives.primitive import FINGER_JOINT_COLUMNS
    from studio.recordings.dataset import load_dataset

    kinematics = KinematicsCache()
    grasps: dict[str, list] = defaultdict(list)
    for stem, rec in load_dataset(folder).recordings.items():
        grasps[stem.split("__")[0]].append(normalised_demo(rec, kinematics))
    n_demos = min(len(demos) for demos in grasps.values())
    tips = np.array([[d[0] for d in demos[:n_demos]] for demos in grasps.values()])
    q = np.array(
        [[d[1][:, FINGER_JOINT_COLUMNS] for d in demos[:n_demos]] for demos in grasps.values()]
    )
    return tips, q.transpose(0, 1, 3, 2, 4), np.arange(1.0, tips.shape[3] + 1), n_demos


def pooled(a: np.ndarray, demos: slice) -> np.ndarray:
    """(G, D, 5, N, k) -> (G * 5, len(demos) * N, k) pooled over the chosen demonstrations."""
    a = a[:, demos]
    g, d, f, n, k = a.shape
    return a.transpose(0, 2, 1, 3, 4).reshape(g * f, d * n, k)


def demo_section(folder: str) -> None:
    from studio.fuzzy import clustering, fit_jointly

    try:
        tips, q, steps, n_demos = demo_problems(folder)
    except Exception as exc:  # the demo data or the recording code unavailable
        print(f"\n8. Demo data ({folder}): skipped ({exc})")
        return
    print(
        f"\n8. Demo data ({folder}): {tips.shape[0]} grasps, fingertip (5 x 3 outputs) and "
        f"per-finger joint-angle (5 x 4) problems, pooled demonstrations"
    )
    subsets = [slice(first, first + 10) for first in range(min(3, n_demos - 9))]
    t = np.tile(steps, 10)

    def problems(demos: slice) -> list[np.ndarray]:
        return [pooled(tips, demos), pooled(q, demos)]

    # tol=1e-4 against the clustering converged to 1e-12, demonstrations 0-9
    dts, n_iter, objectives = [], [], []
    for y in problems(subsets[0]):
        fast, ref = (
            TimeClusterModel().fit(t, y),
            TimeClusterModel(tol=1e-12, max_iter=20000).fit(t, y),
        )
        dts.append(np.abs(fast.time_centers_ - ref.time_centers_).max(axis=1))
        n_iter.append(fast.n_iter_)
        z = np.concatenate([np.broadcast_to(t[None, :, None], y.shape[:2] + (1,)), y], axis=2)
        objectives.append((objective(fast.clustering_, z, 0.5), objective(ref.clustering_, z, 0.5)))
    dt, steps_run = np.concatenate(dts), np.concatenate(n_iter)
    far = dt > 0.01
    print(
        f"   default, demonstrations 0-9 ({dt.size} problems): |t_i - t_i(tol=1e-12)| median "
        f"{np.median(dt):.4f}, max over the {int((~far).sum())} within 0.01 {dt[~far].max():.4f} "
        f"steps; median {np.median(steps_run):.0f} steps"
    )
    j_fast = np.concatenate([o[0] for o in objectives])
    j_ref = np.concatenate([o[1] for o in objectives])
    for i in np.flatnonzero(far):
        print(
            f"   problem {i} ends at another fixed point: J {j_fast[i]:.1f} (tol=1e-4 run) vs "
            f"{j_ref[i]:.1f} (tol=1e-12 run)"
        )

    # the fuzzifier of the initial partition, over all subsets
    kept = clustering.INIT_FUZZIFIER
    runs = {}
    try:
        for init_m in (2.0, kept):
            clustering.INIT_FUZZIFIER = init_m
            fits = [TimeClusterModel().fit(t, y) for demos in subsets for y in problems(demos)]
            zs = [
                np.concatenate([np.broadcast_to(t[None, :, None], y.shape[:2] + (1,)), y], axis=2)
                for demos in subsets
                for y in problems(demos)
            ]
            runs[init_m] = (
                np.concatenate([f.n_iter_ for f in fits]),
                np.concatenate(
                    [objective(f.clustering_, z, 0.5) for f, z in zip(fits, zs, strict=True)]
                ),
                np.concatenate([f.modelling_error_ for f in fits]),
                np.concatenate([f.time_centers_ for f in fits]),
            )
    finally:
        clustering.INIT_FUZZIFIER = kept
    (s2, j2, e2, c2), (s25, j25, e25, c25) = runs[2.0], runs[kept]
    same = np.abs(c25 - c2).max(axis=1) < 0.01  # the same fixed point
    total = 100 * (s25.sum() / s2.sum() - 1)
    lower, higher = int((~same & (j25 < j2)).sum()), int((~same & (j25 > j2)).sum())
    print(
        f"   initial partition fuzzifier {kept:g} vs 2 ({s2.size} problems, demonstration "
        f"subsets {', '.join(f'{s.start}-{s.stop - 1}' for s in subsets)}): median steps "
        f"{np.median(s25):.0f} vs {np.median(s2):.0f}, total {total:+.0f} %; "
        f"another fixed point with J lower in {lower}, higher in {higher}, "
        f"in total {j25.sum() - j2.sum():+.1f} of {j2.sum():.3g}; modelling errors within "
        f"{np.abs(e25 - e2).max():.1e} [m or rad]"
    )

    # fit_jointly against separate fits
    y_tips, y_q = problems(subsets[0])
    a, b = TimeClusterModel(), TimeClusterModel()
    fit_jointly([a, b], t, [y_tips[:5], y_q[:5]])
    alone = [TimeClusterModel().fit(t, y) for y in (y_tips[:5], y_q[:5])]
    gap = max(
        np.abs(m.time_centers_ - s.time_centers_).max() for m, s in zip((a, b), alone, strict=True)
    )
    same_steps = all(
        np.array_equal(m.n_iter_, s.n_iter_) for m, s in zip((a, b), alone, strict=True)
    )
    print(
        f"   fit_jointly (first grasp, fingertip + joint-angle models, 10 problems): time "
        f"centres within {gap:.1e} steps of separate fits, "
        f"{'the same' if same_steps else 'other'} steps"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 1500-grasp library")
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--demo", default="sessions/demo", help="demo dataset folder (section 8)")
    args = parser.parse_args()
    print(
        f"Python {platform.python_version()}, numpy {np.__version__}, "
        f"{os.cpu_count()} CPUs, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}"
    )
    t, y, held = grasp_library(1, seed=2024)
    refit_section(t, y[0], held[0], args.repeats)
    print("\n3. Libraries, default model (every finger of every grasp is its own problem)")
    print(
        f"{'grasps':>7s} {'fingers':>8s}  {'calls':<24s} {'total s':>9s} {'ms/grasp':>9s} "
        f"{'train mm':>10s}"
    )
    library_section(15, seed=7, layouts=(1, N_FINGERS, 75))
    if not args.quick:
        library_section(1500, seed=8, layouts=(N_FINGERS, 75))
    if args.quick:
        return
    paper_section()
    defaults_section()
    acceleration_section()
    work_array_section(args.repeats)
    demo_section(args.demo)


if __name__ == "__main__":
    main()
