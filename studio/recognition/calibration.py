"""Probabilities a person can read: a softmax over held-out distances, temperature fitted
by cross-validation, and how well calibrated they are.

``p_l = exp(-d_l / T) / sum_j exp(-d_j / T)`` over a recording's class distances d (any
classifier's: norms of eq. (12), standardised knn distances, model errors; inf: no model).
T is chosen on a logarithmic grid relative to the distances' scale by the smallest mean
negative log-likelihood of the true class. :func:`cross_fitted` gives each recording the
probabilities of a T fitted on the OTHER folds' recordings only, so the calibration of an
evaluation is itself held out. :func:`expected_calibration_error` summarises a reliability
diagram (confidence of the answer against how often it is right, in bins).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

GRID = np.geomspace(1e-3, 1e2, 101)
"""Temperatures tried, as multiples of the median finite distance."""


def softmax(dist: np.ndarray, temperature: float) -> np.ndarray:
    """Probabilities (R, L) from distances (R, L) at ``temperature`` (same units)."""
    d = np.where(np.isfinite(dist), dist, np.inf)
    z = -(d - d.min(axis=-1, keepdims=True)) / temperature
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def fit_temperature(dist: np.ndarray, true: np.ndarray) -> float:
    """The grid temperature with the smallest mean -log p(true class).

    Args:
        dist: class distances (R, L); true: index of each recording's class (R,).
    """
    finite = dist[np.isfinite(dist)]
    scale = float(np.median(finite)) if finite.size and np.median(finite) > 0 else 1.0
    temps = GRID * scale
    d = np.where(np.isfinite(dist), dist, np.inf)
    z = -(d - d.min(axis=1, keepdims=True))[None] / temps[:, None, None]  # (G, R, L)
    top = z.max(axis=2, keepdims=True)
    log_norm = np.log(np.exp(z - top).sum(axis=2)) + top[..., 0]
    true_z = np.take_along_axis(
        z, np.broadcast_to(true[None, :, None], (len(temps), len(true), 1)), 2
    )
    nll = (log_norm - true_z[..., 0]).mean(axis=1)
    return float(temps[int(np.argmin(nll))])


def cross_fitted(
    dist: np.ndarray, true: np.ndarray, folds: Sequence[np.ndarray]
) -> tuple[np.ndarray, list[float]]:
    """Probabilities (R, L) where each fold's rows use a temperature fitted on the rows of
    the other folds; also the temperatures, fold order."""
    probs = np.empty_like(dist, dtype=float)
    temps = []
    for test in folds:
        rest = np.setdiff1d(np.arange(len(dist)), test)
        t = fit_temperature(dist[rest], true[rest]) if len(rest) else 1.0
        probs[test] = softmax(dist[test], t)
        temps.append(t)
    return probs, temps


def expected_calibration_error(probs: np.ndarray, true: np.ndarray, bins: int = 10) -> float:
    """Mean |confidence - accuracy| over equal-width confidence bins, weighted by the
    recordings in each bin (0: perfectly calibrated)."""
    confidence = probs.max(axis=1)
    right = probs.argmax(axis=1) == true
    which = np.minimum((confidence * bins).astype(int), bins - 1)
    conf_sum = np.bincount(which, weights=confidence, minlength=bins)
    right_sum = np.bincount(which, weights=right.astype(float), minlength=bins)
    return float(np.abs(conf_sum - right_sum).sum() / len(true))


def reliability_bins(
    probs: np.ndarray, true: np.ndarray, bins: int = 10
) -> list[dict[str, float | None]]:
    """The reliability diagram behind :func:`expected_calibration_error`: per equal-width
    bin of the answer's probability, its edges, how many recordings fell in it, their mean
    probability and how often their answer was right (the observed frequency; both None
    when the bin is empty). A calibrated recogniser has frequency = probability in every bin."""
    confidence = probs.max(axis=1)
    right = (probs.argmax(axis=1) == true).astype(float)
    which = np.minimum((confidence * bins).astype(int), bins - 1)
    count = np.bincount(which, minlength=bins)
    conf_sum = np.bincount(which, weights=confidence, minlength=bins)
    right_sum = np.bincount(which, weights=right, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_conf = conf_sum / count
        frequency = right_sum / count
    return [
        {
            "low": b / bins,
            "high": (b + 1) / bins,
            "count": int(count[b]),
            "probability": float(mean_conf[b]) if count[b] else None,
            "frequency": float(frequency[b]) if count[b] else None,
        }
        for b in range(bins)
    ]


def distance_rejection(
    dist: np.ndarray, true: np.ndarray, folds: Sequence[np.ndarray], quantile: float
) -> np.ndarray:
    """Which recordings ``reject`` answers "unknown" (R,): those whose best distance is
    above the ``quantile`` of the other folds' recordings' distances to their own class
    (held out, as a library compares with its own demonstrations' held-out distances)."""
    own = dist[np.arange(len(true)), true]
    out = np.zeros(len(true), dtype=bool)
    for test in folds:
        rest = np.setdiff1d(np.arange(len(true)), test)
        finite = own[rest][np.isfinite(own[rest])]
        if finite.size:
            out[test] = dist[test].min(axis=1) > np.quantile(finite, quantile)
    return out


def with_rejection(
    probs: np.ndarray, true: np.ndarray, rejected: np.ndarray
) -> tuple[float, float]:
    """The fraction of recordings ``rejected`` (R,) and the mean per-class rate of the
    accepted ones (nan: none accepted)."""
    accepted = ~np.asarray(rejected, dtype=bool)
    right = probs.argmax(axis=1) == true
    rates = [right[accepted & (true == c)].mean() for c in np.unique(true[accepted])]
    return float(1.0 - accepted.mean()), float(np.mean(rates)) if rates else float("nan")
