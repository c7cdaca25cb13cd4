"""Local models: least-squares estimators of the affine consequents A_i t + d_i (eq. 3, 4).

Both work on a batch of B problems with k outputs each and c clusters whose memberships at
the samples are W (B, n, c). Time is centred on each cluster's time centre t_i inside the
computations (x = A_i (t - t_i) + b_i, d_i = b_i - A_i t_i), which keeps the problems well
conditioned whatever the time origin.
"""

from __future__ import annotations

import numpy as np

from ._workspace import scratch

ESTIMATORS = ("global", "local")
"""Valid values of ``estimator``."""

GLOBAL_RIDGE = 1e-3
"""Relative weight of the pull of the global estimate towards the local one."""


def _local_lines(
    s0: np.ndarray, s1: np.ndarray, s2: np.ndarray, wy: np.ndarray, wty: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Slopes and values at the centre of the weighted line fits from their sums.

    ``s0, s1, s2`` are sum_k w (tau^0, tau^1, tau^2) (B, c), ``wy, wty`` sum_k w (1, tau) y
    (B, c, k), tau the (scaled) time from the centre. A cluster whose weighted times have
    no spread (degenerate) gets slope 0 and the weighted mean.
    """
    det = s0 * s2 - s1 * s1
    ok = det > 1e-12 * np.maximum(s0 * s2, np.finfo(float).tiny)
    safe_det = np.where(ok, det, 1.0)
    slope = np.where(ok[..., None], (s0[..., None] * wty - s1[..., None] * wy), 0.0)
    slope /= safe_det[..., None]
    return slope, (wy - slope * s1[..., None]) / s0[..., None]


def fit_local(
    t: np.ndarray, y: np.ndarray, w: np.ndarray, centres: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per-cluster weighted least squares: min sum_k w_i(t_k) ||y_k - A_i t_k - d_i||^2.

    Each cluster gets its own line, fitted with weights w_i(t_k); a closed-form 2 x 2
    solve for every (problem, cluster, output) at once, from weighted sums that one matrix
    product forms. A cluster whose weighted times have no spread (degenerate) gets
    A_i = 0 and d_i = the weighted mean.

    Args:
        t: sample times, shape (n,).
        y: outputs, shape (B, n, k).
        w: memberships at the samples, shape (B, n, c).
        centres: time centres t_i, shape (B, c).

    Returns:
        A (B, c, k) [output units / time unit] and d (B, c, k) [output units].
    """
    c = w.shape[2]
    tau = t[None, :, None] - centres[:, None, :]  # (B, n, c)
    wt = w * tau
    weighted = np.concatenate([w, wt, wt * tau], axis=2)  # (B, n, 3c)
    ones = np.ones(y.shape[:2] + (1,))
    sums = weighted.swapaxes(1, 2) @ np.concatenate([ones, y], axis=2)  # (B, 3c, 1 + k)
    slope, intercept = _local_lines(
        sums[:, :c, 0],
        sums[:, c : 2 * c, 0],
        sums[:, 2 * c :, 0],
        sums[:, :c, 1:],
        sums[:, c : 2 * c, 1:],
    )
    return slope, intercept - slope * centres[..., None]


def fit_global(
    t: np.ndarray, y: np.ndarray, w: np.ndarray, centres: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """All consequents at once: min sum_k ||y_k - sum_i w_i (A_i t_k + d_i)||^2 + ridge.

    The regressors of cluster i are w_i(t) (t - t_i) / s and w_i(t) with s the spread of
    t, so columns are comparable. A small ridge pulls the solution towards the local
    estimate (:func:`fit_local`): lambda = :data:`GLOBAL_RIDGE` times the mean diagonal of
    the normal matrix. Where the problem is well determined this hardly changes the fit;
    where two time centres nearly coincide (a clustering with ``alpha=1``, GK, or a weak
    time weight) the plain least-squares lines get huge, cancelling slopes that fit the
    samples but explode between them, and the ridge keeps them bounded
    (``benchmarks/bench_fuzzy.py`` prints both effects). The normal equations and the
    sums of the local fits come from one matrix product.

    Args:
        t: sample times, shape (n,).
        y: outputs, shape (B, n, k).
        w: memberships at the samples, shape (B, n, c).
        centres: time centres t_i, shape (B, c).

    Returns:
        A (B, c, k) and d (B, c, k).
    """
    n_clusters = w.shape[2]
    c2 = 2 * n_clusters
    spread = max(float(np.std(t)), np.finfo(float).tiny)
    # regressors and targets side by side, [w tau, w, 1, y] (B, n, 2c + 1 + k), in a work
    # array of the thread (an array this size would come from fresh pages every fit)
    columns = scratch("fit_global", w.shape[:2] + (c2 + 1 + y.shape[2],))
    tau = np.subtract(t[None, :, None], centres[:, None, :], out=columns[..., n_clusters:c2])
    tau /= spread
    np.multiply(w, tau, out=columns[..., :n_clusters])
    sum_wtt = np.einsum("bnc,bnc->bc", columns[..., :n_clusters], tau)  # sum w tau^2
    columns[..., n_clusters:c2] = w
    columns[..., c2] = 1.0
    columns[..., c2 + 1 :] = y
    sums = columns[..., :c2].swapaxes(1, 2) @ columns  # (B, 2c, 2c + 1 + k)
    normal = sums[:, :, :c2].copy()
    rhs = sums[:, :, c2 + 1 :]
    local_slope, local_value = _local_lines(
        sums[:, n_clusters:, c2],  # sum w
        sums[:, :n_clusters, c2],  # sum w tau
        sum_wtt,
        sums[:, n_clusters:, c2 + 1 :],  # sum w y
        sums[:, :n_clusters, c2 + 1 :],  # sum w tau y
    )
    prior = np.concatenate([local_slope, local_value], 1)
    ridge = GLOBAL_RIDGE * np.trace(normal, axis1=1, axis2=2) / c2
    diagonal = np.arange(c2)
    normal[:, diagonal, diagonal] += ridge[:, None]
    theta = np.linalg.solve(normal, rhs + ridge[:, None, None] * prior)  # (B, 2c, k)
    slope = theta[:, :n_clusters] / spread
    intercept = theta[:, n_clusters:]
    return slope, intercept - slope * centres[..., None]


def evaluate(
    t: np.ndarray, w: np.ndarray, slope: np.ndarray, offset: np.ndarray, centres: np.ndarray
) -> np.ndarray:
    """TS output (4): x(t) = sum_i w_i(t) (A_i t + d_i).

    Evaluated in the centred form sum_i w_i (A_i (t - t_i) + b_i), b_i = d_i + A_i t_i,
    which avoids cancellation between A_i t and d_i when t is far from 0.

    Args:
        t: time points, shape (n,).
        w: memberships, shape (B, n, c).
        slope: A, shape (B, c, k).
        offset: d, shape (B, c, k).
        centres: time centres t_i, shape (B, c).

    Returns:
        shape (B, n, k).
    """
    tau = t[None, :, None] - centres[:, None, :]
    at_centre = offset + slope * centres[..., None]
    return (w * tau) @ slope + w @ at_centre
