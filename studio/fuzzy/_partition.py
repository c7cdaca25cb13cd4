"""The membership update shared by every clustering method, and the initial partition.

Layout used throughout the clustering code: a batch of ``B`` independent problems, ``c``
clusters, ``n`` samples, ``p`` product-space columns; data ``Z`` (B, n, p), partition
``U`` (B, c, n) whose columns sum to 1 over the cluster axis.
"""

from __future__ import annotations

import math

import numpy as np


def memberships_from_sq_distances(d2: np.ndarray, m: float, axis: int = -2) -> np.ndarray:
    """Fuzzy memberships ``u_i = 1 / sum_j (d2_i / d2_j)^(1/(m-1))`` along ``axis``.

    Computed as ``r_i / sum_j r_j`` with ``r_i = d2_i^(-1/(m-1))`` when every distance is
    comfortably positive (no overflow possible). Otherwise (a sample on a prototype, D = 0,
    or negative round-off) the update uses ``r_i = (min_j d2_j / d2_i)^(1/(m-1))``: no ratio
    overflows and nothing is divided by zero; a sample with zero distance to one prototype
    gets membership 1 there and 0 elsewhere (shared equally if it sits on several at once).

    Args:
        d2: squared distances (any units), clusters along ``axis``; negative round-off
            is treated as 0. Not modified.
        m: fuzzifier, > 1.
        axis: the cluster axis.

    Returns:
        Memberships in [0, 1], same shape as ``d2``, summing to 1 along ``axis``.
    """
    return memberships_in_place(np.array(d2, dtype=np.float64), m, axis)


def memberships_in_place(d2: np.ndarray, m: float, axis: int = -2) -> np.ndarray:
    """:func:`memberships_from_sq_distances` overwriting ``d2`` (saves temporaries).

    Returns:
        ``d2`` holding the memberships, or a new array when the overflow-free path ran.
    """
    exponent = 1.0 / (m - 1.0)
    # Within these bounds r_i = d2_i^-exponent and sums of c of them neither overflow nor
    # vanish; outside them (D = 0 among others) the overflow-free form takes over.
    bound = 10.0 ** (280.0 / exponent) if exponent > 280.0 / 300.0 else math.inf
    if d2.min() > 1.0 / bound and d2.max() < bound:
        if exponent == 1.0:
            np.divide(1.0, d2, out=d2)
        else:
            np.power(d2, -exponent, out=d2)
        d2 *= 1.0 / _sum_keepdims(d2, axis)
        return d2
    return _ratio_memberships(np.maximum(d2, 0.0), exponent, axis)


def _sum_keepdims(a: np.ndarray, axis: int) -> np.ndarray:
    """``a.sum(axis, keepdims=True)``; over a short last axis as a matrix product (faster)."""
    if axis in (-1, a.ndim - 1):
        return (a @ np.ones(a.shape[-1]))[..., None]
    return a.sum(axis=axis, keepdims=True)


def _ratio_memberships(d2: np.ndarray, exponent: float, axis: int) -> np.ndarray:
    """The overflow-free form relative to the nearest prototype (see above)."""
    nearest = d2.min(axis=axis, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(d2 > 0.0, nearest / d2, 1.0)
    if exponent != 1.0:
        ratio **= exponent
    ratio /= _sum_keepdims(ratio, axis)
    return ratio


def time_spread_partition(z: np.ndarray, n_clusters: int, m: float) -> np.ndarray:
    """Deterministic initial partition from time centres spread evenly along column 0.

    The i-th initial centre sits at ``t_min + (i + 1/2) (t_max - t_min) / c`` (the middle
    of the i-th of c equal time intervals); the partition is the memberships of the
    samples' time values to those centres with fuzzifier ``m``. Problems with the same
    time column (a batch of fingers or joints) share one computation.

    Args:
        z: product-space data, shape (B, n, p); column 0 is time.
        n_clusters: c.
        m: fuzzifier.

    Returns:
        U0, shape (B, c, n).
    """
    t = z[..., 0]
    if t.shape[0] > 1 and (t == t[:1]).all():
        first = time_spread_partition(z[:1], n_clusters, m)
        return np.broadcast_to(first, (t.shape[0],) + first.shape[1:])
    t_min = t.min(axis=1, keepdims=True)
    t_max = t.max(axis=1, keepdims=True)
    fractions = (np.arange(n_clusters) + 0.5) / n_clusters
    centres = t_min + fractions[None, :] * (t_max - t_min)  # (B, c)
    d2 = (t[:, None, :] - centres[:, :, None]) ** 2
    return memberships_from_sq_distances(d2, m, axis=1)


def power(u: np.ndarray, m: float) -> np.ndarray:
    """``u ** m`` with a cheap path for the common m = 2."""
    return u * u if m == 2.0 else u**m
