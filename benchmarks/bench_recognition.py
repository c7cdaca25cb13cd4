"""Benchmark: how long held-out recognition takes, TS and both baselines.

Run: ``.venv/bin/python benchmarks/bench_recognition.py`` (``--quick``: the demo only).

Times leave-one-out of

- the demo (``sessions/demo``, 180 recordings, 15 grasps), and
- a 168-recording set of 6 grasps x 28 (4 generated operators x 7 demonstrations,
  ``generate_demo(seed=1)``, the grasps of an everyday set: big_bottle, cylinder, hammer,
  precision_sphere, screwdriver, small_ball),

with ``evaluate_recordings`` as ``studio evaluate`` runs it (folds over every core). It
prints per method the wall time [s] and the CPU time [s] of this process and its
workers: on a shared machine the wall time depends on the other load, the CPU time
divided by the cores is what it takes on an idle one. The target is 60 s of wall time per
set on a 2-core machine.

The recordings are made in memory; nothing is written.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

from studio.demo.dataset import generate_demo
from studio.recognition.evaluate import evaluate_recordings
from studio.recordings.recording import Recording
from studio.spec import ModelSpec
from studio.workspace import Workspace

EVERYDAY = ("big_bottle", "cylinder", "hammer", "precision_sphere", "screwdriver", "small_ball")


def cpu_seconds() -> float:
    """User + system CPU time [s] of this process and its finished children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def everyday_set() -> list[Recording]:
    """The 168-recording, 6-grasp generated set."""
    recs = generate_demo(seed=1, n_operators=4, demos_per_operator=7)
    return [r for r in recs if r.label in EVERYDAY]


def time_methods(name: str, recs: list[Recording], baselines: tuple[str, ...]) -> None:
    """Leave-one-out of ``recs``: one line per method and the total."""
    stamps: dict[str, tuple[float, float]] = {}

    def progress(stage: str, done: int, total: int) -> None:
        if done == 0:
            stamps[stage] = (time.perf_counter(), cpu_seconds())

    wall0, cpu0 = time.perf_counter(), cpu_seconds()
    report = evaluate_recordings(recs, ModelSpec(), "loo", baselines=baselines, progress=progress)
    wall, cpu = time.perf_counter() - wall0, cpu_seconds() - cpu0
    print(f"{name}: {len(recs)} recordings, leave one out, {os.cpu_count()} cores")
    for result in report.results:
        rate = 100 * result.mean_rate
        print(f"  {result.name:4s} {result.seconds:6.1f} s wall   mean rate {rate:.1f} %")
    print(f"  all  {wall:6.1f} s wall, {cpu:6.1f} s CPU")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the demo only")
    args = parser.parse_args()
    demo = list(Workspace.open("sessions/demo").recordings.values())
    time_methods("demo", demo, ("hmm", "dtw"))
    if not args.quick:
        time_methods("everyday (generated)", everyday_set(), ("hmm", "dtw"))


if __name__ == "__main__":
    main()
