"""Tune the cluster count c and plot the paper's Fig. 9.

Shows how to *explore* models without touching the library: for each c, fit one grasp with
``Workspace.explore`` and read its two error figures per finger from
``GraspPrimitive.summary()``:

- ``approximation_mm``: the TS model against the demonstrations' mean trajectory. It
  falls as c rises: more clusters follow the motion more closely.
- ``spread_mm``: the demonstrations about their mean trajectory. A property of the data,
  the same for every c: no model can get closer to *every* demonstration than this.

Then it draws Fig. 9 of Palm & Iliev (c = 10 by default): each finger's x, y, z over normalised
time, the original demonstrations in red, the TS model in blue and its time centres as
dotted lines, using only public objects (``FitResult.tips``, ``primitive.fingertips(t)``,
``primitive.fingertip_model_.time_centers_``).

Run it::

    python examples/02_tune_clusters_fig9.py                      # cylinder, c = 3 5 10 15
    python examples/02_tune_clusters_fig9.py --grasp hammer -c 4 8 --fig-c 8 --out fig9.png
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import studio

DEMO = Path(__file__).resolve().parent.parent / "sessions" / "demo"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "dataset", nargs="?", type=Path, default=DEMO, help=f"dataset folder (default {DEMO})"
    )
    p.add_argument("--grasp", default="cylinder", help="grasp label (default cylinder)")
    p.add_argument(
        "-c",
        "--clusters",
        type=int,
        nargs="+",
        default=[3, 5, 10, 15],
        help="cluster counts to compare (default 3 5 10 15)",
    )
    p.add_argument(
        "--fig-c",
        type=int,
        default=10,
        help="c of the model Fig. 9 shows (default 10, the paper's)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path(tempfile.gettempdir()) / "studio-fig9.png",
        help="PNG to write (default: studio-fig9.png in the temporary folder)",
    )
    return p.parse_args(argv)


def error_figures(summary: dict) -> tuple[dict[str, float], dict[str, float] | None]:
    """The approximation and spread per finger [mm].

    A summary without the two split figures (an older studio) has only
    ``fingertip_rms_mm``, the model against every demonstration: shown as the
    approximation, spread unknown."""
    if "approximation_mm" in summary:
        return summary["approximation_mm"], summary.get("spread_mm")
    return summary["fingertip_rms_mm"], None


def print_table(rows: list[tuple[int, dict[str, float], dict[str, float] | None]]) -> None:
    """Approximation per c; the spread once (it does not depend on c)."""
    fingers = list(rows[0][1])
    print(f"{'[mm]':<18}" + "".join(f"{f:>9}" for f in fingers))
    for c, approximation, _ in rows:
        print(
            f"{f'approximation c={c}':<18}" + "".join(f"{approximation[f]:9.3f}" for f in fingers)
        )
    spread = rows[0][2]
    if spread is not None:
        print(f"{'spread (any c)':<18}" + "".join(f"{spread[f]:9.3f}" for f in fingers))


def plot_fig9(found: studio.FitResult, out: Path) -> None:
    """Fig. 9: originals (red), TS model (blue), time centres (dotted), per finger and axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    prim = found.primitive
    fingers = list(error_figures(prim.summary(joints=False))[0])  # finger names, in order
    tips = np.asarray(found.tips) * 1e3  # (D, 5, N, 3) [mm]
    steps = np.arange(1, tips.shape[2] + 1, dtype=float)  # normalised time 1..N
    fine = np.linspace(steps[0], steps[-1], 200)
    model = prim.fingertips(fine) * 1e3  # (5, G, 3) [mm]
    centres = np.asarray(prim.fingertip_model_.time_centers_)  # (5, c)

    fig, axes = plt.subplots(len(fingers), 3, figsize=(11, 12.5), sharex=True)
    for f, finger in enumerate(fingers):
        for k, coord in enumerate("xyz"):
            ax = axes[f, k]
            for d, demo in enumerate(tips):
                ax.plot(
                    steps, demo[f, :, k], color="red", lw=0.7, alpha=0.6,
                    label="original" if d == 0 else None,
                )  # fmt: skip
            ax.plot(fine, model[f, :, k], color="blue", lw=1.6, label="TS model")
            for i, tc in enumerate(centres[f]):
                ax.axvline(
                    tc, color="0.6", lw=0.6, ls=":", label="time centres" if i == 0 else None
                )
            if f == 0:
                ax.set_title(coord)
            if k == 0:
                ax.set_ylabel(f"{finger} [mm]")
    for ax in axes[-1]:
        ax.set_xlabel("time step")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3)
    fig.suptitle(
        f"{prim.label}: {len(tips)} demonstrations (red), TS model (blue), "
        f"c = {prim.spec.n_clusters}"
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    ws = studio.Workspace.open(args.dataset)
    fits: dict[int, studio.FitResult] = {}
    for c in dict.fromkeys([*args.clusters, args.fig_c]):
        # explore: fit a primitive to look at; ws.library stays as it is
        fits[c] = ws.explore(studio.ModelSpec(n_clusters=c), label=args.grasp)
    rows = [(c, *error_figures(fits[c].primitive.summary(joints=False))) for c in args.clusters]
    shown = fits[args.fig_c]
    print(f"{args.grasp}: {len(shown.recording_ids)} demonstrations")
    print_table(rows)
    plot_fig9(shown, args.out)
    print(f"wrote Fig. 9 (c = {args.fig_c}) to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
