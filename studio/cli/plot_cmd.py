"""``studio plot-model LIB.json --grasp NAME --out FIG.png``: the paper's Fig. 9."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from studio.cli.output import check_image_path, print_json
from studio.hand.joints import FINGERS


def add_parser(sub) -> None:
    p = sub.add_parser(
        "plot-model",
        help="plot original (red) and model (blue) fingertip trajectories of a grasp",
        description="Draw the paper's Fig. 9 for one grasp of a library: each finger's x, y, z "
        "over normalised time, the demonstration(s) in red, the TS model in blue with its time "
        "centres (dotted) and the cluster centres V that recognition compares (eq. 10, "
        "dots). Without --recording the model drawn is the library's grasp model and the "
        "originals are every demonstration of the grasp in --data DATASET. With --recording "
        "FILE the model drawn is fitted on the recording(s) alone, with the library's "
        "parameters, and the library's grasp model is drawn lighter for comparison.",
    )
    p.add_argument("library", type=Path, help="library file written by 'studio fit'")
    p.add_argument("--grasp", required=True, help="grasp label")
    p.add_argument(
        "--recording",
        type=Path,
        action="append",
        default=[],
        help="a .mcap recording: draw it and its own model (repeatable: one model of all)",
    )
    p.add_argument(
        "--data", type=Path, help="dataset folder: draw every demonstration of the grasp"
    )
    p.add_argument("--out", type=Path, required=True, help="image file (.png, .svg, .pdf)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def plural(n: int, word: str) -> str:
    """``1 demonstration``, ``12 demonstrations``."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def drawn_centres(prim) -> tuple[np.ndarray, np.ndarray, str]:
    """The cluster centres to draw with a primitive's model: those recognition uses.

    Returns:
        time coordinates (5, c) [steps], the centre matrix V (5, c, 3) [m] (eq. 10,
        ``prim.centers_``) and a legend text saying what V is. With one demonstration V is
        that demonstration's own clustering, whose time centres are the drawn model's (the
        model is fitted on the same samples).
    """
    times, centres = np.asarray(prim.center_times_), np.asarray(prim.centers_)
    if prim.n_demos_ == 1:
        what = "V: the demonstration's cluster centres"
    elif prim.combine == "pooled":
        what = f"V: cluster centres of one fit of the {prim.n_demos_} pooled demonstrations"
    else:
        what = f"V: mean of the {prim.n_demos_} demonstrations' cluster centres"
    return times, centres, what + " (eq. 10, used for recognition)"


def _model_text(prim, source: str) -> str:
    return f"TS model of {source} ({plural(prim.n_demos_, 'demonstration')})"


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from studio.primitives import GraspLibrary, GraspPrimitive
    from studio.primitives.library import KinematicsCache
    from studio.primitives.normalise import normalised_demo, step_times
    from studio.recordings.dataset import load_dataset
    from studio.recordings.mcap_io import read_recording

    check_image_path(args.out)
    lib = GraspLibrary.load(args.library)
    library_prim = lib[args.grasp]
    kin = KinematicsCache()
    recordings = [read_recording(p) for p in args.recording]
    dataset = []
    if args.data:
        drawn = {r.content_hash for r in recordings}  # a --recording is not drawn twice
        dataset = [
            r
            for r in load_dataset(args.data).recordings.values()
            if r.label == args.grasp and r.content_hash not in drawn
        ]
    if recordings:
        shown = GraspPrimitive(args.grasp, lib.spec).fit(recordings, kin)
        names = ", ".join(p.name for p in args.recording)
        shown_text = _model_text(shown, names)
        comparison = library_prim
    else:
        shown, shown_text, comparison = library_prim, _model_text(library_prim, "the library"), None
    originals = recordings + dataset
    tips = [normalised_demo(r, kin, shown.n_steps)[0] * 1e3 for r in originals]
    t_steps = step_times(shown.n_steps)
    t_fine = np.linspace(t_steps[0], t_steps[-1], 200)
    model = shown.fingertips(t_fine) * 1e3
    other = comparison.fingertips(t_fine) * 1e3 if comparison is not None else None
    model_times = np.asarray(shown.fingertip_model_.time_centers_)
    v_times, v, v_text = drawn_centres(shown)
    fig, axes = plt.subplots(5, 3, figsize=(11, 12.5), sharex=True)
    for f, finger in enumerate(FINGERS):
        for c, coord in enumerate("xyz"):
            ax = axes[f, c]
            for i, tip in enumerate(tips):
                own = i < len(recordings) or not recordings  # fitted into the blue model
                label = None
                if i == 0:
                    label = "original"
                elif recordings and i == len(recordings):
                    label = "other demonstrations of the grasp (--data)"
                ax.plot(
                    t_steps,
                    tip[f, :, c],
                    color="red" if own else "salmon",
                    lw=0.8 if own else 0.6,
                    alpha=0.7 if own else 0.5,
                    label=label,
                )
            if other is not None:
                ax.plot(
                    t_fine,
                    other[f, :, c],
                    color="cornflowerblue",
                    lw=1.2,
                    ls="--",
                    alpha=0.7,
                    label=_model_text(comparison, "the library"),
                )
            ax.plot(t_fine, model[f, :, c], color="blue", lw=1.6, label=shown_text)
            for k, tc in enumerate(model_times[f]):
                ax.axvline(
                    tc,
                    color="0.6",
                    lw=0.6,
                    ls=":",
                    label="time centres of the blue model" if k == 0 else None,
                )
            ax.plot(v_times[f], v[f, :, c] * 1e3, "o", color="blue", ms=3, label=v_text)
            if f == 0:
                ax.set_title(coord)
            if c == 0:
                ax.set_ylabel(f"{finger} [mm]")
    for ax in axes[-1]:
        ax.set_xlabel("time step")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    fig.legend(unique.values(), unique.keys(), loc="lower center", ncol=2, fontsize=8)
    spec = lib.spec
    red = len(recordings) if recordings else len(dataset)
    others = (
        f", {plural(len(dataset), 'other demonstration')} of the grasp, light red"
        if recordings and dataset
        else ""
    )
    fig.suptitle(
        f"{args.grasp}: {shown_text}, blue\noriginal: {plural(red, 'demonstration')}, red"
        f"{others}; c = {spec.n_clusters}, {spec.method}, combine {spec.combine}"
    )
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.1, top=0.92, hspace=0.2, wspace=0.25)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    plt.close(fig)
    doc: dict[str, Any] = {
        "out": str(args.out),
        "grasp": args.grasp,
        "originals": len(tips),
        "model": {
            "source": "recording" if recordings else "library",
            "recordings": [str(p) for p in args.recording],
            "demonstrations": shown.n_demos_,
            "n_clusters": spec.n_clusters,
            "method": spec.method,
            "combine": spec.combine,
        },
        "comparison": (
            None
            if comparison is None
            else {"source": "library", "demonstrations": comparison.n_demos_}
        ),
        "centres": {
            "what": v_text,
            # how far V's time coordinates lie from the drawn model's time centres [steps]
            "time_offset_max": round(float(np.abs(v_times - model_times).max()), 6),
        },
    }
    if args.json:
        print_json(doc)
    else:
        print(f"wrote {args.out}: {shown_text}, {plural(len(tips), 'original demonstration')}")
    return 0
