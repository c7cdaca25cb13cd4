"""Rank the grasp models of a library for a recording by the norm of eq. (12)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from studio.errors import ParameterError, choices
from studio.primitives.library import GraspLibrary
from studio.recognition.centres import centre_matrices, normalised_fingertips
from studio.recognition.merge import ClassMerger
from studio.recordings.recording import Recording

NORMS = ("l1", "fro")
"""``l1``: elementwise 1-norm sum |V_model - V_grasp| (the paper writes ||.||_1);
``fro``: Frobenius (the paper calls its norm Euclidean)."""
DEFAULT_NORM = "l1"


@dataclass(frozen=True)
class Ranking:
    """Models ranked for one recording, best (smallest norm) first.

    Attributes:
        classes: class names (grasp labels, or merged classes), best first.
        norms: their norms N_l [m], same order.
    """

    classes: tuple[str, ...]
    norms: tuple[float, ...]

    @property
    def best(self) -> str:
        return self.classes[0]

    def to_dict(self) -> dict:
        return {
            "best": self.best,
            "ranking": [
                {"grasp": c, "norm": n} for c, n in zip(self.classes, self.norms, strict=True)
            ],
        }


def matrix_norms(diff: np.ndarray, norm: str) -> np.ndarray:
    """Norms of V differences over the last three axes (5, c, 3)."""
    if norm == "l1":
        return np.abs(diff).sum(axis=(-3, -2, -1))
    if norm == "fro":
        return np.sqrt((diff**2).sum(axis=(-3, -2, -1)))
    raise ParameterError(f"unknown norm {norm!r}; valid: {choices(NORMS)}")


def model_norms(library: GraspLibrary, V: np.ndarray, norm: str = DEFAULT_NORM) -> np.ndarray:
    """N_l for every grasp model of the library, shape (R, L), for V of shape (R, 5, c, 3).

    With ``combine="nearest"`` a model's norm is that of its nearest demonstration.
    """
    prims = [library[label] for label in library.labels]
    c = prims[0].centers_.shape[1]
    if V.shape[-2] != c:
        raise ParameterError(f"grasp clustered with c = {V.shape[-2]} but the library has c = {c}")
    if library.combine == "nearest":
        d_max = max(p.demo_centers_.shape[0] for p in prims)
        stack = np.full((len(prims), d_max) + prims[0].demo_centers_.shape[1:], np.inf)
        for i, p in enumerate(prims):
            stack[i, : p.demo_centers_.shape[0]] = p.demo_centers_
        diff = stack[None] - V[:, None, None]  # (R, L, D, 5, c, 3)
        norms = matrix_norms(np.where(np.isfinite(diff), diff, 0.0), norm)
        norms = np.where(np.isfinite(stack[None, ..., 0, 0, 0]), norms, np.inf)
        return norms.min(axis=2)
    models = np.stack([p.centers_ for p in prims])  # (L, 5, c, 3)
    return matrix_norms(models[None] - V[:, None], norm)


def rank_norms(
    norms: np.ndarray, labels: Sequence[str], merger: ClassMerger | None = None
) -> Ranking:
    """A Ranking from one row of norms; a merged class takes its best member's norm."""
    best: dict[str, float] = {}
    for label, value in zip(labels, norms.tolist(), strict=True):
        cls = merger(label) if merger else label
        best[cls] = min(value, best.get(cls, np.inf))
    order = sorted(best, key=lambda k: (best[k], k))
    return Ranking(tuple(order), tuple(float(best[k]) for k in order))


def classify(
    recordings: Sequence[Recording],
    library: GraspLibrary,
    norm: str = DEFAULT_NORM,
    merge_groups: Sequence[Sequence[str]] = (),
) -> list[Ranking]:
    """Rank every grasp model of ``library`` for each recording (one vectorised batch)."""
    if norm not in NORMS:
        raise ParameterError(f"unknown norm {norm!r}; valid: {choices(NORMS)}")
    if not library.labels:
        raise ParameterError("the library holds no grasp models")
    merger = ClassMerger(merge_groups, library.labels) if merge_groups else None
    tips = normalised_fingertips(recordings, library.n_steps)
    V = centre_matrices(tips, library.model_params)
    norms = model_norms(library, V, norm)
    return [rank_norms(row, library.labels, merger) for row in norms]
