"""``studio evaluate DATASET``: held-out recognition rates, in the layout of the paper's Table 1."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from studio.cli.fit_cmd import add_model_options, model_params_from
from studio.cli.output import check_image_path, print_json, print_table, progress_bar

BASELINES = ("hmm", "dtw")


def add_parser(sub) -> None:
    from studio.recognition.classify import DEFAULT_NORM, NORMS
    from studio.recognition.splits import SCHEMES
    from studio.recognition.ts_evaluation import FEATURES

    p = sub.add_parser(
        "evaluate",
        help="held-out recognition rates per grasp, with HMM and DTW baselines on the same splits",
        description="Recognise every recording with models fitted without it (loo: leave one "
        "recording out; loso: leave one subject/operator out; kfold: stratified k-fold) and "
        "report the rate per grasp in the bands of the paper's Table 1 (>= 75 %, 50-75 %, < 50 %), "
        "the mean, and the same for the baselines: an HMM per grasp and nearest neighbour with "
        "dynamic time warping, both on joint angles.",
    )
    p.add_argument("dataset", type=Path, help="dataset folder")
    p.add_argument("--scheme", choices=SCHEMES, default="loo", help="held-out scheme (default loo)")
    p.add_argument("--folds", type=int, default=5, help="k for --scheme kfold (default 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the k-fold shuffle (default 0)")
    p.add_argument(
        "--norm", choices=NORMS, default=DEFAULT_NORM, help=f"matrix norm (default {DEFAULT_NORM})"
    )
    p.add_argument(
        "--features",
        choices=FEATURES,
        default="fingertips",
        help="what the centre matrices hold (default fingertips)",
    )
    p.add_argument("--merge", default="", help="merged classes: 'a,b,c;d,e' or 'paper'")
    p.add_argument(
        "--baselines", default="hmm,dtw", help="comma-separated baselines to run: hmm, dtw, or none"
    )
    p.add_argument("--plot", type=Path, help="write the confusion matrices to this PNG")
    p.add_argument(
        "--json",
        dest="json_out",
        type=Path,
        metavar="OUT",
        help="write the full report as JSON to OUT ('-' for stdout)",
    )
    add_model_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from studio.atomic import atomic_write_text
    from studio.errors import ParameterError, choices
    from studio.recognition.baselines import DTWNearestNeighbour, HMMClassifier, cross_validate
    from studio.recognition.merge import ClassMerger, parse_groups
    from studio.recognition.report import merged_result, plot_confusions, table_bands
    from studio.recognition.ts_evaluation import ts_held_out_predictions
    from studio.recordings.dataset import load_dataset

    names = [b.strip() for b in args.baselines.split(",") if b.strip() and b.strip() != "none"]
    unknown = [b for b in names if b not in BASELINES]
    if unknown:
        raise ParameterError(
            f"unknown baseline(s) {unknown}; valid: {choices(BASELINES + ('none',))}"
        )
    if args.plot:
        check_image_path(args.plot)
    recs = list(load_dataset(args.dataset).recordings.values())
    labels = [r.label for r in recs]
    merger = ClassMerger(parse_groups(args.merge), sorted(set(labels)))
    quiet = args.json_out is not None and str(args.json_out) == "-"
    results = []
    t0 = time.perf_counter()
    with progress_bar(1, "TS recognition", enabled=not quiet) as bar:
        predicted = ts_held_out_predictions(
            recs,
            model_params_from(args),
            args.scheme,
            args.combine,
            args.norm,
            args.steps,
            args.features,
            args.folds,
            args.seed,
            progress=lambda i, n: (setattr(bar, "total", n), bar.update(1)),
        )
    results.append(merged_result("ts", labels, predicted, merger, time.perf_counter() - t0))
    factories = {"hmm": HMMClassifier, "dtw": DTWNearestNeighbour}
    for name in names:
        t0 = time.perf_counter()
        cv = cross_validate(factories[name](), recs, args.scheme, args.folds, args.seed)
        results.append(
            merged_result(name, cv.labels, cv.predicted, merger, time.perf_counter() - t0)
        )
    report = {
        "dataset": str(args.dataset),
        "recordings": len(recs),
        "scheme": args.scheme,
        "params": {
            **model_params_from(args),
            "combine": args.combine,
            "norm": args.norm,
            "features": args.features,
            "n_steps": args.steps,
        },
        "merge": args.merge,
        "results": [r.to_dict() for r in results],
    }
    if args.json_out is not None and str(args.json_out) != "-":
        atomic_write_text(args.json_out, json.dumps(report, indent=2))
    if args.plot:
        plot_confusions(
            results, args.plot, f"{args.dataset} ({args.scheme}, {len(recs)} recordings)"
        )
    if args.json_out is not None and str(args.json_out) == "-":
        print_json(report)
        return 0
    ts = results[0]
    rows = []
    for band, classes in table_bands(ts.rates).items():
        for i, c in enumerate(classes):
            rows.append(
                [
                    band if i == 0 else "",
                    c,
                    *[f"{100 * r.rates.get(c, 0.0):.0f} %" for r in results],
                ]
            )
    print(f"{args.dataset}: {len(recs)} recordings, scheme {args.scheme}; bands by the TS rate")
    print_table(["class", "grasp", *[r.name for r in results]], rows)
    print_table(
        ["", "", *[r.name for r in results]],
        [
            ["mean", "(per-grasp rates)", *[f"{100 * r.mean_rate:.1f} %" for r in results]],
            ["time", "", *[f"{r.seconds:.1f} s" for r in results]],
        ],
    )
    if args.plot:
        print(f"confusion matrices: {args.plot}")
    return 0
