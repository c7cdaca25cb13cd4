"""Fit a grasp library and classify recordings.

Shows the core loop of the Python API: open a dataset folder as a ``studio.Workspace``,
fit one time-clustering Takagi-Sugeno primitive per grasp with the default
``studio.ModelSpec`` (c = 10 clusters, fuzzy c-elliptotypes, 33 time steps), rank a few
recordings against the library, and run a leave-one-out evaluation.

Classification is *held out* by default: a recording that the library was fitted on is
ranked against its grasp's model refitted without it, so the answer is an honest one
(``--in-sample`` ranks against the models as they are).

Run it from anywhere::

    python examples/01_fit_and_classify.py                     # the demo dataset
    python examples/01_fit_and_classify.py sessions/demo --classify 5 --clusters 8
    python examples/01_fit_and_classify.py --no-evaluate       # skip leave-one-out
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import studio

DEMO = Path(__file__).resolve().parent.parent / "sessions" / "demo"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "dataset", nargs="?", type=Path, default=DEMO, help=f"dataset folder (default {DEMO})"
    )
    p.add_argument("--clusters", type=int, default=None, help="c (default: the spec's, 10)")
    p.add_argument(
        "--classify", type=int, default=3, metavar="K", help="classify K recordings (default 3)"
    )
    p.add_argument(
        "--in-sample",
        action="store_true",
        help="rank against the models as they are (not held out)",
    )
    p.add_argument("--no-evaluate", action="store_true", help="skip the leave-one-out run")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    spec = studio.ModelSpec()
    if args.clusters is not None:
        spec = spec.replace(n_clusters=args.clusters)

    start = time.perf_counter()
    ws = studio.Workspace.open(args.dataset)
    print(f"dataset {args.dataset}: {len(ws.recordings)} recordings, {len(ws.labels)} grasps")

    def progress(label: str, done: int, total: int) -> None:
        print(f"  fitted {label} ({done}/{total})")

    library = ws.fit_all(spec, progress)
    print(f"library: {len(library.labels)} grasps, c = {spec.n_clusters}, {spec.method}")

    # a few recordings spread over the dataset (one per grasp as far as K goes)
    ids = sorted(ws.recordings)
    step = max(1, len(ids) // max(1, args.classify))
    targets = ids[::step][: args.classify]
    for result in ws.classify(targets, in_sample=args.in_sample):
        ranking = result.ranking
        mark = "ok" if result.best == result.label else "WRONG"
        print(
            f"{result.name}: best {result.best} ({mark}), "
            f"confidence {ranking.confidences[0]:.2f}, norm {ranking.norms[0]:.4f}"
        )
        print(f"  {ranking.answer}")

    if not args.no_evaluate:
        report = ws.evaluate(spec, scheme="loo", baselines=())
        ts = report.results[0]
        print(
            f"leave-one-out over {report.recordings} recordings: mean rate "
            f"{ts.mean_rate:.1%} (accuracy {ts.accuracy:.1%})"
        )
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
