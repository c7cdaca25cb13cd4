"""Product-space scaling and the prepared problem shared by :func:`fcm`, :func:`fce`, :func:`gk`.

Before clustering, every column of the product space (t, x1..xk) is standardised (or mapped
onto [0, 1]) per problem, and the time column is then weighted by ``time_scale``, so that
time and outputs weigh comparably in every distance; the result is mapped back to data
units at the end (:func:`~studio.fuzzy._result.finish`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from studio.errors import ParameterError

from ._partition import time_spread_partition
from ._validation import (
    as_finite_array,
    as_product_space,
    check_choice,
    check_fuzzifier,
    check_int,
    check_real,
)

SCALINGS = ("std", "range", "none")
"""How product-space columns are scaled before clustering (see :func:`column_scaling`)."""


def column_scaling(
    z: np.ndarray, scaling: str, time_scale: float, by_rows: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Per-problem column offset and scale so that time and outputs weigh comparably.

    ``"std"`` standardises every column (mean 0, standard deviation 1), ``"range"`` maps
    every column onto [0, 1], ``"none"`` leaves the data as it is. A constant column keeps
    scale 1 (it is only shifted). Afterwards the time column (column 0) is multiplied by
    ``time_scale``: values > 1 make time weigh more in every distance.

    Args:
        z: data, shape (B, n, p).
        scaling: one of :data:`SCALINGS`.
        time_scale: weight of the time column after scaling, > 0.
        by_rows: compute the ``"std"`` statistics on the columns laid out as rows (faster,
            see ``benchmarks/bench_fuzzy.py``; equal to round-off, constant columns detected
            exactly). False keeps the original arithmetic bit for bit (Gustafson-Kessel
            uses it).

    Returns:
        offset and scale, each shape (B, 1, p); the clustered data is
        ``(z - offset) / scale``.
    """
    if scaling == "std" and by_rows:  # reductions along the long axis
        rows = np.array(z.swapaxes(1, 2), order="C")  # (B, p, n), always a copy
        mean = rows.mean(axis=2, keepdims=True)
        constant = rows.max(axis=2, keepdims=True) == rows.min(axis=2, keepdims=True)
        rows -= mean
        np.multiply(rows, rows, out=rows)
        scale = np.sqrt(rows.mean(axis=2, keepdims=True))
        # a constant column is shifted exactly onto 0 (its mean may be off in the last bit)
        offset = np.where(constant, z[:, :1, :].swapaxes(1, 2), mean).swapaxes(1, 2)
        scale = np.where(constant, 1.0, scale).swapaxes(1, 2)
    elif scaling == "std":
        offset = z.mean(axis=1, keepdims=True)
        scale = z.std(axis=1, keepdims=True)
    elif scaling == "range":
        offset = z.min(axis=1, keepdims=True)
        scale = z.max(axis=1, keepdims=True) - offset
    else:
        offset = np.zeros((z.shape[0], 1, z.shape[2]))
        scale = np.ones((z.shape[0], 1, z.shape[2]))
    scale = np.where(scale > 0.0, scale, 1.0)
    scale[..., 0] /= time_scale
    return offset, scale


@dataclass(frozen=True)
class PreparedProblem:
    """Checked, scaled data and the initial partition of one clustering call.

    Attributes:
        z_scaled: scaled data, shape (B, n, p).
        offset: column offsets, shape (B, 1, p).
        scale: column scales, shape (B, 1, p).
        u0: initial partition, shape (B, c, n).
        m: fuzzifier.
        tol: tolerance of the stopping rule.
        max_iter: iteration cap.
    """

    z_scaled: np.ndarray
    offset: np.ndarray
    scale: np.ndarray
    u0: np.ndarray
    m: float
    tol: float
    max_iter: int


def prepare(
    z: Any,
    n_clusters: Any,
    m: Any,
    tol: Any,
    max_iter: Any,
    init: Any,
    scaling: Any,
    time_scale: Any,
    init_fuzzifier: float | None = None,
    by_rows: bool = False,
) -> PreparedProblem:
    """Validate the common clustering arguments and build the starting point.

    Args:
        z: product-space data, shape (n, p) or (B, n, p); column 0 is time.
        n_clusters: c, an integer in [2, n].
        m: fuzzifier, > 1.
        tol: tolerance of the stopping rule (prototype or membership change), > 0.
        max_iter: iteration cap, >= 1.
        init: initial partition, shape (c, n) or (B, c, n), nonnegative; columns are
            normalised to sum 1. None: spread evenly along time
            (:func:`~studio.fuzzy._partition.time_spread_partition`).
        scaling: one of ``"std"``, ``"range"``, ``"none"``.
        time_scale: weight of the scaled time column, > 0.
        init_fuzzifier: fuzzifier of the time-spread initial partition (None: ``m``).
        by_rows: the faster column statistics of :func:`column_scaling`.

    Raises:
        ParameterError: any argument out of range or of the wrong shape.
    """
    data, _ = as_product_space(z)
    n_problems, n_samples, _ = data.shape
    c = check_int("n_clusters", n_clusters, 2, n_samples)
    m = check_fuzzifier("m", m)
    tol = check_real("tol", tol, low=0.0, low_open=True)
    max_iter = check_int("max_iter", max_iter, 1)
    scaling = check_choice("scaling", scaling, SCALINGS)
    time_scale = check_real("time_scale", time_scale, low=0.0, low_open=True)
    offset, scale = column_scaling(data, scaling, time_scale, by_rows)
    z_scaled = (data - offset) / scale
    if init is None:
        u0 = time_spread_partition(z_scaled, c, m if init_fuzzifier is None else init_fuzzifier)
    else:
        u0 = as_finite_array("init", init, (2, 3))
        if u0.ndim == 2:
            u0 = np.broadcast_to(u0, (n_problems,) + u0.shape)
        if u0.shape != (n_problems, c, n_samples):
            raise ParameterError(
                f"init: expected shape ({c}, {n_samples}) or ({n_problems}, {c}, {n_samples}), "
                f"got {u0.shape}"
            )
        column_sums = u0.sum(axis=1, keepdims=True)
        if np.any(u0 < 0) or np.any(column_sums <= 0):
            raise ParameterError("init: memberships must be >= 0 with a positive sum per sample")
        u0 = u0 / column_sums
    return PreparedProblem(z_scaled, offset, scale, np.ascontiguousarray(u0), m, tol, max_iter)
