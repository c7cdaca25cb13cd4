"""``studio classify FILE... --models LIB.json``: rank every grasp model for recordings."""

from __future__ import annotations

import argparse
from pathlib import Path

from studio.cli.output import print_json, print_table


def add_parser(sub) -> None:
    from studio.recognition.classify import DEFAULT_NORM, NORMS

    p = sub.add_parser(
        "classify",
        help="rank the grasp models of a library for recordings (norm between centre matrices)",
        description="Cluster each recording the way the library's models were clustered and "
        "rank every grasp model by the norm of eq. (12) between cluster-centre matrices, "
        "smallest first. Recordings are .mcap files or a dataset folder.",
    )
    p.add_argument(
        "files", nargs="+", type=Path, metavar="FILE", help=".mcap recordings or dataset folders"
    )
    p.add_argument("--models", type=Path, required=True, help="library written by 'studio fit'")
    p.add_argument(
        "--norm",
        choices=NORMS,
        default=DEFAULT_NORM,
        help=f"l1: elementwise 1-norm (the paper's), fro: Frobenius (default {DEFAULT_NORM})",
    )
    p.add_argument(
        "--merge",
        default="",
        help="merged classes: 'a,b,c;d,e' (grasp labels) or 'paper' for the paper's "
        "(hammer,screwdriver,penholder; small_plane,big_plane; precision_sphere,precision_cube)",
    )
    p.add_argument(
        "--top",
        type=int,
        default=5,
        help="models to show per recording (default 5; --json has all)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def load_recordings(paths: list[Path]):
    """(name, Recording) pairs from .mcap files and dataset folders."""
    from studio.recordings.dataset import load_dataset
    from studio.recordings.mcap_io import read_recording

    out = []
    for path in paths:
        if path.is_dir():
            out += sorted(load_dataset(path).recordings.items())
        else:
            out.append((path.stem, read_recording(path)))
    return out


def run(args: argparse.Namespace) -> int:
    from studio.primitives import GraspLibrary
    from studio.recognition.classify import classify
    from studio.recognition.merge import parse_groups

    lib = GraspLibrary.load(args.models)
    named = load_recordings(args.files)
    rankings = classify([r for _, r in named], lib, args.norm, parse_groups(args.merge))
    if args.json:
        print_json(
            {
                "models": str(args.models),
                "norm": args.norm,
                "results": [
                    {"recording": name, "label": rec.label, **rk.to_dict()}
                    for (name, rec), rk in zip(named, rankings, strict=True)
                ],
            }
        )
        return 0
    rows = []
    for (name, rec), rk in zip(named, rankings, strict=True):
        top = ", ".join(
            f"{c} {n * 1e3:.0f}"
            for c, n in list(zip(rk.classes, rk.norms, strict=True))[: args.top]
        )
        rows.append([name, rec.label or "?", rk.best, top])
    print_table(["recording", "label", "recognised", f"best models ({args.norm} norm [mm])"], rows)
    return 0
