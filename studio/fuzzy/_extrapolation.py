"""The extrapolated starts of the accelerated iteration: SQUAREM and Anderson mixing.

Both work on a history of iterates kept by the driver (:mod:`studio.fuzzy._acceleration`):
entry j of a problem holds an iterate x_j and its residual f_j = G(x_j) - x_j side by side,
flattened, shape (2q,) for a state of q numbers. All functions work row by row on a batch
of problems, so that a problem's result never depends on the others.
"""

from __future__ import annotations

import numpy as np

MAX_STEP = 16.0
"""Largest SQUAREM extrapolation length |a|."""

MEMORY = 7
"""Iterates kept for Anderson mixing (up to MEMORY - 1 secants)."""

REGULARISATION = 1e-10
"""Ridge on the Anderson least-squares problem, relative to the trace of its matrix."""

TINY = float(np.finfo(float).tiny)

_AGE = (np.arange(MEMORY)[:, None] - np.arange(MEMORY)[None, :]) % MEMORY
_SECANTS = ((_AGE[:, None, :] > 0) & (_AGE[:, None, :] < np.arange(MEMORY + 1)[None, :, None]))[
    ..., None
].astype(float)
"""_SECANTS[s, k, j]: 1 if ring entry j is one of the k newest but not the newest, which is
at ring position s; shape (MEMORY, MEMORY + 1, MEMORY, 1)."""


def squarem_point(older: np.ndarray, newer: np.ndarray, size: int) -> np.ndarray:
    """SQUAREM point (Varadhan & Roland 2008, scheme S3) from the last two history entries.

    With entries [x0 | r] and [x1 | x2 - x1] (r = x1 - x0) and v = x2 - 2 x1 + x0, the point
    is x0 - 2a r + a^2 v with a = -||r|| / ||v|| clipped to [-MAX_STEP, -1] (a = -1 gives
    back x2; v = 0, a straight path, takes the longest step).

    Args:
        older: entries [x0 | r], shape (R, 2q).
        newer: entries [x1 | x2 - x1], shape (R, 2q).
        size: q.

    Returns:
        The points, shape (R, q).
    """
    x0, r = older[:, :size], older[:, size:]
    v = newer[:, size:] - r
    rr = np.einsum("rq,rq->r", r, r)
    vv = np.einsum("rq,rq->r", v, v)
    a = -np.sqrt(rr / np.maximum(vv, TINY))
    np.maximum(a, -MAX_STEP, out=a)
    np.minimum(a, -1.0, out=a)
    a = a[:, None]
    point = r * (-2.0 * a)
    point += x0
    v *= a * a
    point += v
    return point


def anderson_points(
    history: np.ndarray, kept: np.ndarray, newest_slot: int, size: int
) -> np.ndarray:
    """Anderson mixing (type II) of each row's kept iterates; NaN where it has no solution.

    With secants S_j = x_j - x_new and Y_j = f_j - f_new of the kept iterates (newest
    entry x_new, f_new), gamma minimises ||f_new - Y gamma|| (a small ridge,
    :data:`REGULARISATION`, keeps it determined) and the point is
    x_new + f_new - (S + Y) gamma.

    Args:
        history: ring of entries [x | f], shape (R, MEMORY, 2q).
        kept: number of valid entries per row (the newest ones), shape (R,).
        newest_slot: ring position of the newest entry.
        size: q.

    Returns:
        shape (R, q).
    """
    newest = history[:, newest_slot]
    secants = history - newest[:, None]  # (R, M, 2q): rows [S_j | Y_j]
    secants *= _SECANTS[newest_slot, kept]  # forgotten entries (and the newest) add nothing
    changes = secants[..., size:]
    f_new = newest[:, size:]
    gram = changes @ changes.swapaxes(1, 2)  # (R, M, M)
    diagonal = gram.reshape(gram.shape[0], -1)[:, :: MEMORY + 1]
    diagonal += REGULARISATION * diagonal.sum(axis=1, keepdims=True) + TINY
    gamma = _solve_rows(gram, changes @ f_new[..., None])
    secants[..., :size] += changes  # S + Y
    return newest[:, :size] + f_new - np.einsum("rm,rmq->rq", gamma, secants[..., :size])


def _solve_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``solve(a, b)[..., 0]`` per row; a row whose matrix is singular gets NaN.

    A batched LAPACK call fails as a whole, and a problem must not depend on the others,
    so on failure the rows are solved one by one.
    """
    try:
        return np.linalg.solve(a, b)[..., 0]
    except np.linalg.LinAlgError:
        pass
    out = np.full(b.shape[:2], np.nan)
    for row in range(a.shape[0]):
        try:
            out[row] = np.linalg.solve(a[row], b[row])[:, 0]
        except np.linalg.LinAlgError:
            continue
    return out
