"""Work arrays that the clustering steps and the consequent fit write into, kept per thread.

A refit works on arrays of about 1 MB (a pooled grasp: B = 5, c = 10, n = 330); taken
fresh on every step they may come from new pages, and page faults then cost a share of the
refit. ``benchmarks/bench_fuzzy.py`` prints the page faults and times of a refit with and
without this pool.
"""

from __future__ import annotations

import threading

import numpy as np

_POOL = threading.local()

MAX_ARRAYS = 32
"""The pool is emptied when it reaches this many arrays."""


def scratch(name: str, shape: tuple[int, ...]) -> np.ndarray:
    """A float64 work array of ``shape``, reused between calls (and fits) of a thread.

    Arrays are kept per name and trailing shape; the first rows of the largest one seen are
    lent out, so a refit after the first touches no new memory. The contents are undefined;
    a caller uses an array only until its next request under the same name (one clustering
    at a time per thread), never returns it and never shares it with another thread.

    Args:
        name: what the array is for (one pool entry per name and trailing shape).
        shape: shape of the array, leading axis the batch.
    """
    pool = getattr(_POOL, "arrays", None)
    if pool is None:
        pool = _POOL.arrays = {}
    key = (name, shape[1:])
    array = pool.get(key)
    if array is None or array.shape[0] < shape[0]:
        if len(pool) >= MAX_ARRAYS:
            pool.clear()
        array = pool[key] = np.empty(shape)
    return array[: shape[0]]
