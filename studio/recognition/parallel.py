"""Evaluation folds in parallel over the machine's cores (forked worker processes).

A fold's work is CPU-bound numpy on small arrays, where one process per core pays and
BLAS threads do not: each worker runs with one BLAS thread. The task is handed to the
workers by ``fork`` (nothing is pickled but the fold indices and the results), so this
runs in parallel only where ``fork`` exists (Linux, macOS) and otherwise in this process.

``STUDIO_JOBS=N`` caps the workers (``1``: always in this process).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from typing import Any

_TASK: Callable[[int], Any] | None = None


def default_jobs(n_tasks: int) -> int:
    """Workers for ``n_tasks`` folds: the usable cores, at most ``STUDIO_JOBS``, at most
    one per fold."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    cap = os.environ.get("STUDIO_JOBS", "").strip()
    if cap.isdigit() and int(cap) > 0:
        cores = min(cores, int(cap))
    return max(1, min(cores, n_tasks))


def _run_chunk(indices: list[int]) -> list[Any]:
    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

    assert _TASK is not None
    with threadpool_limits(limits=1, user_api="blas"):
        return [_TASK(i) for i in indices]


def map_folds(task: Callable[[int], Any], n_tasks: int, jobs: int | None = None) -> list[Any]:
    """``[task(0), ..., task(n_tasks - 1)]``, the tasks split over ``jobs`` forked workers
    (None: :func:`default_jobs`) in contiguous chunks; in this process for one job."""
    global _TASK
    jobs = default_jobs(n_tasks) if jobs is None else max(1, min(int(jobs), n_tasks))
    if jobs == 1 or "fork" not in multiprocessing.get_all_start_methods():
        return [task(i) for i in range(n_tasks)]
    chunks = [list(range(n_tasks))[j::jobs] for j in range(jobs)]
    _TASK = task
    try:
        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            parts = pool.map(_run_chunk, chunks)
    finally:
        _TASK = None
    out: list[Any] = [None] * n_tasks
    for chunk, part in zip(chunks, parts, strict=True):
        for i, value in zip(chunk, part, strict=True):
            out[i] = value
    return out
