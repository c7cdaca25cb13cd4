"""Benchmark: a fingertip fit with the BLAS library's default thread count against one thread.

A primitive is fitted on 100 demonstrations of the demo dataset (their normalised
fingertips; joint angles left for later), with the default cluster count and with c = 24,
once with the BLAS pools as the library starts them and once capped at one thread
(``studio.threads.fit_threads``, what every fit of the studio runs under); the two are
interleaved, repeat by repeat, so that a change of the machine's load hits both alike.
Printed: the median times of both and the largest difference between their time centres
(the same result). ``--load N`` keeps N other processes busy meanwhile (a server running
other fits, or a loaded CI machine): where a multi-threaded BLAS suffers most.

Run: ``.venv/bin/python benchmarks/bench_blas_threads.py [DATASET] [--repeats 15] [--load N]``
(default sessions/demo).
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_info

from studio.dataset_store import DatasetStore
from studio.primitives.primitive import GraspPrimitive
from studio.spec import ModelSpec
from studio.threads import fit_threads

N_DEMOS = 100


def demonstrations(dataset: Path) -> tuple[np.ndarray, np.ndarray]:
    """Normalised fingertips (D, 5, N, 3) and joint angles (D, N, 20) of 100 recordings."""
    store = DatasetStore(dataset, warm=False)
    ids = store.ids()[:N_DEMOS]
    if len(ids) < N_DEMOS:
        raise SystemExit(f"{dataset}: {len(ids)} recordings, the benchmark needs {N_DEMOS}")
    pairs = [store.normalised(i) for i in ids]
    return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])


def fit_once(tips: np.ndarray, q: np.ndarray, c: int) -> tuple[float, np.ndarray]:
    """Seconds of one fit, and its time centres."""
    start = time.perf_counter()
    prim = GraspPrimitive("bench", ModelSpec(n_clusters=c)).fit_arrays(tips, q, lazy_joints=True)
    seconds = time.perf_counter() - start
    return seconds, np.asarray(prim.fingertip_model_.time_centers_)


def interleaved(tips: np.ndarray, q: np.ndarray, c: int, repeats: int) -> dict[str, list]:
    """Per repeat one fit with the default BLAS threads, one with one thread."""
    runs: dict[str, list] = {"default": [], "one": []}
    for _ in range(repeats):
        runs["default"].append(fit_once(tips, q, c))
        with fit_threads(1):
            runs["one"].append(fit_once(tips, q, c))
    return runs


def busy(stop) -> None:
    """Keep one core busy until ``stop`` is set."""
    while not stop.is_set():
        sum(range(10_000))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", nargs="?", type=Path, default=Path("sessions/demo"))
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--load", type=int, default=0, help="busy processes meanwhile")
    args = parser.parse_args()
    tips, q = demonstrations(args.dataset)
    pools = [(p["internal_api"], p["num_threads"]) for p in threadpool_info()]
    print(f"{N_DEMOS} demonstrations, {args.load} busy processes, BLAS pools: {pools}")
    stop = multiprocessing.Event()
    load = [multiprocessing.Process(target=busy, args=(stop,)) for _ in range(args.load)]
    for proc in load:
        proc.start()
    try:
        for c in (ModelSpec().n_clusters, 24):
            fit_once(tips, q, c)  # warm-up: imports, caches
            runs = interleaved(tips, q, c, args.repeats)
            t_default = statistics.median(r[0] for r in runs["default"])
            t_one = statistics.median(r[0] for r in runs["one"])
            diff = float(np.max(np.abs(runs["default"][0][1] - runs["one"][0][1])))
            print(
                f"c = {c:2d}: default BLAS threads {t_default * 1e3:8.1f} ms   "
                f"one thread {t_one * 1e3:8.1f} ms   ({t_default / t_one:.1f}x)   "
                f"largest time-centre difference {diff:.2e}"
            )
    finally:
        stop.set()
        for proc in load:
            proc.join()


if __name__ == "__main__":
    main()
