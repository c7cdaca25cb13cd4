"""Benchmark: the refit timings of ``bench_fuzzy.py`` for two checkouts, side by side.

Run with ``python benchmarks/bench_fuzzy_versions.py --base /path/to/other/checkout``
(e.g. a ``git worktree`` of an older commit). The other checkout's ``studio/fuzzy`` is
loaded next to this one in the same process (as the package ``base_fuzzy``; it shares
``studio.errors``), and the two are timed in alternation, run by run, so that a busy
machine slows both alike:

- the refit of one grasp primitive's fingertip model (B = 5, n = 10 x 33, c = 10), default
  model (fce), ``method="fcm"`` and ``method="gk"``;
- the default model fitted to the 15-grasp library grasp by grasp (B = 5 per call) and in
  one batched call (B = 75).

Printed per case: the median wall time of each checkout, as current/base the median of
the ratios of the paired runs, and the fastest run of each (least disturbed by other load).
The data are the synthetic grasps of ``bench_fuzzy.py`` (same seeds). Both checkouts must
give the same models; the benchmark checks it first.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_fuzzy as bench  # noqa: E402

import studio.fuzzy  # noqa: E402


def load_base(root: Path) -> ModuleType:
    """The ``studio/fuzzy`` package of the checkout ``root``, imported as ``base_fuzzy``."""
    folder = root / "studio" / "fuzzy"
    spec = importlib.util.spec_from_file_location(
        "base_fuzzy", folder / "__init__.py", submodule_search_locations=[str(folder)]
    )
    if spec is None or spec.loader is None:
        raise SystemExit(f"{folder}: not a package")
    module = importlib.util.module_from_spec(spec)
    sys.modules["base_fuzzy"] = module
    spec.loader.exec_module(module)
    return module


def cases(fuzzy: ModuleType) -> dict[str, tuple[Callable[[], object], int]]:
    """The timed calls of one package and how often each is run per round."""
    model_cls = fuzzy.TimeClusterModel
    t, y, _ = bench.grasp_library(1, seed=2024)
    lib_t, lib_y, _ = bench.grasp_library(15, seed=7)
    flat = lib_y.reshape(-1, lib_t.size, 3)
    fce, fcm, gk = model_cls(), model_cls(method="fcm"), model_cls(method="gk")
    return {
        "refit fce (default)": (lambda: fce.fit(t, y[0]), 10),
        "refit fcm": (lambda: fcm.fit(t, y[0]), 10),
        "refit gk": (lambda: gk.fit(t, y[0]), 1),
        "library 15 x B=5": (
            lambda: [fce.fit(lib_t, flat[i : i + 5]) for i in range(0, flat.shape[0], 5)],
            1,
        ),
        "library B=75": (lambda: fce.fit(lib_t, flat), 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, required=True, help="the other checkout's root")
    parser.add_argument("--rounds", type=int, default=30)
    args = parser.parse_args()
    base = load_base(args.base.resolve())
    print(f"base:    {Path(base.__file__).parent}\ncurrent: {Path(studio.fuzzy.__file__).parent}")
    runs = {"base": cases(base), "current": cases(studio.fuzzy)}
    for name, (run, _) in runs["base"].items():  # warm-up, and the same results
        old, new = run(), runs["current"][name][0]()
        old, new = (old[-1], new[-1]) if isinstance(old, list) else (old, new)
        assert np.array_equal(old.time_centers_, new.time_centers_), name
        assert np.array_equal(old.A_, new.A_) and np.array_equal(old.n_iter_, new.n_iter_), name
    times: dict[str, dict[str, list[float]]] = {k: {c: [] for c in runs["base"]} for k in runs}
    for round_ in range(args.rounds):
        for case, (_, repeats) in runs["base"].items():
            for i in range(repeats):
                order = ("base", "current") if (round_ + i) % 2 == 0 else ("current", "base")
                for version in order:
                    start = time.perf_counter()
                    runs[version][case][0]()
                    times[version][case].append(1e3 * (time.perf_counter() - start))
    print(
        f"\n{args.rounds} rounds, runs alternating; wall time [ms] ({os.cpu_count()} CPUs, "
        f"OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE')}, "
        f"load average {os.getloadavg()[0]:.1f})"
    )
    print(
        f"{'case':<22s} {'runs':>5s} {'base':>9s} {'current':>9s} {'current/base':>13s} "
        f"{'min base':>9s} {'min current':>12s}"
    )
    for case in runs["base"]:
        old, new = np.array(times["base"][case]), np.array(times["current"][case])
        print(
            f"{case:<22s} {old.size:5d} {np.median(old):9.2f} {np.median(new):9.2f} "
            f"{np.median(new / old):13.3f} {old.min():9.2f} {new.min():12.2f}"
        )


if __name__ == "__main__":
    main()
