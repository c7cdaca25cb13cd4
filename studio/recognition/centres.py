"""Cluster-centre matrices V (eq. 10-11) of recordings, clustered as the models were."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from studio.fuzzy import TimeClusterModel
from studio.primitives.library import KinematicsCache
from studio.primitives.normalise import DEFAULT_STEPS, normalised_demo, step_times
from studio.recordings.recording import Recording


def normalised_fingertips(
    recordings: Sequence[Recording],
    n_steps: int = DEFAULT_STEPS,
    kinematics: KinematicsCache | None = None,
) -> np.ndarray:
    """Fingertips of each recording at N normalised steps, shape (R, 5, N, 3) [m]."""
    kinematics = kinematics or KinematicsCache()
    return np.stack([normalised_demo(r, kinematics, n_steps)[0] for r in recordings])


def centre_matrices(tips: np.ndarray, model_params: dict[str, Any], batch: int = 75) -> np.ndarray:
    """V of each recording: its own TS fingertip model's output centres, sorted by time.

    Args:
        tips: normalised trajectories, shape (R, 5, N, k): fingertips [m] (k = 3) or a
            finger's joint angles [rad] (k = 4).
        model_params: the library's TimeClusterModel hyperparameters (same c as the models).
        batch: independent problems per vectorised call (R * 5 problems in all).

    Returns:
        V, shape (R, 5, c, k).
    """
    n_rec, n_fingers, n_steps, k = tips.shape
    t = step_times(n_steps)
    flat = tips.reshape(n_rec * n_fingers, n_steps, k)
    parts = [
        TimeClusterModel(**model_params).fit(t, flat[i : i + batch]).output_centers_
        for i in range(0, flat.shape[0], batch)
    ]
    return np.concatenate(parts).reshape(n_rec, n_fingers, -1, k)
