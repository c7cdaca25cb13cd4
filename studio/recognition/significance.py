"""How much a held-out rate can be trusted: bootstrap intervals and a paired test.

- :func:`bootstrap_interval`: a percentile interval of the mean per-grasp rate, resampling
  recordings (or whole groups, e.g. the subjects of leave-one-subject-out, whose
  recordings are not independent) with replacement; seeded.
- :func:`mcnemar_p`: the exact two-sided McNemar test of two recognisers on the same
  recordings: only the recordings where exactly one of them is right count, and under
  "equally good" each of those goes either way with probability 1/2.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import comb

import numpy as np

N_BOOT = 2000
"""Bootstrap resamples."""


def bootstrap_interval(
    true: Sequence[str],
    predicted: Sequence[str],
    groups: Sequence[str] | None = None,
    level: float = 0.95,
    n_boot: int = N_BOOT,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile interval (low, high) in [0, 1] of the mean per-grasp rate.

    Args:
        true, predicted: class of each recording, length n.
        groups: resample whole groups (e.g. subjects) instead of recordings.
        level: coverage of the interval.
        n_boot: resamples; seed: their generator's seed.
    """
    t, p = np.asarray(true, dtype=object), np.asarray(predicted, dtype=object)
    classes = sorted(set(t.tolist()))
    onehot = (t[:, None] == np.asarray(classes, dtype=object)[None, :]).astype(float)  # (n, C)
    hit = onehot * (t == p)[:, None]
    g = (
        np.arange(len(t))
        if groups is None
        else np.unique(np.asarray(groups), return_inverse=True)[1]
    )
    n_groups = int(g.max()) + 1
    per_group_n = np.zeros((n_groups, len(classes)))
    per_group_hit = np.zeros((n_groups, len(classes)))
    np.add.at(per_group_n, g, onehot)
    np.add.at(per_group_hit, g, hit)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, n_groups, (n_boot, n_groups))
    counts = np.zeros((n_boot, n_groups))  # how often each group is drawn, (B, G)
    np.add.at(counts, (np.repeat(np.arange(n_boot), n_groups), draws.ravel()), 1.0)
    n = counts @ per_group_n  # (B, C)
    h = counts @ per_group_hit
    with np.errstate(invalid="ignore", divide="ignore"):
        rates = np.nanmean(np.where(n > 0, h / np.maximum(n, 1), np.nan), axis=1)
    alpha = (1.0 - level) / 2
    low, high = np.quantile(rates, [alpha, 1.0 - alpha])
    return float(low), float(high)


def mcnemar_p(correct_a: Sequence[bool], correct_b: Sequence[bool]) -> float:
    """Exact two-sided McNemar p-value that recognisers a and b are equally accurate on
    the same recordings (1.0 where they never disagree)."""
    a, b = np.asarray(correct_a, dtype=bool), np.asarray(correct_b, dtype=bool)
    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(~a & b))
    n = only_a + only_b
    if n == 0:
        return 1.0
    tail = sum(comb(n, i) for i in range(min(only_a, only_b) + 1)) / 2.0**n
    return float(min(1.0, 2.0 * tail))
