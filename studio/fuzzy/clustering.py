"""Product-space clustering: fuzzy c-means, fuzzy c-elliptotypes and Gustafson-Kessel.

Every function clusters a batch of B independent problems (n samples of (t, x1..xk) each)
in one call: the columns are scaled (:mod:`studio.fuzzy._scaling`), the iteration starts
from a partition spread evenly along time (:mod:`studio.fuzzy._partition`), one driver
(:mod:`studio.fuzzy._acceleration`) runs the method's step - on the prototypes for FCM and
FCE (:mod:`studio.fuzzy._fce`), on the partition for GK (:mod:`studio.fuzzy._gk`) - and the
result is mapped back to data units with clusters sorted by time
(:mod:`studio.fuzzy._result`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._acceleration import PARTITION, PROTOTYPES, iterate
from ._fce import DataRows, PrototypeStep, normalise, partition_at
from ._gk import GKStep, valid_partition
from ._result import ClusteringResult, finish
from ._scaling import PreparedProblem, prepare
from ._validation import check_real, check_rho

INIT_FUZZIFIER = 2.5
"""Fuzzifier of the default initial partition of FCM and FCE (memberships of the samples'
times to c evenly spread time centres), slightly fuzzier than m = 2: the first prototypes
average over wider time windows, which saves clustering steps on the demo data at the same
modelling errors (``benchmarks/bench_fuzzy.py`` prints the comparison with 2). With 3 or 4
the degenerate fuzzy c-lines of the test with nearly coinciding time centres (``alpha=1``,
``time_scale=1``, tests/test_fuzzy_ts_model.py) collapse further than the ridge of the
global estimator can hold; up to 2.5 they stay as they were."""


def fcm(
    z: Any,
    n_clusters: int,
    m: float = 2.0,
    *,
    tol: float = 1e-6,
    max_iter: int = 300,
    init: Any = None,
    scaling: str = "std",
    time_scale: float = 1.0,
    accelerate: bool = True,
) -> ClusteringResult:
    """Fuzzy c-means: D_ik^2 = ||z_k - v_i||^2 in the scaled product space.

    B problems are clustered at once, each with its own scaling, partition and stopping.
    Iteration: centres from U, then U from the distances, run on the centres
    (:mod:`studio.fuzzy._fce`); stop when one step moves no centre coordinate by ``tol``
    or more (scaled space) or after ``max_iter`` steps.

    Args:
        z: product-space data, shape (n, p) or (B, n, p); column 0 is time (it drives the
            deterministic initialisation), the others are outputs.
        n_clusters: number of clusters c, 2 <= c <= n.
        m: fuzzifier, > 1.
        tol: tolerance on the largest change of a centre coordinate in one step, in the
            scaled space (columns scaled as ``scaling`` says, time then times
            ``time_scale``).
        max_iter: iteration cap.
        init: initial partition, shape (c, n) or (B, c, n); None spreads initial time
            centres evenly over the time range (memberships to them with fuzzifier
            :data:`INIT_FUZZIFIER`).
        scaling: ``"std"`` (standardise columns, default), ``"range"`` (columns onto
            [0, 1]) or ``"none"``; undone in the result.
        time_scale: weight of the time column after scaling.
        accelerate: extrapolated cycles (SQUAREM, then Anderson mixing), guarded by the
            objective (see :mod:`studio.fuzzy._acceleration`); False runs the plain
            iteration.

    Returns:
        :class:`ClusteringResult`, clusters sorted by time; arrays carry the batch axis
        (B = 1 for a single (n, p) problem).

    Raises:
        ParameterError: invalid data or parameters.
    """
    prob = prepare(z, n_clusters, m, tol, max_iter, init, scaling, time_scale, INIT_FUZZIFIER, True)
    return _by_prototypes(prob, 0.0, accelerate, with_directions=False)


def fce(
    z: Any,
    n_clusters: int,
    m: float = 2.0,
    alpha: float = 0.5,
    *,
    tol: float = 1e-6,
    max_iter: int = 300,
    init: Any = None,
    scaling: str = "std",
    time_scale: float = 1.0,
    accelerate: bool = True,
) -> ClusteringResult:
    """Fuzzy c-elliptotypes (Bezdek) with one direction per cluster: a line in (t, x1..xk).

    The prototype of cluster i is its centre v_i plus the leading eigenvector e_i of its
    fuzzy scatter matrix; D_ik^2 = ||z_k - v_i||^2 - alpha ((z_k - v_i) . e_i)^2. ``alpha = 0``
    is fuzzy c-means (bit for bit), ``alpha = 1`` fuzzy c-lines (varieties). The iteration
    runs on the prototypes (:mod:`studio.fuzzy._fce`): the directions start as the
    eigenvectors (``numpy.linalg.eigh``) of the initial partition's scatter matrices and
    then follow by one power step per clustering step, which converges with the centres;
    the reported ``directions`` are exact eigenvectors of the final scatter matrices,
    mapped back to data units, so ``A_i = e_x / e_t``.

    Args:
        z: product-space data, shape (n, p) or (B, n, p); column 0 is time.
        n_clusters: number of clusters c, 2 <= c <= n.
        m: fuzzifier, > 1.
        alpha: weight of the line part, in [0, 1].
        tol: tolerance on the largest change of a centre coordinate (scaled space) or a
            direction component in one step.
        max_iter: iteration cap.
        init: initial partition (c, n) or (B, c, n); None spreads time centres evenly
            (as :func:`fcm`).
        scaling: ``"std"``, ``"range"`` or ``"none"`` (see :func:`fcm`).
        time_scale: weight of the time column after scaling.
        accelerate: extrapolated cycles (SQUAREM, then Anderson mixing), guarded by the
            objective (see :mod:`studio.fuzzy._acceleration`); False runs the plain
            iteration.

    Returns:
        :class:`ClusteringResult` with ``directions`` set, clusters sorted by time.

    Raises:
        ParameterError: invalid data or parameters (alpha outside [0, 1] among them).
    """
    alpha = check_real("alpha", alpha, low=0.0, high=1.0)
    prob = prepare(z, n_clusters, m, tol, max_iter, init, scaling, time_scale, INIT_FUZZIFIER, True)
    return _by_prototypes(prob, alpha, accelerate, with_directions=True)


def gk(
    z: Any,
    n_clusters: int,
    m: float = 2.0,
    rho: Any = 1.0,
    *,
    gamma: float = 0.0,
    beta: float = 1e15,
    tol: float = 1e-6,
    max_iter: int = 300,
    init: Any = None,
    scaling: str = "std",
    time_scale: float = 1.0,
    accelerate: bool = True,
) -> ClusteringResult:
    """Gustafson-Kessel: an adaptive norm per cluster under det M_i = rho_i.

    F_i is the fuzzy covariance, M_i = (rho_i det F_i)^(1/p) F_i^-1 with p the number of
    columns (not the fuzzifier), D_ik^2 = (z_k - v_i)^T M_i (z_k - v_i). F_i is regularised
    (Babuska, van der Veen and Kaymak 2002) so that a collapsing cluster cannot make M_i
    singular; with data degenerate in a column det(F0) = 0, the gamma blend adds nothing and
    the eigenvalue cap alone keeps M_i finite. All of it runs in the scaled space.

    Args:
        z: product-space data, shape (n, p) or (B, n, p); column 0 is time.
        n_clusters: number of clusters c, 2 <= c <= n.
        m: fuzzifier, > 1.
        rho: cluster volumes (in the scaled space), scalar or shape (c,) in the order of
            the initial clusters (sorted by initial time centre), > 0.
        gamma: weight of the scaled identity det(F0)^(1/p) I, in [0, 1].
        beta: cap on the eigenvalue ratio of F_i, >= 1 (``inf`` disables the cap).
        tol: tolerance on the largest membership change per step.
        max_iter: iteration cap.
        init: initial partition (c, n) or (B, c, n); None spreads time centres evenly.
        scaling: ``"std"``, ``"range"`` or ``"none"`` (see :func:`fcm`).
        time_scale: weight of the time column after scaling.
        accelerate: SQUAREM extrapolation every two steps, guarded by the objective
            (see :mod:`studio.fuzzy._acceleration`); False runs the plain iteration.

    Returns:
        :class:`ClusteringResult` with ``norm_matrices`` (scaled space) set, sorted by time.

    Raises:
        ParameterError: invalid data or parameters.
    """
    gamma = check_real("gamma", gamma, low=0.0, high=1.0)
    if not (isinstance(beta, (int, float)) and beta == float("inf")):
        beta = check_real("beta", beta, low=1.0)
    prob = prepare(z, n_clusters, m, tol, max_iter, init, scaling, time_scale)
    step = GKStep(prob, check_rho(rho, prob.u0.shape[1]), gamma, beta)
    u, n_iter, converged = iterate(
        prob.u0, step, valid_partition, prob.tol, prob.max_iter, accelerate, PARTITION
    )
    centres, cov, norms = step.report(u)
    return finish(u, prob.m, centres, cov, prob, n_iter, converged, norm_matrices=norms)


def _by_prototypes(
    prob: PreparedProblem, alpha: float, accelerate: bool, with_directions: bool
) -> ClusteringResult:
    """FCM (``alpha = 0``) or FCE clustering of a prepared problem by the prototype iteration.

    The start is the prototypes of the initial partition (centres, and for FCE the
    leading eigenvectors of its scatter matrices); the result is reported as the classical
    iteration would: the partition at the final prototypes, the centres and fuzzy
    covariances of that partition and (``with_directions``) the exact leading
    eigenvectors of those covariances.
    """
    m = prob.m
    data = DataRows.of(prob.z_scaled)
    centres, scatter = data.moments(prob.u0, m, scatter=alpha > 0.0)
    p = centres.shape[2]
    if scatter is not None:
        x0 = np.concatenate([centres, np.linalg.eigh(scatter)[1][..., -1]], axis=2)
    else:
        x0 = centres

    def project(x: np.ndarray) -> np.ndarray:
        if alpha > 0.0:
            normalise(x[..., p:])
        return x

    step = PrototypeStep(data, m, alpha, centres.shape[1])
    x, n_iter, converged = iterate(
        x0, step, project, prob.tol, prob.max_iter, accelerate, PROTOTYPES
    )
    u = partition_at(step, x)
    centres, covariances = data.moments(u, m)
    assert covariances is not None
    directions = np.linalg.eigh(covariances)[1][..., -1] if with_directions else None
    return finish(u, m, centres, covariances, prob, n_iter, converged, directions=directions)
