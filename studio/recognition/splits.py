"""Evaluation splits: which recordings a recogniser is fitted on and which it is tested on.

Every scheme tests each recording exactly once and never on a model that saw it:

* ``"loo"`` -- leave one out: one fold per recording, ``test = [i]``.
* ``"loso"`` -- leave one subject (operator) out: one fold per subject, the test set is
  every recording of that subject. This measures how a recogniser carries over to a
  person it has never seen, the harder and more honest number.
* ``"kfold"`` -- stratified k-fold: the recordings of each label are shuffled (seeded)
  and dealt round-robin over ``k`` folds, so every fold holds every label.

Splits are plain index arrays into the caller's sequence of recordings, deterministic
for a given seed. :func:`check_disjoint` refuses a split that has the same content (a
duplicate recording, however it is named or labelled) in its training and its test set:
such a test recording is recognised by a model that saw it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from studio.errors import ParameterError, choices
from studio.recordings.duplicates import DuplicateError, describe, duplicate_groups
from studio.recordings.recording import Recording

SCHEMES = ("loo", "loso", "kfold")

Split = tuple[np.ndarray, np.ndarray]


def make_splits(
    labels: Sequence[str],
    subjects: Sequence[str] | None = None,
    scheme: str = "loo",
    k: int = 5,
    seed: int = 0,
) -> list[Split]:
    """Train/test index splits of a dataset.

    Args:
        labels: grasp label of each recording, length n.
        subjects: subject (operator) of each recording, length n; needed for ``"loso"``
            only (None is accepted for the other schemes).
        scheme: one of :data:`SCHEMES`.
        k: number of folds for ``"kfold"``, 2 <= k <= size of the smallest label class.
        seed: seed of the shuffle for ``"kfold"`` (the other schemes do not shuffle).

    Returns:
        A list of ``(train, test)`` pairs of sorted integer index arrays (dtype intp);
        train and test are disjoint and together hold all n indices. ``"loo"`` folds are
        in index order, ``"loso"`` folds in sorted subject order, ``"kfold"`` folds 0..k-1.

    Raises:
        ParameterError: unknown scheme, fewer than 2 recordings, mismatched lengths,
            k out of range for ``"kfold"``, or fewer than 2 subjects for ``"loso"``.
    """
    if scheme not in SCHEMES:
        raise ParameterError(f"unknown split scheme {scheme!r}; valid schemes: {choices(SCHEMES)}")
    labels = [str(x) for x in labels]
    n = len(labels)
    if n < 2:
        raise ParameterError(f"splitting needs at least 2 recordings, got {n}")
    if subjects is not None:
        subjects = [str(s) for s in subjects]
        if len(subjects) != n:
            raise ParameterError(
                f"labels and subjects differ in length ({n} labels, {len(subjects)} subjects)"
            )
    if scheme == "loo":
        groups = [np.array([i]) for i in range(n)]
    elif scheme == "loso":
        groups = _subject_groups(subjects)
    else:
        groups = _stratified_folds(labels, k, seed)
    return [_complement(n, test) for test in groups]


class LeakError(DuplicateError):
    """A split has the same recording content on both sides (train and test)."""


def check_disjoint(
    recordings: Sequence[Recording],
    splits: Sequence[Split],
    names: Sequence[str] | None = None,
) -> None:
    """Refuse splits where a test recording's content is also in the training set.

    Two recordings are the same content when their ``content_hash`` is equal (times and
    joint angles; names, labels and sources do not count).

    Args:
        recordings: the recordings the split indices point into.
        splits: ``(train, test)`` index pairs (:func:`make_splits`).
        names: optional names of the recordings (e.g. dataset ids) for the message.

    Raises:
        LeakError: naming the first such pair (label/subject/demo index and source of each),
            the number of duplicate groups, and how to resolve it.
    """
    groups = duplicate_groups(recordings)
    if not groups:
        return
    for fold, (train, test) in enumerate(splits):
        in_train = np.zeros(len(recordings), dtype=bool)
        in_train[np.asarray(train, dtype=np.intp)] = True
        in_test = np.zeros(len(recordings), dtype=bool)
        in_test[np.asarray(test, dtype=np.intp)] = True
        for group in groups:
            a = next((i for i in group if in_test[i]), None)
            b = next((i for i in group if in_train[i]), None)
            if a is not None and b is not None:
                more = f"; {len(groups)} groups of duplicates in all" if len(groups) > 1 else ""
                name_a, name_b = (names[a], names[b]) if names is not None else (None, None)
                raise LeakError(
                    f"split {fold}: test recording {describe(recordings[a], name_a)} has the "
                    f"same content (times, joint angles) as training recording "
                    f"{describe(recordings[b], name_b)}, so it would be recognised by a model "
                    f"that saw it{more}; remove the duplicate from the dataset"
                )


def _complement(n: int, test: np.ndarray) -> Split:
    """``(train, test)`` with train = every index of range(n) not in test."""
    test = np.sort(np.asarray(test, dtype=np.intp))
    in_test = np.zeros(n, dtype=bool)
    in_test[test] = True
    return np.flatnonzero(~in_test).astype(np.intp), test


def _subject_groups(subjects: list[str] | None) -> list[np.ndarray]:
    """Indices of each subject's recordings, subjects in sorted order."""
    if subjects is None:
        raise ParameterError("scheme 'loso' needs the subject of every recording")
    names = np.asarray(subjects, dtype=object)
    distinct = sorted(set(subjects))
    if len(distinct) < 2:
        raise ParameterError(
            f"scheme 'loso' needs recordings of at least 2 subjects, got {len(distinct)} "
            f"({choices(distinct)})"
        )
    return [np.flatnonzero(names == s) for s in distinct]


def _stratified_folds(labels: list[str], k: int, seed: int) -> list[np.ndarray]:
    """Indices of k folds, each label's recordings shuffled and dealt round-robin.

    The dealing of each label starts where the previous label's stopped, so fold sizes
    differ by at most one recording overall.
    """
    try:
        k_int = int(k)
    except (TypeError, ValueError):
        raise ParameterError(f"k must be an integer, got {k!r}") from None
    if k_int != k:
        raise ParameterError(f"k must be an integer, got {k!r}")
    names = np.asarray(labels, dtype=object)
    distinct = sorted(set(labels))
    counts = {lab: int((names == lab).sum()) for lab in distinct}
    smallest = min(distinct, key=lambda lab: counts[lab])
    if k_int < 2 or k_int > counts[smallest]:
        raise ParameterError(
            f"k must be within [2, {counts[smallest]}] (the smallest label, "
            f"{smallest!r}, has {counts[smallest]} recordings), got {k}"
        )
    rng = np.random.default_rng(seed)
    fold_of = np.empty(len(labels), dtype=np.intp)
    start = 0
    for lab in distinct:
        members = rng.permutation(np.flatnonzero(names == lab))
        fold_of[members] = (start + np.arange(members.size)) % k_int
        start = (start + members.size) % k_int
    return [np.flatnonzero(fold_of == f) for f in range(k_int)]
