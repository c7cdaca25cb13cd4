"""``studio plot-model LIB.json --grasp NAME --out FIG.png``: the paper's Fig. 9."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from studio.cli.output import check_image_path, print_json
from studio.hand.joints import FINGERS


def add_parser(sub) -> None:
    p = sub.add_parser(
        "plot-model",
        help="plot original (red) and model (blue) fingertip trajectories of a grasp",
        description="Draw the paper's Fig. 9 for one grasp of a library: each finger's x, y, z "
        "over normalised time, the demonstration(s) in red, the TS model in blue, the time "
        "centres marked. Originals come from --recording FILE and/or every demonstration of "
        "the grasp in --data DATASET.",
    )
    p.add_argument("library", type=Path, help="library file written by 'studio fit'")
    p.add_argument("--grasp", required=True, help="grasp label")
    p.add_argument(
        "--recording",
        type=Path,
        action="append",
        default=[],
        help="a .mcap recording to draw as original (repeatable)",
    )
    p.add_argument(
        "--data", type=Path, help="dataset folder: draw every demonstration of the grasp"
    )
    p.add_argument("--out", type=Path, required=True, help="image file (.png, .svg, .pdf)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from studio.primitives import GraspLibrary
    from studio.primitives.library import KinematicsCache
    from studio.primitives.normalise import normalised_demo, step_times
    from studio.recordings.dataset import load_dataset
    from studio.recordings.mcap_io import read_recording

    check_image_path(args.out)
    lib = GraspLibrary.load(args.library)
    prim = lib[args.grasp]
    originals = [read_recording(p) for p in args.recording]
    if args.data:
        originals += [
            r for r in load_dataset(args.data).recordings.values() if r.label == args.grasp
        ]
    kin = KinematicsCache()
    tips = [normalised_demo(r, kin, prim.n_steps)[0] for r in originals]
    t_steps = step_times(prim.n_steps)
    t_fine = np.linspace(t_steps[0], t_steps[-1], 200)
    model = prim.fingertips(t_fine) * 1e3
    centers = prim.fingertip_model_.time_centers_
    fig, axes = plt.subplots(5, 3, figsize=(11, 12), sharex=True)
    for f, finger in enumerate(FINGERS):
        for c, coord in enumerate("xyz"):
            ax = axes[f, c]
            for tip in tips:
                ax.plot(t_steps, tip[f, :, c] * 1e3, color="red", lw=0.8, alpha=0.6)
            ax.plot(t_fine, model[f, :, c], color="blue", lw=1.6)
            for tc in centers[f]:
                ax.axvline(tc, color="0.7", lw=0.6, ls=":")
            ax.plot(
                centers[f],
                prim.fingertip_model_.output_centers_[f, :, c] * 1e3,
                "o",
                color="blue",
                ms=3,
            )
            if f == 0:
                ax.set_title(coord)
            if c == 0:
                ax.set_ylabel(f"{finger} [mm]")
    for ax in axes[-1]:
        ax.set_xlabel("time step")
    fig.suptitle(
        f"{args.grasp}: original (red, {len(tips)} demonstrations) and TS model (blue), "
        f"c = {centers.shape[1]}"
    )
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    plt.close(fig)
    if args.json:
        print_json({"out": str(args.out), "grasp": args.grasp, "originals": len(tips)})
    else:
        print(f"wrote {args.out} ({len(tips)} original demonstration(s))")
    return 0
