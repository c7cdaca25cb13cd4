"""The result every clustering function returns: data units, clusters sorted by time."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ._scaling import PreparedProblem


@dataclass(frozen=True, eq=False)
class ClusteringResult:
    """Outcome of one (batched) product-space clustering.

    Clusters are sorted by their time centre (column 0) within every problem. Shapes use
    B problems, c clusters, n samples, p columns; arrays always carry the batch axis, also
    when a single (n, p) problem was clustered (then B = 1).

    Attributes:
        centers: cluster centres in data units, shape (B, c, p).
        partition: memberships u_ik, shape (B, c, n); columns sum to 1.
        covariances: fuzzy covariances sum_k u_ik^m (z_k - v_i)(z_k - v_i)^T / sum_k u_ik^m
            in data units, shape (B, c, p, p).
        n_iter: iterations run per problem, shape (B,).
        converged: whether max |U_new - U| < tol was reached before the cap, shape (B,).
        order: index of each sorted cluster in the unsorted iteration, shape (B, c); use it
            to map per-cluster inputs (e.g. ``rho``) onto the sorted clusters.
        offset: column offsets of the scaling, shape (B, p).
        scale: column scales of the scaling, shape (B, p); the algorithm clustered
            ``(z - offset) / scale``.
        m: fuzzifier used.
        norm_matrices: Gustafson-Kessel only: the norm-inducing matrices M_i in the
            *scaled* space where det M_i = rho_i, shape (B, c, p, p); else None.
        directions: elliptotypes only: unit leading eigenvectors of the fuzzy scatter
            matrices, mapped back to data units and renormalised, time component >= 0,
            shape (B, c, p); else None.
    """

    centers: np.ndarray
    partition: np.ndarray
    covariances: np.ndarray
    n_iter: np.ndarray
    converged: np.ndarray
    order: np.ndarray
    offset: np.ndarray
    scale: np.ndarray
    m: float
    norm_matrices: np.ndarray | None = None
    directions: np.ndarray | None = None


def finish(
    u: np.ndarray,
    m: float,
    centres: np.ndarray,
    covariances: np.ndarray,
    prob: PreparedProblem,
    n_iter: np.ndarray,
    converged: np.ndarray,
    norm_matrices: np.ndarray | None = None,
    directions: np.ndarray | None = None,
) -> ClusteringResult:
    """Scaling undone and clusters sorted by time.

    Args:
        u: final partition (B, c, n).
        m: fuzzifier.
        centres: centres in the scaled space (B, c, p), from the final partition.
        covariances: fuzzy covariances in the scaled space (B, c, p, p).
        prob: the prepared problem (for the scaling).
        n_iter: iterations per problem (B,).
        converged: converged flags (B,).
        norm_matrices: GK matrices (B, c, p, p), scaled space, or None.
        directions: FCE unit directions (B, c, p), scaled space, or None.

    All per-cluster arrays are given in the unsorted cluster order of the iteration.
    """
    scale = prob.scale[:, 0, :]  # (B, p)
    offset = prob.offset[:, 0, :]
    centres = centres * scale[:, None, :] + offset[:, None, :]
    covariances = covariances * (scale[:, :, None] * scale[:, None, :])[:, None]
    order = np.argsort(centres[..., 0], axis=1, kind="stable")

    problems = np.arange(order.shape[0])[:, None]

    def sort(a: np.ndarray) -> np.ndarray:
        return a[problems, order]  # the same elements as take_along_axis, one indexing

    if directions is not None:
        directions = directions * scale[:, None, :]
        directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
        directions *= np.where(directions[..., :1] < 0.0, -1.0, 1.0)
        directions = sort(directions)
    return ClusteringResult(
        centers=sort(centres),
        partition=sort(u),
        covariances=sort(covariances),
        n_iter=n_iter,
        converged=converged,
        order=order,
        offset=offset,
        scale=scale,
        m=m,
        norm_matrices=None if norm_matrices is None else sort(norm_matrices),
        directions=directions,
    )


def take_problems(result: ClusteringResult, rows: slice, n_columns: int) -> ClusteringResult:
    """The problems ``rows`` of a batched clustering, with their first ``n_columns`` columns."""
    cols = slice(0, n_columns)
    directions = None
    if result.directions is not None:
        directions = result.directions[rows, :, cols].copy()
        directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    norms = None if result.norm_matrices is None else result.norm_matrices[rows][..., cols, cols]
    return ClusteringResult(
        centers=result.centers[rows, :, cols],
        partition=result.partition[rows],
        covariances=result.covariances[rows][..., cols, cols],
        n_iter=result.n_iter[rows],
        converged=result.converged[rows],
        order=result.order[rows],
        offset=result.offset[rows, cols],
        scale=result.scale[rows, cols],
        m=result.m,
        norm_matrices=norms,
        directions=directions,
    )
