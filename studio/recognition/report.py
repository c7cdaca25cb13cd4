"""Recognition reports: rates per grasp in the layout of the paper's Table 1, confusion
matrices, and the baselines beside the TS recogniser on the same splits."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from studio.recognition.merge import ClassMerger

BANDS = ((">= 75 %", 0.75, 1.01), ("50-75 %", 0.5, 0.75), ("< 50 %", -0.01, 0.5))
"""The paper's Table 1 bands of recognition rate."""


@dataclass
class MethodResult:
    """Held-out predictions of one recogniser, after merging classes.

    Attributes:
        name: recogniser name (``ts``, ``hmm``, ``dtw``).
        classes: class names, in table order.
        true: true class per recording.
        predicted: predicted class per recording.
        seconds: wall time of the whole evaluation [s].
    """

    name: str
    classes: list[str]
    true: list[str]
    predicted: list[str]
    seconds: float

    @property
    def rates(self) -> dict[str, float]:
        """Recognition rate per class, in [0, 1]."""
        t, p = np.array(self.true), np.array(self.predicted)
        return {c: float(np.mean(p[t == c] == c)) for c in self.classes if np.any(t == c)}

    @property
    def mean_rate(self) -> float:
        """Mean of the per-class rates (the paper's average over Table 1)."""
        return float(np.mean(list(self.rates.values())))

    @property
    def accuracy(self) -> float:
        return float(np.mean(np.array(self.true) == np.array(self.predicted)))

    def confusion(self) -> np.ndarray:
        """Counts, shape (n_classes, n_classes): row = true class, column = predicted."""
        index = {c: i for i, c in enumerate(self.classes)}
        out = np.zeros((len(self.classes), len(self.classes)), dtype=int)
        for t, p in zip(self.true, self.predicted, strict=True):
            if p in index:
                out[index[t], index[p]] += 1
        return out

    def to_dict(self) -> dict:
        return {
            "method": self.name,
            "mean_rate": self.mean_rate,
            "accuracy": self.accuracy,
            "seconds": self.seconds,
            "rates": self.rates,
            "bands": table_bands(self.rates),
            "classes": self.classes,
            "confusion": self.confusion().tolist(),
        }


def merged_result(
    name: str, labels: Sequence[str], predicted: Sequence[str], merger: ClassMerger, seconds: float
) -> MethodResult:
    return MethodResult(
        name, merger.classes, [merger(x) for x in labels], [merger(x) for x in predicted], seconds
    )


def table_bands(rates: dict[str, float]) -> dict[str, list[str]]:
    """Classes per band of the paper's Table 1, best first within a band."""
    out: dict[str, list[str]] = {}
    for band, lo, hi in BANDS:
        members = [c for c in rates if lo <= rates[c] < hi]
        out[band] = sorted(members, key=lambda c: (-rates[c], c))
    return out


def plot_reliability(ax, bins: Sequence[dict], calibration_error: float | None = None) -> None:
    """A reliability diagram on ``ax``: per bin of the answer's calibrated probability,
    the observed frequency of a right answer (bars, with the count of recordings) against
    the diagonal of perfect calibration (bins from
    :func:`~studio.recognition.calibration.reliability_bins`)."""
    width = bins[0]["high"] - bins[0]["low"]
    ax.plot([0, 1], [0, 1], color="grey", linestyle="--", linewidth=1, label="calibrated")
    for b in bins:
        if not b["count"]:
            continue
        ax.bar(b["low"], b["frequency"], width=width, align="edge", color="#4c72b0",
               edgecolor="white", alpha=0.85)  # fmt: skip
        ax.plot(b["probability"], b["frequency"], "o", color="#c44e52", markersize=4)
        ax.text(b["low"] + width / 2, min(b["frequency"] + 0.02, 0.97), str(b["count"]),
                ha="center", fontsize=6)  # fmt: skip
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_aspect("equal")
    ax.set_xlabel("calibrated probability of the answer")
    ax.set_ylabel("observed frequency right")
    err = (
        "" if calibration_error is None else f": calibration error {100 * calibration_error:.1f} %"
    )
    ax.set_title("ts reliability" + err)


def plot_confusions(
    results: Sequence[MethodResult],
    path,
    title: str = "",
    reliability: Sequence[dict] = (),
    calibration_error: float | None = None,
) -> None:
    """Confusion matrices of every recogniser side by side (row-normalised), and with
    ``reliability`` bins the TS recogniser's reliability diagram (:func:`plot_reliability`)
    with its calibration error, to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(results)
    k = len(results[0].classes)
    panels = n + (1 if reliability else 0)
    fig, axes = plt.subplots(1, panels, figsize=(5.2 * panels + 1, 5.2 + 0.12 * k), squeeze=False)
    if reliability:
        plot_reliability(axes[0][n], reliability, calibration_error)
    for ax, res in zip(axes[0][:n], results, strict=True):
        conf = res.confusion().astype(float)
        conf /= np.maximum(conf.sum(axis=1, keepdims=True), 1)
        ax.imshow(conf, cmap="Blues", vmin=0, vmax=1)
        ax.set_xticks(range(k), res.classes, rotation=90, fontsize=7)
        ax.set_yticks(range(k), res.classes if ax is axes[0][0] else [""] * k, fontsize=7)
        for i in range(k):
            for j in range(k):
                if conf[i, j] >= 0.005:
                    ax.text(
                        j,
                        i,
                        f"{100 * conf[i, j]:.0f}",
                        ha="center",
                        va="center",
                        fontsize=6,
                        color="white" if conf[i, j] > 0.5 else "black",
                    )
        ax.set_title(f"{res.name}: mean {100 * res.mean_rate:.1f} %")
        ax.set_xlabel("recognised as")
    axes[0][0].set_ylabel("true grasp")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
