"""``studio demo --out sessions/demo --seed 0``: regenerate the embedded demo dataset."""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from studio.cli.output import print_json, progress_bar


def add_parser(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="generate the synthetic demo dataset from a seed",
        description="Generate the demo dataset: the 15 grasps of the paper's Table 1, each "
        "demonstrated by several simulated operators (hand size, speed, timing and posture "
        "differ), recorded as raw CyberGlove samples with sensor noise and imported through the "
        "glove's sensor map. The same seed gives the same data. The output folder is replaced "
        "as a whole once the new data is complete.",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("sessions/demo"),
        help="dataset folder (default: sessions/demo)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="random seed (default: 0, the committed data)"
    )
    p.add_argument("--operators", type=int, default=4, help="simulated operators (default: 4)")
    p.add_argument(
        "--demos", type=int, default=3, help="demonstrations per operator and grasp (default: 3)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def write_demo(
    out: Path, seed: int = 0, operators: int = 4, demos: int = 3, show_progress: bool = False
) -> int:
    """Generate the demo data into ``out`` (replacing it whole); returns the recording count."""
    from studio.demo import generate_demo
    from studio.recordings.dataset import save_recordings

    recs = generate_demo(seed=seed, n_operators=operators, demos_per_operator=demos)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        with progress_bar(len(recs), "writing", enabled=show_progress) as bar:
            save_recordings(staging, recs, progress=bar.update)
        if out.exists():
            old = out.with_name(f".{out.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            out.rename(old)
            staging.rename(out)
            shutil.rmtree(old)
        else:
            staging.rename(out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return len(recs)


def run(args: argparse.Namespace) -> int:
    n = write_demo(args.out, args.seed, args.operators, args.demos, show_progress=not args.json)
    if args.json:
        print_json({"out": str(args.out), "seed": args.seed, "recordings": n})
    else:
        print(f"wrote {n} demo recordings (seed {args.seed}) to {args.out}")
    return 0
