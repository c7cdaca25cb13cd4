"""Benchmark: import the demo dataset and compute the fingertips of all its recordings.

Run: ``.venv/bin/python benchmarks/bench_fingertips.py [DATASET]`` (default sessions/demo).
Prints the time to read the MCAP files, and forward kinematics of every recording with the
batched numpy path and with Pinocchio's per-sample loop (the reference), with their agreement.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from studio.hand.kinematics import HandKinematics
from studio.recordings.dataset import load_dataset


def best_of(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(dataset: str = "sessions/demo") -> None:
    t0 = time.perf_counter()
    recs = list(load_dataset(Path(dataset)).recordings.values())
    t_load = time.perf_counter() - t0
    n_samples = sum(r.n_samples for r in recs)
    kins = {s: HandKinematics(scale=s) for s in sorted({r.hand_scale for r in recs})}

    def run(method: str):
        return [kins[r.hand_scale].fingertips(r.q, method=method) for r in recs]

    t_batched = best_of(lambda: run("batched"))
    t_pin = best_of(lambda: run("pinocchio"), repeats=2)
    err = max(
        float(np.abs(a - b).max()) for a, b in zip(run("batched"), run("pinocchio"), strict=True)
    )
    print(f"dataset {dataset}: {len(recs)} recordings, {n_samples} samples")
    print(
        f"read MCAP files          {t_load * 1e3:9.1f} ms  "
        f"({t_load / len(recs) * 1e3:.2f} ms per recording)"
    )
    print(
        f"fingertips, batched      {t_batched * 1e3:9.1f} ms  "
        f"({n_samples / t_batched / 1e3:8.0f} k samples/s)"
    )
    print(
        f"fingertips, pinocchio    {t_pin * 1e3:9.1f} ms  "
        f"({n_samples / t_pin / 1e3:8.0f} k samples/s)"
    )
    print(f"speed-up batched/pinocchio {t_pin / t_batched:7.1f} x;  max |difference| {err:.2e} m")


if __name__ == "__main__":
    main(*sys.argv[1:])
