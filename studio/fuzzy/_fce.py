"""One step of fuzzy c-means / c-elliptotypes written as a map of the prototypes.

The classical iteration alternates U <- memberships(V) and V <- prototypes(U). Here its
state is the prototypes x = (V, E) - centres and, for elliptotypes, unit line directions -
and one step is the map x -> G(x): memberships of all samples to the prototypes x, then
the new centres and directions from those memberships. Both forms visit the same
partitions; the prototype form is much smaller (c x 2p numbers per problem instead of
c x n), which makes extrapolating it (:mod:`studio.fuzzy._acceleration`) cheap and
effective, and it gives the stopping rule a natural measure: how far one step moves a
prototype. FCM is the case alpha = 0 (no directions in x).

For m = 2 the memberships u_ik = d_ik^-1 / s_k with s_k = sum_j d_jk^-1 are never formed
in full: u_ik^2 = d_ik^-2 s_k^-2, so the weighted sums sum_k u_ik^2 [z_k, 1] are one matrix
product of d^-2 with the rows [z_k, 1] scaled by s_k^-2 (likewise u^m for any m). The
objective at the optimal partition for x is J(x) = sum_k s_k^(1-m) (for m = 2: sum_k 1/s_k).

Directions follow the leading eigenvector of each cluster's fuzzy scatter matrix S_i by one
power step per step, e_i <- S_i e_i / ||S_i e_i||, with S_i e_i formed without S_i:
S_i e_i = sum_k u_ik^m (z_k - v_i') ((z_k - v_i) . e_i) / w_i (v_i' the new centre, whose
weighted residuals sum to zero), and (z_k - v_i) . e_i is a by-product of the distances.
A fixed point has e_i an eigenvector of S_i and v_i the weighted mean: exactly the
fixed points of the classical iteration with exact eigenvectors.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._partition import memberships_in_place
from ._workspace import scratch


def _c_einsum() -> Any:
    """numpy's C einsum without its Python-level argument handling (called in every step);
    ``np.einsum`` itself where a numpy keeps it elsewhere. Same function, same results."""
    try:
        return importlib.import_module("numpy._core._multiarray_umath").c_einsum
    except (ImportError, AttributeError):
        return np.einsum


_einsum = _c_einsum()


@dataclass(frozen=True)
class DataRows:
    """Scaled data of a batch as rows (samples along the last, long axis).

    Attributes:
        augmented: rows z^T, 1, ||z||^2 stacked, shape (B, p + 2, n), so that
            ``[-2 v, ||v||^2, 1] @ augmented = ||z - v||^2`` is one matrix product.
        extended: rows z^T, 1, shape (B, p + 1, n) (a view of ``augmented``).
    """

    augmented: np.ndarray
    extended: np.ndarray

    @classmethod
    def of(cls, z: np.ndarray) -> DataRows:
        """The rows of scaled data ``z`` (B, n, p)."""
        n_problems, n_samples, p = z.shape
        augmented = np.empty((n_problems, p + 2, n_samples))
        rows = augmented[:, :p]
        rows[...] = z.swapaxes(1, 2)
        augmented[:, p] = 1.0
        np.einsum("bpn,bpn->bn", rows, rows, out=augmented[:, p + 1])
        return cls(augmented, augmented[:, : p + 1])

    def take(self, index: np.ndarray | None) -> DataRows:
        """The problems ``index`` (None: all)."""
        if index is None:
            return self
        augmented = self.augmented[index]
        return DataRows(augmented, augmented[:, :-1])

    def moments(
        self, u: np.ndarray, m: float, scatter: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Centres v_i = sum u^m z / sum u^m (B, c, p) and fuzzy scatter matrices
        sum u^m (z - v)(z - v)^T / sum u^m (B, c, p, p) (None unless ``scatter``).

        Args:
            u: partition, shape (B, c, n).
            m: fuzzifier.
        """
        p = self.extended.shape[1] - 1
        um = u * u if m == 2.0 else u**m
        sums = um @ self.extended.swapaxes(1, 2)  # (B, c, p + 1): sum u^m z, sum u^m
        weight = sums[..., p:]
        centres = sums[..., :p] / weight
        if not scatter:
            return centres, None
        rows = self.extended[:, :p]
        outer = scratch("outer", (rows.shape[0], p, p, rows.shape[2]))
        np.multiply(rows[:, :, None, :], rows[:, None, :, :], out=outer)
        outer = outer.reshape(rows.shape[0], p * p, -1)
        second = (um @ outer.swapaxes(1, 2)).reshape(um.shape[:2] + (p, p))
        second /= weight[..., None]
        second -= centres[..., :, None] * centres[..., None, :]
        return centres, second


class PrototypeStep:
    """The map x -> G(x) for a batch; ``x`` is (B, c, p) for FCM, (B, c, 2p) for FCE.

    Every call costs a fixed number of numpy operations whatever the batch size (about 25,
    two of them matrix products), so it keeps per working set of problems the data and
    the scratch arrays it writes into.

    Args:
        data: the scaled data as rows (:class:`DataRows`).
        m: fuzzifier.
        alpha: elliptotype line weight; 0 is fuzzy c-means (no directions in x).
        n_clusters: c.
    """

    def __init__(self, data: DataRows, m: float, alpha: float, n_clusters: int) -> None:
        self.full = data
        self.p = data.extended.shape[1] - 1
        self.c = n_clusters
        self.m = m
        self.alpha = alpha
        self.root = float(np.sqrt(alpha))
        self.exponent = 1.0 / (m - 1.0)
        # Fast path bounds: every d^-exponent and its m-th power stay below 1e280, and the
        # per-sample sums s are large enough that s^-m stays finite.
        self.low = 10.0 ** (-280.0 / (m * self.exponent))
        self.s_low = 10.0 ** (-280.0 / m)
        # rows [-2 v, ||v||^2, 1] (distances) and sqrt(alpha) [e, -v.e, 0] (line part)
        self.factors = np.array([-2.0, self.root])[None, :, None, None]
        self.dot_factors = np.array([1.0, -self.root])[None, :, None]
        self._spaces: dict[bytes | None, _Workspace] = {}
        self._last_index: object = self  # no index yet
        self._last_space: _Workspace | None = None

    def workspace(self, index: np.ndarray | None) -> _Workspace:
        """Data and scratch arrays of the problems ``index`` (None: all)."""
        if index is self._last_index and self._last_space is not None:
            return self._last_space  # the driver passes the same array until it compacts
        key = None if index is None else index.tobytes()
        space = self._spaces.get(key)
        if space is None:
            if len(self._spaces) >= 8:
                self._spaces.pop(next(iter(self._spaces)))
            data = self.full.take(index)
            space = self._spaces[key] = _Workspace(data, self.c, self.p, self.alpha > 0.0)
        self._last_index, self._last_space = index, space
        return space

    # -- the step ------------------------------------------------------------------------
    def distances(self, space: _Workspace, x: np.ndarray) -> np.ndarray:
        """D^2 and the line coordinates of every sample, stacked: shape (B, c or 2c, n).

        Rows 0..c-1 hold ``D^2 = ||z - v||^2 - alpha ((z - v) . e)^2``, rows c..2c-1 (FCE
        only) ``sqrt(alpha) (z - v) . e``; both come from one matrix product with
        :attr:`DataRows.augmented`. The result is the workspace's scratch array.
        """
        if space.lines:
            pairs = x.reshape(space.pairs_shape)  # (B, c, 2, p): centre, direction
            np.multiply(pairs.swapaxes(1, 2), self.factors, out=space.block_vectors)
            dots = _einsum("bcp,bckp->bkc", pairs[:, :, 0], pairs)
            np.multiply(dots, self.dot_factors, out=space.block_dots)
        else:
            np.multiply(x, -2.0, out=space.block_vectors)
            _einsum("bcp,bcp->bc", x, x, out=space.block_dots)
        products = np.matmul(space.rows, space.data.augmented, out=space.products)
        if space.lines:
            square = np.multiply(space.along, space.along, out=space.square)
            np.subtract(space.head, square, out=space.head)
        return products

    def __call__(
        self, x: np.ndarray, index: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(J(x), G(x))`` for the problems ``index`` whose prototypes are ``x``.

        Returns:
            objective J at the optimal partition for x, shape (B',), and the next
            prototypes, a new array shaped like ``x``.
        """
        space = self.workspace(index)
        p, m, c = self.p, self.m, self.c
        products = self.distances(space, x)
        inv = space.head  # D^2, turned into D^-2exponent and then u^m s^m in place
        fast = _min(inv, None) > self.low
        if fast:
            if self.exponent == 1.0:
                np.divide(1.0, inv, out=inv)
            else:
                np.power(inv, -self.exponent, out=inv)
            sums = _sum(inv, 1)  # (B, n)
            fast = _min(sums, None) > self.s_low
        if fast:
            if m == 2.0:
                inv_sums = np.divide(1.0, sums, out=sums)
                objective = _sum(inv_sums, 1)
                scale = np.multiply(inv_sums, inv_sums, out=inv_sums)
                np.multiply(inv, inv, out=inv)
            else:
                objective = _sum(sums ** (1.0 - m), 1)
                scale = sums**-m
                np.power(inv, m, out=inv)
            np.multiply(space.data.extended, scale[:, None, :], out=space.columns)
            columns = space.columns_t
        else:  # a sample on a prototype (D = 0) or round-off below zero
            objective, columns = self._safe_weights(space, x)
            columns = columns.swapaxes(1, 2)
        if space.lines:  # rows c.. become u^m (z - v) . e
            np.multiply(space.along, inv, out=space.along)
        sums_of = np.matmul(products, columns)  # (B, c or 2c, p + 1)
        new = np.empty_like(x)
        np.divide(sums_of[:, :c, :p], sums_of[:, :c, p:], out=new[..., :p])
        if space.lines:
            # S e = sum u^m (z - v') a / w = (sum u^m a z - v' sum u^m a) / w; scale-free
            spread = new[..., p:]
            np.multiply(new[..., :p], sums_of[:, c:, p:], out=spread)
            np.subtract(sums_of[:, c:, :p], spread, out=spread)
            normalise(spread)
        return objective, new

    def _safe_weights(self, space: _Workspace, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """u^m into the distance rows by the overflow-free update; J and plain columns."""
        products = self.distances(space, x)
        d2 = np.maximum(products[:, : self.c], 0.0)
        u = memberships_in_place(d2.copy(), self.m, axis=1)
        weights = u * u if self.m == 2.0 else u**self.m
        products[:, : self.c] = weights
        return np.einsum("bcn,bcn->b", weights, d2), space.data.extended


class _Workspace:
    """One working set's data and the scratch arrays of :class:`PrototypeStep`."""

    def __init__(self, data: DataRows, n_clusters: int, p: int, lines: bool) -> None:
        n_problems, _, n_samples = data.augmented.shape
        n_rows = 2 * n_clusters if lines else n_clusters
        self.data, self.lines = data, lines
        self.rows = np.zeros((n_problems, n_rows, p + 2))
        self.rows[:, :n_clusters, p + 1] = 1.0  # line rows keep 0 there
        self.products = scratch("products", (n_problems, n_rows, n_samples))
        self.square = scratch("square", (n_problems, n_clusters, n_samples)) if lines else None
        self.columns = scratch("columns", (n_problems, p + 1, n_samples))
        # fixed views, so that a step does not slice them again
        self.head = self.products[:, :n_clusters]  # D^2 rows
        self.along = self.products[:, n_clusters:]  # line rows (FCE)
        self.columns_t = self.columns.swapaxes(1, 2)
        if lines:
            self.pairs_shape = (n_problems, n_clusters, 2, p)
            blocks = self.rows.reshape(n_problems, 2, n_clusters, p + 2)
            self.block_vectors, self.block_dots = blocks[..., :p], blocks[..., p]
        else:
            self.block_vectors, self.block_dots = self.rows[..., :p], self.rows[..., p]


TINY = float(np.finfo(float).tiny)
_min = np.minimum.reduce  # ndarray.min / .sum without their Python-level wrappers
_sum = np.add.reduce


def normalise(directions: np.ndarray) -> np.ndarray:
    """Scale the last axis to unit length in place (zero vectors stay zero)."""
    norm = _einsum("...p,...p->...", directions, directions)[..., None]
    np.sqrt(norm, out=norm)
    np.maximum(norm, TINY, out=norm)
    directions /= norm
    return directions


def partition_at(step: PrototypeStep, x: np.ndarray) -> np.ndarray:
    """The memberships U(x) of every sample to the prototypes ``x``, shape (B, c, n)."""
    d2 = step.distances(step.workspace(None), x)[:, : step.c].copy()
    return memberships_in_place(d2, step.m, axis=1)
