"""Fitting a TS model, step by step, for one model or several sharing the sample times.

The steps of :meth:`~studio.fuzzy.TimeClusterModel.fit`: the product space (t, x1..xk) is
clustered (:mod:`studio.fuzzy.clustering`), the clusters are projected onto the time axis
(eq. 5, :mod:`studio.fuzzy.projection`) and every cluster gets an affine consequent
(eq. 3-4, :mod:`studio.fuzzy.local_models`). :func:`fit_jointly` runs these steps once for
the product spaces of several models.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from studio.errors import ParameterError

from ._hyperparameters import CheckedParams, check_data, check_params, differs
from ._result import ClusteringResult, take_problems
from .clustering import fce, fcm, gk
from .local_models import evaluate, fit_global, fit_local
from .projection import project_onto_time, time_memberships

if TYPE_CHECKING:
    from .ts_model import TimeClusterModel


def cluster_product_space(p: CheckedParams, t: np.ndarray, y: np.ndarray) -> ClusteringResult:
    """Cluster the product spaces (t, y_b) of checked data y (B, n, k) as ``p`` says."""
    z = np.concatenate([np.broadcast_to(t[None, :, None], y.shape[:2] + (1,)), y], axis=2)
    common: dict[str, Any] = dict(
        tol=p.tol,
        max_iter=p.max_iter,
        scaling=p.scaling,
        time_scale=p.time_scale,
        accelerate=p.accelerate,
    )
    if p.method == "fce":
        return fce(z, p.n_clusters, p.m, p.alpha, **common)
    if p.method == "gk":
        return gk(z, p.n_clusters, p.m, p.rho, gamma=p.gamma, beta=p.beta, **common)
    return fcm(z, p.n_clusters, p.m, **common)


def complete_batch(
    p: CheckedParams, t: np.ndarray, y: np.ndarray, result: ClusteringResult
) -> tuple[np.ndarray, ...]:
    """Projection (5) and consequents of clustered problems (t, y (B, n, k)).

    Returns:
        time centres, projected widths and norms (B, c), memberships at the samples
        (B, n, c), A and d (B, c, k) and the training residuals (B, n, k).
    """
    centres, widths, norms = project_onto_time(result, p.projection, p.rho)
    w = time_memberships(t, centres, norms, p.m_proj)
    fit_consequents = fit_global if p.estimator == "global" else fit_local
    slopes, offsets = fit_consequents(t, y, w, centres)
    residual = evaluate(t, w, slopes, offsets, centres) - y
    return centres, widths, norms, w, slopes, offsets, residual


def fit_jointly(
    models: Sequence[TimeClusterModel], t: Any, outputs: Sequence[Any]
) -> list[TimeClusterModel]:
    """Fit ``models[i]`` to ``(t, outputs[i])`` with one clustering call for all of them.

    Same result as ``[m.fit(t, Y) for m, Y in zip(models, outputs)]`` up to round-off: the
    product spaces of all models are one batch, those with fewer outputs padded with zero
    columns. A zero column adds nothing to FCM and FCE distances, centres and line
    directions (it is exactly zero after the scaling, which leaves it scale 1) and gets
    zero consequents; only the order of some sums changes (``benchmarks/bench_fuzzy.py``
    prints the difference from separate fits). With
    ``method="gk"`` and different numbers of outputs the models are fitted one by one (a
    zero column would make every GK covariance singular). One call pays the fixed cost of
    each clustering step and of the consequent fit once for the batch instead of once per
    model (a grasp primitive's fingertip and joint-angle models: one chain of steps as long
    as the slowest problem's).

    Args:
        models: estimators with equal hyperparameters.
        t: sample times, shape (n,), shared by all models.
        outputs: each model's outputs, shape (n, k_i) or (B_i, n, k_i).

    Returns:
        The fitted models (the same objects).

    Raises:
        ParameterError: different hyperparameters, or the errors of
            :meth:`TimeClusterModel.fit`.
    """
    if len(models) != len(outputs):
        raise ParameterError(f"fit_jointly: {len(models)} models but {len(outputs)} outputs")
    if not models:
        return []
    params = models[0].get_params()
    for other in models[1:]:
        mismatch = [k for k, v in other.get_params().items() if differs(v, params[k])]
        if mismatch:
            raise ParameterError(f"fit_jointly: models differ in {', '.join(mismatch)}")
    checked = [check_data(t, y) for y in outputs]
    t = checked[0][0]
    p = check_params(params, t.shape[0])
    widths = [y.shape[2] for _, y, _ in checked]
    if p.method == "gk" and len(set(widths)) > 1:
        return [m.fit(t, y) for m, y in zip(models, outputs, strict=True)]
    width = max(widths)
    padded = np.zeros((sum(y.shape[0] for _, y, _ in checked), t.shape[0], width))
    first = 0
    for _, y, _ in checked:
        padded[first : first + y.shape[0], :, : y.shape[2]] = y
        first += y.shape[0]
    result = cluster_product_space(p, t, padded)
    # the zero columns get zero consequents; the others are fitted as they would alone
    centres, widths_t, norms, w, slopes, offsets, residual = complete_batch(p, t, padded, result)
    first = 0
    for model, (_, y, batched) in zip(models, checked, strict=True):
        rows, k = slice(first, first + y.shape[0]), y.shape[2]
        model._store(
            p,
            t,
            batched,
            take_problems(result, rows, 1 + k),
            centres[rows],
            widths_t[rows],
            norms[rows],
            w[rows],
            slopes[rows, :, :k],
            offsets[rows, :, :k],
            modelling_error=np.sqrt(np.mean(residual[rows, :, :k] ** 2, axis=(1, 2))),
        )
        first += y.shape[0]
    return list(models)
