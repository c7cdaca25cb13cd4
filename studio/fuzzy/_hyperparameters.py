"""Hyperparameters of :class:`~studio.fuzzy.TimeClusterModel`: defaults and validation."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from studio.errors import ParameterError, choices

from ._scaling import SCALINGS
from ._validation import (
    as_finite_array,
    check_bool,
    check_choice,
    check_fuzzifier,
    check_int,
    check_real,
    check_rho,
)
from .local_models import ESTIMATORS
from .projection import PROJECTIONS

METHODS = ("fce", "gk", "fcm")
"""Valid values of ``method``."""

EXTRAPOLATIONS = ("clamp", "model")
"""Valid values of ``extrapolation``."""

PARAM_NAMES = (
    "n_clusters",
    "m",
    "m_proj",
    "method",
    "alpha",
    "rho",
    "gamma",
    "beta",
    "projection",
    "estimator",
    "tol",
    "max_iter",
    "scaling",
    "time_scale",
    "extrapolation",
    "accelerate",
)
"""Constructor arguments, in signature order."""


class HyperParameters:
    """The scikit-learn parameter contract over the names in :data:`PARAM_NAMES`."""

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Hyperparameters by name (``deep`` is accepted for compatibility)."""
        return {name: getattr(self, name) for name in PARAM_NAMES}

    def set_params(self, **params: Any):
        """Set hyperparameters by name; they are validated at the next ``fit``.

        Raises:
            ParameterError: an unknown name (the valid names are listed).
        """
        for name, value in params.items():
            if name not in PARAM_NAMES:
                raise ParameterError(
                    f"unknown parameter {name!r}; valid parameters: {choices(PARAM_NAMES)}"
                )
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = type(self)().get_params()
        changed = {k: v for k, v in self.get_params().items() if differs(v, defaults[k])}
        args = ", ".join(f"{k}={v!r}" for k, v in changed.items())
        return f"{type(self).__name__}({args})"


@dataclass(frozen=True)
class CheckedParams:
    """Validated hyperparameters (``rho`` expanded to one value per cluster)."""

    n_clusters: int
    m: float
    m_proj: float
    method: str
    alpha: float
    rho: np.ndarray
    gamma: float
    beta: float
    projection: str
    estimator: str
    tol: float
    max_iter: int
    scaling: str
    time_scale: float
    extrapolation: str
    accelerate: bool


def check_params(params: dict[str, Any], n_samples: int) -> CheckedParams:
    """Validate hyperparameters against the data size.

    Args:
        params: the estimator's ``get_params()``.
        n_samples: number of samples n per problem (c must not exceed it).

    Raises:
        ParameterError: the first invalid hyperparameter, with the valid range or choices.
    """
    method = check_choice("method", params["method"], METHODS)
    projection = check_choice("projection", params["projection"], PROJECTIONS)
    estimator = check_choice("estimator", params["estimator"], ESTIMATORS)
    scaling = check_choice("scaling", params["scaling"], SCALINGS)
    extrapolation = check_choice("extrapolation", params["extrapolation"], EXTRAPOLATIONS)
    n_clusters = check_int("n_clusters", params["n_clusters"], 2, n_samples)
    beta = float("inf") if params["beta"] == "inf" else params["beta"]
    if not (isinstance(beta, float) and beta == float("inf")):
        beta = check_real("beta", beta, low=1.0)
    return CheckedParams(
        n_clusters=n_clusters,
        m=check_fuzzifier("m", params["m"]),
        m_proj=check_fuzzifier("m_proj", params["m_proj"]),
        method=method,
        alpha=check_real("alpha", params["alpha"], low=0.0, high=1.0),
        rho=check_rho(params["rho"], n_clusters),
        gamma=check_real("gamma", params["gamma"], low=0.0, high=1.0),
        beta=float(beta),
        projection=projection,
        estimator=estimator,
        tol=check_real("tol", params["tol"], low=0.0, low_open=True),
        max_iter=check_int("max_iter", params["max_iter"], 1),
        scaling=scaling,
        time_scale=check_real("time_scale", params["time_scale"], low=0.0, low_open=True),
        extrapolation=extrapolation,
        accelerate=check_bool("accelerate", params["accelerate"]),
    )


def json_params(params: dict[str, Any]) -> dict[str, Any]:
    """Hyperparameters as plain JSON values (arrays become lists, numpy scalars floats)."""
    out: dict[str, Any] = {}
    for name, value in params.items():
        if isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float) and value == float("inf"):
            value = "inf"  # strict JSON has no infinity (only beta may be inf)
        out[name] = value
    return out


def differs(value: Any, default: Any) -> bool:
    """Whether a hyperparameter differs from its default (for ``repr``)."""
    try:
        return bool(np.any(np.asarray(value) != np.asarray(default)))
    except (TypeError, ValueError):
        return True


def check_data(t: Any, y: Any) -> tuple[np.ndarray, np.ndarray, bool]:
    """Times (n,) and outputs as (B, n, k), plus whether Y was batched."""
    t = as_finite_array("t", t, (1,))
    y = as_finite_array("Y", y, (2, 3))
    batched = y.ndim == 3
    given_shape = y.shape
    y = y if batched else y[None]
    if y.shape[1] != t.shape[0]:
        raise ParameterError(
            f"t and Y disagree: t has {t.shape[0]} samples, Y has shape {given_shape} "
            f"(samples on axis {1 if batched else 0})"
        )
    if y.shape[0] < 1 or y.shape[2] < 1:
        raise ParameterError(f"Y: need at least one problem and one output, got {given_shape}")
    if np.ptp(t) <= 0.0:
        raise ParameterError("t: all sample times are equal; time clustering needs a time span")
    return t, y, batched
