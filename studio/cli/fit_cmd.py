"""``studio fit DATASET --out LIB.json``: learn one grasp primitive per grasp label."""

from __future__ import annotations

import argparse
from pathlib import Path

from studio.cli.output import print_json, print_table, progress_bar
from studio.hand.joints import FINGERS


def add_model_options(p: argparse.ArgumentParser) -> None:
    """The TS model options shared by fit, evaluate and serve."""
    from studio.fuzzy import ESTIMATORS, METHODS, PROJECTIONS
    from studio.primitives import COMBINE_MODES

    g = p.add_argument_group("model")
    g.add_argument(
        "--clusters",
        type=int,
        default=10,
        help="clusters c per model (default 10, as in the paper)",
    )
    g.add_argument(
        "--m", type=float, default=2.0, help="fuzzifier m > 1 of the clustering (default 2.0)"
    )
    g.add_argument(
        "--m-proj",
        type=float,
        default=2.0,
        help="fuzzifier of the time memberships, eq. (5) (default 2.0)",
    )
    g.add_argument(
        "--method", choices=METHODS, default="fce", help="product-space clustering (default fce)"
    )
    g.add_argument(
        "--alpha", type=float, default=None, help="elliptotype alpha in [0, 1] (fce only)"
    )
    g.add_argument(
        "--gamma",
        type=float,
        default=None,
        help="GK only: blend of each cluster covariance with a scaled identity, in [0, 1] "
        "(Babuska's regularisation; 0 = plain GK, e.g. 0.5 gives evenly spread time centres)",
    )
    g.add_argument(
        "--projection",
        choices=PROJECTIONS,
        default=None,
        help="time projection variant (method.md section 3)",
    )
    g.add_argument(
        "--estimator",
        choices=ESTIMATORS,
        default=None,
        help="affine models: local or global least squares",
    )
    g.add_argument(
        "--combine",
        choices=COMBINE_MODES,
        default="mean",
        help=(
            "how demonstrations make one model for recognition "
            "(default mean: measured best, see README)"
        ),
    )
    g.add_argument(
        "--steps", type=int, default=33, help="time steps per normalised demonstration (default 33)"
    )


def model_params_from(args: argparse.Namespace) -> dict:
    params = {
        "n_clusters": args.clusters,
        "m": args.m,
        "m_proj": args.m_proj,
        "method": args.method,
    }
    for key in ("alpha", "gamma", "projection", "estimator"):
        if getattr(args, key) is not None:
            params[key] = getattr(args, key)
    return params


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
    add_model_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from studio.primitives import GraspLibrary
    from studio.recordings.dataset import load_dataset

    recs = list(load_dataset(args.dataset).recordings.values())
    lib = GraspLibrary(model_params_from(args), args.combine, args.steps)
    n_labels = len({r.label for r in recs})
    with progress_bar(n_labels, "fitting", enabled=not args.json) as bar:
        lib.fit(recs, progress=lambda label: (bar.set_postfix_str(label), bar.update()))
    lib.save(args.out)
    summaries = [lib[label].summary() for label in lib.labels]
    if args.json:
        print_json({"out": str(args.out), "params": lib.to_dict()["params"], "grasps": summaries})
        return 0
    print(f"fitted {len(summaries)} grasps from {len(recs)} recordings -> {args.out}")
    rows = [
        [
            s["label"],
            s["demonstrations"],
            *[s["fingertip_rms_mm"][f] for f in FINGERS],
            " ".join(f"{t:.2f}" for t in s["time_centers"][0]),
        ]
        for s in summaries
    ]
    print_table(
        ["grasp", "demos", *[f"{f} [mm]" for f in FINGERS], "time centres (index finger)"],
        rows,
        title="modelling error (RMS over the demonstrations) per finger",
    )
    return 0
