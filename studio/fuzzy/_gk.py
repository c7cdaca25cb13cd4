"""One Gustafson-Kessel step on the partition, with Babuska's covariance regularisation.

From a partition U the step forms the centres v_i and fuzzy covariances F_i, regularises
F_i (Babuska, van der Veen and Kaymak 2002), turns them into the norm matrices
M_i = (rho_i det F_i)^(1/p) F_i^-1 and returns the memberships to the distances
D_ik^2 = (z_k - v_i)^T M_i (z_k - v_i). Unlike FCM / FCE the iteration runs on U
(:data:`~studio.fuzzy._acceleration.PARTITION`).

Distances and moments are matrix products with precomputed rows of the data, which avoids
(B, c, n, p) temporaries: in the scaled product space the round-off of the expansion
(~1e-16 ||z||^2) is far below any distance that matters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._partition import memberships_in_place
from ._scaling import PreparedProblem

SUBSETS = 8
"""Number of subsets of problems :class:`GKStep` remembers (the working set changes rarely)."""


@dataclass(frozen=True)
class GKData:
    """Scaled data with the products every step reuses.

    Attributes:
        z: data, shape (B, n, p).
        extended: rows z^T, 1 stacked, shape (B, p + 1, n), so that ``[G, -G v] @ extended``
            is G (z - v) for all samples in one matrix product.
        outer: flattened outer products z_k z_k^T, shape (B, n, p*p).
    """

    z: np.ndarray
    extended: np.ndarray
    outer: np.ndarray

    @classmethod
    def of(cls, z: np.ndarray) -> GKData:
        """Precompute the products of ``z`` (B, n, p)."""
        n_problems, n_samples, _ = z.shape
        ones = np.ones((n_problems, 1, n_samples))
        extended = np.ascontiguousarray(np.concatenate([z.swapaxes(1, 2), ones], axis=1))
        outer = (z[:, :, :, None] * z[:, :, None, :]).reshape(n_problems, n_samples, -1)
        return cls(z, extended, outer)

    def take(self, index: np.ndarray) -> GKData:
        """The problems ``index``."""
        return GKData(self.z[index], self.extended[index], self.outer[index])


def moments(
    data: GKData, u: np.ndarray, m: float, out: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """u^m, centres v_i = sum_k u_ik^m z_k / sum_k u_ik^m and fuzzy covariances.

    The covariances sum_k u_ik^m (z_k - v_i)(z_k - v_i)^T / sum_k u_ik^m are expanded as
    E_u[z z^T] - v v^T (one matrix product over the samples).

    Args:
        data: scaled data.
        u: partition, shape (B, c, n).
        m: fuzzifier.
        out: buffer for ``u^m``, shape (B, c, n).

    Returns:
        ``u^m`` (B, c, n), centres (B, c, p) and covariances (B, c, p, p).
    """
    if m == 2.0:
        um = np.multiply(u, u, out=out)
    else:
        um = np.power(u, m, out=out)
    weight = um.sum(axis=2)
    centres = um @ data.z
    centres /= weight[..., None]
    p = centres.shape[-1]
    cov = (um @ data.outer).reshape(um.shape[:2] + (p, p))
    cov /= weight[..., None, None]
    cov -= centres[..., :, None] * centres[..., None, :]
    return um, centres, cov


def regularised_eigen(
    cov: np.ndarray, isotropic: np.ndarray, gamma: float, beta: float
) -> tuple[np.ndarray, np.ndarray]:
    """Eigen-decomposition of Babuska-regularised fuzzy covariances.

    ``F <- (1 - gamma) F + gamma det(F0)^(1/p) I``, then every eigenvalue below
    ``lambda_max / beta`` is raised to it (condition number capped at beta). A cluster
    whose covariance is exactly zero gets the identity.

    Args:
        cov: fuzzy covariances, shape (B, c, p, p).
        isotropic: ``det(F0)^(1/p)`` of each problem's data covariance, shape (B,).
        gamma: blend weight in [0, 1].
        beta: largest allowed eigenvalue ratio, >= 1 (inf: no cap).

    Returns:
        eigenvalues (B, c, p), ascending and > 0 unless beta is inf, and eigenvectors
        (B, c, p, p) as columns.
    """
    if gamma > 0.0:
        cov = (1.0 - gamma) * cov
        idx = np.arange(cov.shape[-1])
        cov[..., idx, idx] += gamma * isotropic[:, None, None]
    lam, phi = np.linalg.eigh(cov)
    lam_max = lam[..., -1:]
    lam = np.maximum(lam, lam_max / beta)
    lam = np.where(lam_max > 0.0, lam, 1.0)
    return lam, phi


def gk_sq(
    data: GKData, centres: np.ndarray, lam: np.ndarray, phi: np.ndarray, rho: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """GK distances ``d^T M d`` with ``M = (rho det F)^(1/p) F^-1``, d = z_k - v_i.

    Written as ||G (z - v)||^2 with G = sqrt(factor) diag(lam)^(-1/2) phi^T; the rows
    [G, -G v] of all clusters multiply the rows [z; 1] in one matrix product.

    Args:
        data: scaled data.
        centres: shape (B, c, p).
        lam: eigenvalues of F, shape (B, c, p).
        phi: eigenvectors of F, shape (B, c, p, p).
        rho: cluster volumes, shape (c,).

    Returns:
        squared distances (B, c, n) and the factor ``(rho det F)^(1/p)`` (B, c).
    """
    n_problems, n_clusters, p = centres.shape
    with np.errstate(divide="ignore"):
        det_root = np.exp(np.log(lam).mean(axis=-1))  # det(F)^(1/p), no overflow
    factor = rho ** (1.0 / p) * det_root
    g = phi.swapaxes(-1, -2) * np.sqrt(factor[..., None] / lam)[..., None]  # (B, c, p, p)
    shift = -(g @ centres[..., None])  # (B, c, p, 1)
    rows = np.concatenate([g, shift], axis=-1).reshape(n_problems, n_clusters * p, p + 1)
    coords = (rows @ data.extended).reshape(n_problems, n_clusters, p, -1)
    coords *= coords
    return coords.sum(axis=2), factor


class GKStep:
    """The step U -> F(U) of a prepared problem, for the driver; also its final report.

    Args:
        prob: the checked, scaled problem.
        rho: cluster volumes, shape (c,).
        gamma: weight of the scaled identity in the regularisation, in [0, 1].
        beta: cap on the eigenvalue ratio, >= 1 or inf.
    """

    def __init__(self, prob: PreparedProblem, rho: np.ndarray, gamma: float, beta: float):
        self.m, self.rho, self.gamma, self.beta = prob.m, rho, gamma, beta
        z = prob.z_scaled
        centred = z - z.mean(axis=1, keepdims=True)
        data_cov = centred.swapaxes(1, 2) @ centred / centred.shape[1]  # F0, (B, p, p)
        self.isotropic = np.maximum(np.linalg.det(data_cov), 0.0) ** (1.0 / z.shape[2])
        self.data = GKData.of(z)
        self._subsets: dict[bytes, GKData] = {}
        self._buffers: dict[tuple[int, ...], np.ndarray] = {}

    def _take(self, index: np.ndarray | None) -> GKData:
        """The data of the problems ``index`` (None: all), a recent subset remembered."""
        if index is None:
            return self.data
        key = index.tobytes()
        subset = self._subsets.get(key)
        if subset is None:
            if len(self._subsets) >= SUBSETS:
                self._subsets.pop(next(iter(self._subsets)))
            subset = self._subsets[key] = self.data.take(index)
        return subset

    def _buffer(self, shape: tuple[int, ...]) -> np.ndarray:
        """A float64 work array of ``shape``, the same object on every call."""
        buf = self._buffers.get(shape)
        if buf is None:
            buf = self._buffers[shape] = np.empty(shape)
        return buf

    def distances(self, u: np.ndarray, index: np.ndarray | None):
        """Distances to the prototypes of ``u`` and what they were made of.

        Returns:
            D^2 (B', c, n), eigenvalues and eigenvectors of the regularised covariances,
            the factors (rho det F)^(1/p), centres, covariances and u^m.
        """
        data = self._take(index)
        um, centres, cov = moments(data, u, self.m, out=self._buffer(u.shape))
        iso = self.isotropic if index is None else self.isotropic[index]
        lam, phi = regularised_eigen(cov, iso, self.gamma, self.beta)
        d2, factor = gk_sq(data, centres, lam, phi, self.rho)
        return d2, lam, phi, factor, centres, cov, um

    def __call__(self, u: np.ndarray, index: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """``(J(U), F(U))`` for the problems ``index`` whose partitions are ``u``."""
        d2, *_, um = self.distances(u, index)
        objective = np.einsum("bcn,bcn->b", um, d2)
        return objective, memberships_in_place(d2, self.m, axis=1)

    def report(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centres (B, c, p), covariances (B, c, p, p) and norm matrices M_i (B, c, p, p)
        of the final partition ``u``, all in the scaled space."""
        _, lam, phi, factor, centres, cov, _ = self.distances(u, None)
        norms = np.einsum("bcpk,bck,bcqk->bcpq", phi, factor[..., None] / lam, phi)
        return centres, cov, norms


def valid_partition(u: np.ndarray) -> np.ndarray:
    """Negative memberships to 0, columns renormalised to sum 1 (in place)."""
    np.maximum(u, 0.0, out=u)
    with np.errstate(divide="ignore", invalid="ignore"):
        u /= u.sum(axis=1, keepdims=True)
    return u
