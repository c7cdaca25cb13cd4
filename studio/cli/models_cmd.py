"""``studio hand-models``: regenerate models/hand.urdf and models/hand.xml from the hand spec."""

from __future__ import annotations

import argparse
from pathlib import Path

from studio.cli.output import print_json


def add_parser(sub) -> None:
    p = sub.add_parser(
        "hand-models",
        help="regenerate the hand's URDF and MJCF from its one Python definition",
        description="Write models/hand.urdf (Pinocchio, viser) and models/hand.xml (MuJoCo) "
        "from studio.hand.spec. With --check, only report whether the files are current.",
    )
    p.add_argument("--out", type=Path, default=Path("models"), help="folder (default: models)")
    p.add_argument(
        "--check", action="store_true", help="exit 1 if the files differ from a fresh generation"
    )
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from studio.hand.generate import check_models_current, write_models

    if args.check:
        stale = [str(p) for p in check_models_current(args.out)]
        if args.json:
            print_json({"out": str(args.out), "stale": stale})
        else:
            print("models are current" if not stale else "stale: " + ", ".join(stale))
        return 1 if stale else 0
    paths = [str(p) for p in write_models(args.out)]
    if args.json:
        print_json({"written": paths})
    else:
        print("wrote " + ", ".join(paths))
    return 0
