"""``studio fit DATASET --out LIB.json``: learn one grasp primitive per grasp label."""

from __future__ import annotations

import argparse
from pathlib import Path

from studio.cli.output import print_json, print_table, progress_bar
from studio.cli.spec_options import add_spec_options, spec_from_args
from studio.hand.joints import FINGERS


def add_parser(sub) -> None:
    p = sub.add_parser(
        "fit",
        help="fit a grasp primitive per grasp of a dataset and export the library (JSON)",
        description="Normalise every demonstration to N time steps, compute fingertips with the "
        "hand model, and fit time-clustering TS models (fingertips and joint angles) per grasp "
        "label. Prints each grasp's time centres and modelling error per finger.",
    )
    p.add_argument("dataset", type=Path, help="dataset folder (sessions/NAME)")
    p.add_argument("--out", type=Path, required=True, help="library file to write (LIB.json)")
    add_spec_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from studio.cli.output import open_workspace

    spec = spec_from_args(args)
    ws = open_workspace(args.dataset)
    recs = list(ws.recordings.values())
    with progress_bar(len(ws.labels), "fitting", enabled=not args.json) as bar:
        lib = ws.fit_all(
            spec, progress=lambda label, i, n: (bar.set_postfix_str(label), bar.update())
        )
    lib.save(args.out)
    summaries = [lib[label].summary() for label in lib.labels]
    if args.json:
        print_json({"out": str(args.out), "spec": spec.to_dict(), "grasps": summaries})
        return 0
    print(f"fitted {len(summaries)} grasps from {len(recs)} recordings -> {args.out}")
    rows = [
        [
            s["label"],
            s["demonstrations"],
            *[
                round(sum(s[key].values()) / len(FINGERS), 3)
                for key in ("approximation_mm", "spread_mm")
            ],
            " ".join(f"{t:.1f}" for t in s["time_centers"][0]),
        ]
        for s in summaries
    ]
    print_table(
        ["grasp", "demos", "approx mm", "spread mm", "time centres (index finger)"],
        rows,
        title="fingertips, mean over the five fingers: approx = RMS of the TS model against the "
        "mean\ntrajectory of the demonstrations (falls as c rises); spread = RMS of the "
        "demonstrations\nabout that mean (the data's, independent of c). Per finger and joint "
        "angles: --json",
    )
    return 0
