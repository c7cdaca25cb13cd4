"""Held-out evaluation of a recogniser over the splits of :mod:`studio.recognition.splits`.

Each fold fits a fresh, unfitted copy of the recogniser (``clone``) on the training
recordings only and predicts the test recordings, so no recording is ever recognised by a
model (or a feature scaling) that saw it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from studio.recognition.baselines.features import as_recording_list
from studio.recognition.splits import check_disjoint, make_splits


@dataclass
class CrossValidation:
    """Result of :func:`cross_validate`.

    Attributes:
        scheme: the split scheme.
        labels: true label of each recording, in input order.
        predicted: held-out prediction of each recording, in input order.
        n_folds: number of folds.
        fit_seconds: wall time spent in ``fit`` over all folds [s].
        predict_seconds: wall time spent in ``predict`` over all folds [s].
        per_label: fraction of each label's recordings recognised correctly, in [0, 1].
    """

    scheme: str
    labels: list[str]
    predicted: list[str]
    n_folds: int
    fit_seconds: float
    predict_seconds: float
    per_label: dict[str, float] = field(default_factory=dict)

    @property
    def accuracy(self) -> float:
        """Fraction of recordings recognised correctly, in [0, 1]."""
        return float(np.mean([p == t for p, t in zip(self.predicted, self.labels, strict=True)]))

    @property
    def seconds(self) -> float:
        """Total wall time [s]."""
        return self.fit_seconds + self.predict_seconds


def _fold(model, recs, train, test) -> tuple[list[str], float, float]:
    """Fit a clone of ``model`` on ``train``, predict ``test``: predictions and the fit and
    predict wall times [s]."""
    fold_model = model.clone()
    start = time.perf_counter()
    fold_model.fit([recs[i] for i in train])
    fit_s = time.perf_counter() - start
    start = time.perf_counter()
    predicted = [str(p) for p in fold_model.predict([recs[i] for i in test])]
    return predicted, fit_s, time.perf_counter() - start


def cross_validate(
    model, recordings, scheme: str = "loo", k: int = 5, seed: int = 0, jobs: int | None = 1
) -> CrossValidation:
    """Held-out predictions of every recording.

    Args:
        model: a recogniser with ``clone``, ``fit`` and ``predict`` (e.g.
            :class:`~studio.recognition.baselines.HMMClassifier`); it is not modified.
        recordings: labelled recordings (a sequence, or a mapping id -> Recording).
        scheme, k, seed: passed to :func:`~studio.recognition.splits.make_splits`.
        jobs: folds run in this many worker processes (None: one per core, see
            :func:`~studio.recognition.parallel.map_folds`); the predictions do not depend
            on it.

    Returns:
        The predictions, accuracy per label and wall times.

    Raises:
        LeakError: a split has the same content in train and test (a duplicate recording).
    """
    recs = as_recording_list(recordings, need_labels=True)
    labels = [r.label for r in recs]
    splits = make_splits(labels, [r.subject for r in recs], scheme=scheme, k=k, seed=seed)
    check_disjoint(recs, splits)
    from studio.recognition.parallel import map_folds

    predicted: list[str | None] = [None] * len(recs)
    fit_s = predict_s = 0.0
    folds = map_folds(lambda f: _fold(model, recs, *splits[f]), len(splits), jobs)
    for (_, test), (fold_predicted, fold_fit, fold_predict) in zip(splits, folds, strict=True):
        for i, label in zip(test, fold_predicted, strict=True):
            predicted[i] = label
        fit_s += fold_fit
        predict_s += fold_predict
    per_label = {
        lab: float(np.mean([predicted[i] == lab for i in range(len(recs)) if labels[i] == lab]))
        for lab in sorted(set(labels))
    }
    return CrossValidation(
        scheme=scheme,
        labels=labels,
        predicted=[str(p) for p in predicted],
        n_folds=len(splits),
        fit_seconds=fit_s,
        predict_seconds=predict_s,
        per_label=per_label,
    )
