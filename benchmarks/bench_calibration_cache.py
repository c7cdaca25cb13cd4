"""Benchmark: the knn classify answer with the library's calibration cached, against
recomputing it on every call (as before).

Run: ``.venv/bin/python benchmarks/bench_calibration_cache.py`` (``--rounds N``).

A library of the demo grasps (``generate_demo(seed=0)``: 180 demonstrations, 15 grasps) is
fitted with the knn classifier on joint angles; then one recording (from outside the
library: the same grasps by an operator the library has not seen, ``seed=1``) is
classified over and over through ``Workspace.classify``:

- *before*: the softmax temperature and the rejection distances are computed afresh in
  every call (``fit_library_calibration``, the code path before the cache);
- *after*: they are computed on the first call for the library value and reused
  (``library_calibration`` -> ``GraspLibrary.derived``).

The two are timed alternately, round by round, so a load change on a shared machine
hits both; it prints the median and the range per call [ms], the first (cold) call, and
checks that both give the same answer.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import studio.recognition.classify as classify_module
from studio.demo.dataset import generate_demo
from studio.spec import ModelSpec
from studio.workspace import Workspace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7, help="calls of each kind (default 7)")
    args = parser.parse_args()

    recs = generate_demo(seed=0)
    outsider = generate_demo(seed=1, n_operators=1, demos_per_operator=1)[0]
    spec = ModelSpec(classifier="knn", features="joints", reject=0.99)
    ws = Workspace.of_recordings(recs)
    t0 = time.perf_counter()
    library = ws.fit_all(spec)
    print(f"library: {len(recs)} demonstrations, {len(library)} grasps, fitted in "
          f"{time.perf_counter() - t0:.1f} s")  # fmt: skip

    cached = classify_module.library_calibration

    def uncached(library, classifier, features, norm, neighbours):
        return classify_module.fit_library_calibration(
            library, classifier, features, norm, neighbours
        )

    def one_call(calibration) -> tuple[float, object]:
        classify_module.library_calibration = calibration
        try:
            start = time.perf_counter()
            result = ws.classify([outsider])[0]
            return time.perf_counter() - start, result
        finally:
            classify_module.library_calibration = cached

    cold, first = one_call(cached)  # fills the cache of this library value
    before, after = [], []
    for _ in range(args.rounds):
        took, res_before = one_call(uncached)
        before.append(took)
        took, res_after = one_call(cached)
        after.append(took)
    same = res_before.best == res_after.best == first.best and np.allclose(
        res_before.ranking.probabilities, res_after.ranking.probabilities
    )

    def line(name: str, times: list[float]) -> str:
        ms = [1e3 * t for t in times]
        return (
            f"{name:<34} median {statistics.median(ms):8.1f} ms  "
            f"(min {min(ms):.1f}, max {max(ms):.1f}, {len(ms)} calls)"
        )

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(line("before: calibration every call", before))
    print(line("after: calibration cached", after))
    print(f"{'first call (fills the cache)':<34} {1e3 * cold:8.1f} ms")
    print(f"speed-up (medians): {statistics.median(before) / statistics.median(after):.1f}x; "
          f"same answer and probabilities: {same}")  # fmt: skip


if __name__ == "__main__":
    main()
