"""Time-clustering Takagi-Sugeno model of trajectories (Palm & Iliev, eq. 3-5).

    x(t) = sum_i w_i(t) (A_i t + d_i)

Clusters are found in the product space (t, x1..xk), projected onto t (eq. 5) and each
given an affine consequent. One model can hold B independent product spaces (e.g. the five
fingertips (5, n, 3) or twenty joints (20, n, 1)), fitted in one vectorised call.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from studio.errors import NotFittedError, ParameterError

from ._hyperparameters import CheckedParams, HyperParameters, check_data, check_params
from ._result import ClusteringResult
from ._ts_fit import cluster_product_space, complete_batch
from ._validation import as_finite_array
from .local_models import evaluate
from .projection import time_memberships


class TimeClusterModel(HyperParameters):
    """Takagi-Sugeno model with time as the only input, scikit-learn style.

    Hyperparameters are stored untouched by ``__init__`` and validated by :meth:`fit`.

    Defaults and why (``benchmarks/bench_fuzzy.py`` fits a synthetic library of 15 grasps
    x 5 fingers with each alternative and prints training / held-out RMS error, roughness -
    the RMS second difference of the model on a 0.1-step grid - the spread of the
    time-centre spacing, clustering steps and time):

    - ``time_scale=10`` with ``scaling="std"``: after standardising, time weighs 10x each
      output, which spreads the time centres nearly evenly as in the paper (section 4)
      and keeps the model smooth; with ``time_scale=1`` the centres bunch where the
      motion is fast and the model gets rougher. GK is affine invariant, so the weight
      does nothing for it.
    - ``method="fce"``, ``alpha=0.5``: the paper's elliptotypes. Larger alpha spreads the
      centres less evenly; ``alpha=1`` lets centres collapse onto each other. ``"fcm"``
      (= ``alpha=0``) is as accurate and faster; ``"gk"`` spreads the centres much less
      evenly and is much slower (``gamma`` > 0 helps the spacing).
    - ``estimator="global"``: lower error and smoother than ``"local"``; ``"local"`` keeps
      each line a weighted tangent of the trajectory (interpretable A_i).
    - ``projection="fcm"``: the determinant-constrained 1-D projection (M_i,proj = rho_i);
      ``"variance"`` lets wider clusters reach further.
    - ``tol=1e-4`` with ``accelerate=True``: FCM / FCE stop when one step moves no
      prototype coordinate by 1e-4 in the scaled space; the time centres are then a small
      fraction of a step from a clustering converged to 1e-12.
    - ``extrapolation="clamp"``: outside the fitted time range [t_min, t_max] the model is
      evaluated at the nearest end, i.e. it holds the first / last posture. With
      ``"model"`` eq. (4) is used as is: memberships (5) tend to 1/c far away ("fcm"
      projection; towards the widest clusters for "variance"), so the output follows the
      average of all local lines and drifts off linearly.

    Args:
        n_clusters: number of clusters c, 2 <= c <= number of samples.
        m: fuzzifier of the product-space clustering, > 1.
        m_proj: fuzzifier of the memberships (5), > 1.
        method: ``"fce"`` (elliptotypes), ``"gk"`` (Gustafson-Kessel) or ``"fcm"``.
        alpha: elliptotype line weight in [0, 1] (``"fce"`` only).
        rho: GK cluster volumes, scalar or one per cluster; with ``projection="fcm"`` also
            the projected norms M_i,proj = rho_i.
        gamma: GK covariance blend with the scaled identity, in [0, 1].
        beta: GK cap on the covariance eigenvalue ratio, >= 1.
        projection: ``"fcm"`` (M_proj = rho) or ``"variance"`` (M_proj = 1 / sigma_t^2).
        estimator: ``"global"`` or ``"local"`` weighted least squares.
        tol: FCM / FCE: tolerance on the largest change of a prototype coordinate (centres
            in the scaled product space, line directions) in one clustering step; GK: on
            max |U_new - U| per step.
        max_iter: clustering iteration cap.
        scaling: column scaling before clustering: ``"std"``, ``"range"`` or ``"none"``.
        time_scale: weight of the scaled time column (> 1: time counts more).
        extrapolation: ``"clamp"`` or ``"model"`` (see above).
        accelerate: extrapolated clustering iterations (:mod:`studio.fuzzy._acceleration`:
            FCM / FCE SQUAREM and Anderson mixing on the prototypes, GK SQUAREM on the
            partition); False runs the classical alternating optimisation.

    Attributes (after fit; B = 1 when Y was 2-D):
        time_centers_: projected time centres t_i, sorted, shape (B, c).
        output_centers_: output coordinates of the cluster centres, shape (B, c, k); the
            rows of the paper's cluster-centre matrix V (eq. 10).
        A_: slopes [output units / time unit], shape (B, c, k).
        d_: offsets [output units], shape (B, c, k).
        proj_widths_: projected fuzzy standard deviations sigma_t,i, shape (B, c).
        proj_norms_: M_i,proj used in (5), shape (B, c).
        memberships_: w_i(t_k) at the training samples, shape (B, n, c).
        n_iter_: clustering steps per problem, shape (B,).
        converged_: whether each problem met ``tol`` before ``max_iter``, shape (B,).
        modelling_error_: training RMS error per problem [output units], shape (B,).
        time_range_: (t_min, t_max) of the training samples.
        clustering_: the full :class:`~studio.fuzzy.ClusteringResult` (not serialised).
    """

    def __init__(
        self,
        n_clusters: int = 10,
        m: float = 2.0,
        m_proj: float = 2.0,
        method: str = "fce",
        alpha: float = 0.5,
        rho: Any = 1.0,
        gamma: float = 0.0,
        beta: float = 1e15,
        projection: str = "fcm",
        estimator: str = "global",
        tol: float = 1e-4,
        max_iter: int = 300,
        scaling: str = "std",
        time_scale: float = 10.0,
        extrapolation: str = "clamp",
        accelerate: bool = True,
    ) -> None:
        self.n_clusters = n_clusters
        self.m = m
        self.m_proj = m_proj
        self.method = method
        self.alpha = alpha
        self.rho = rho
        self.gamma = gamma
        self.beta = beta
        self.projection = projection
        self.estimator = estimator
        self.tol = tol
        self.max_iter = max_iter
        self.scaling = scaling
        self.time_scale = time_scale
        self.extrapolation = extrapolation
        self.accelerate = accelerate

    # -- fitting -----------------------------------------------------------------------
    def fit(self, t: Any, Y: Any) -> TimeClusterModel:
        """Cluster the product space(s) and fit the consequents.

        Args:
            t: sample times [time units], shape (n,); need not be sorted or unique
                (pooled demonstrations repeat 1..N).
            Y: outputs, shape (n, k) for one product space or (B, n, k) for B
                independent ones sharing the sample times.

        Returns:
            self.

        Raises:
            ParameterError: invalid hyperparameters, NaN/inf, or mismatched shapes.
        """
        t, y, batched = check_data(t, Y)
        p = check_params(self.get_params(), t.shape[0])
        return self._complete(p, t, y, batched, cluster_product_space(p, t, y))

    def _complete(
        self,
        p: CheckedParams,
        t: np.ndarray,
        y: np.ndarray,
        batched: bool,
        result: ClusteringResult,
    ) -> TimeClusterModel:
        """Projection, consequents and learned attributes from a clustering of (t, y)."""
        *parts, residual = complete_batch(p, t, y, result)
        error = np.sqrt(np.mean(residual**2, axis=(1, 2)))
        return self._store(p, t, batched, result, *parts, modelling_error=error)

    def _store(
        self,
        p: CheckedParams,
        t: np.ndarray,
        batched: bool,
        result: ClusteringResult,
        centres: np.ndarray,
        widths: np.ndarray,
        norms: np.ndarray,
        w: np.ndarray,
        slopes: np.ndarray,
        offsets: np.ndarray,
        *,
        modelling_error: np.ndarray,
    ) -> TimeClusterModel:
        """Set the learned attributes."""
        self.A_, self.d_ = slopes, offsets
        self.time_centers_ = centres
        self.output_centers_ = result.centers[..., 1:]
        self.proj_widths_ = widths
        self.proj_norms_ = norms
        self.memberships_ = w
        self.n_iter_ = result.n_iter
        self.converged_ = result.converged
        self.time_range_ = (float(t.min()), float(t.max()))
        self.clustering_ = result
        self.batched_ = batched
        self.m_proj_ = p.m_proj
        self.clamp_ = p.extrapolation == "clamp"
        self.modelling_error_ = modelling_error
        return self

    # -- evaluation --------------------------------------------------------------------
    def memberships(self, t: Any) -> np.ndarray:
        """Memberships (5) at any times, after clamping if ``extrapolation="clamp"``.

        Args:
            t: time points [time units], shape (n_t,) (a scalar counts as one point).

        Returns:
            shape (B, n_t, c); rows sum to 1, exactly 1 at a time centre.
        """
        t = self._check_time(t)
        return time_memberships(t, self.time_centers_, self.proj_norms_, self.m_proj_)

    def predict(self, t: Any) -> np.ndarray:
        """Evaluate the model (4) at any times: between samples, stretched, reversed.

        Args:
            t: time points [time units], shape (n_t,) (a scalar counts as one point).

        Returns:
            shape (n_t, k) if fitted on 2-D Y, else (B, n_t, k).

        Raises:
            NotFittedError: before :meth:`fit`.
        """
        t = self._check_time(t)
        w = time_memberships(t, self.time_centers_, self.proj_norms_, self.m_proj_)
        out = evaluate(t, w, self.A_, self.d_, self.time_centers_)
        return out if self.batched_ else out[0]

    def modelling_error(self, t: Any, Y: Any) -> np.ndarray:
        """RMS error over samples and outputs per problem [output units], shape (B,).

        Args:
            t: times, shape (n,).
            Y: targets shaped like the training outputs: (n, k) or (B, n, k).
        """
        self._require_fitted()
        t_checked, y, batched = check_data(t, Y)
        n_problems, _, n_outputs = self.A_.shape
        if batched != self.batched_ or y.shape[0] != n_problems or y.shape[2] != n_outputs:
            expected = f"({n_problems}, n, {n_outputs})" if self.batched_ else f"(n, {n_outputs})"
            raise ParameterError(f"Y: expected shape {expected}, got {np.shape(Y)}")
        pred = self.predict(t_checked)
        pred = pred if self.batched_ else pred[None]
        return np.sqrt(np.mean((pred - y) ** 2, axis=(1, 2)))

    # -- serialisation -----------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (plain lists, versioned); see :func:`model_to_dict`."""
        from .serialisation import model_to_dict

        return model_to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TimeClusterModel:
        """Rebuild a model written by :meth:`to_dict`; predictions are identical."""
        from .serialisation import model_from_dict

        return model_from_dict(cls, data)

    # -- helpers -----------------------------------------------------------------------
    def _require_fitted(self) -> None:
        if not hasattr(self, "A_"):
            raise NotFittedError("TimeClusterModel is not fitted yet; call fit(t, Y) first")

    def _check_time(self, t: Any) -> np.ndarray:
        self._require_fitted()
        t = np.atleast_1d(as_finite_array("t", t, (0, 1)))
        if self.clamp_:
            t = np.clip(t, *self.time_range_)
        return t
