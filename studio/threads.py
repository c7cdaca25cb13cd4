"""BLAS threads during fits: one, unless asked otherwise.

The fits multiply small matrices (a few hundred rows by a few columns) many times; a
multi-threaded BLAS can spend more on waking and synchronising its threads than on the
arithmetic, and several fits side by side (the server's worker pool, one fit per core) then
oversubscribe the cores. Issue 11 measured a 100-demonstration fingertip fit at 0.81-1.74 s
with the default BLAS threads against 0.044 s with one, under load;
``benchmarks/bench_blas_threads.py`` repeats the comparison (on the rewritten clustering the
two are within noise of each other, and give bit-identical results). :func:`fit_threads`
caps the BLAS pools for the duration of a fit (``threadpoolctl``); ``STUDIO_BLAS_THREADS=N``
sets another cap (``0``: no cap, the library's default).

The cap is process-wide while it is held (OpenBLAS's pool is global), so nested and
concurrent holders are counted and the previous limits come back when the last one leaves.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from studio.errors import ParameterError

ENV_VAR = "STUDIO_BLAS_THREADS"
DEFAULT_BLAS_THREADS = 1

_lock = threading.Lock()
_holders = 0
_limiter: Any = None
_controller: Any = None


def _blas_controller() -> Any:
    """threadpoolctl's view of the loaded BLAS libraries, made once (finding them costs
    about 0.6 ms, as much as a tenth of a slider refit)."""
    global _controller
    if _controller is None:
        import numpy  # noqa: F401 - the BLAS libraries the fits use are loaded by now
        import scipy.linalg  # noqa: F401
        from threadpoolctl import ThreadpoolController  # type: ignore[import-untyped]

        _controller = ThreadpoolController()
    return _controller


def blas_threads() -> int:
    """The cap fits run with: ``STUDIO_BLAS_THREADS`` (0 = no cap), else 1.

    Raises:
        ParameterError: the variable is not a whole number >= 0.
    """
    raw = os.environ.get(ENV_VAR, "").strip()
    if not raw:
        return DEFAULT_BLAS_THREADS
    if not raw.isdigit():
        raise ParameterError(f"{ENV_VAR} must be a whole number >= 0 (0: no cap), got {raw!r}")
    return int(raw)


def _release_openblas() -> None:
    """Let the next thread set OpenBLAS's (process-wide) pool size.

    threadpoolctl >= 3.6 lets only one "controlling" thread change it and silently ignores
    the others until that thread lets go; this module's own count decides who sets it, and a
    fit may start in one worker thread and the last one end in another.
    """
    try:
        from threadpoolctl import OpenBLASController  # type: ignore[import-untyped]
    except ImportError:  # an older threadpoolctl: no controlling thread
        return
    clear = getattr(OpenBLASController, "clear_controlling_thread", None)
    if clear is not None:
        clear(force=True)


def _enter(limit: int) -> None:
    global _holders, _limiter
    with _lock:
        if _holders == 0:
            _release_openblas()
            _limiter = _blas_controller().limit(limits=limit, user_api="blas")
        _holders += 1


def _leave() -> None:
    global _holders, _limiter
    with _lock:
        _holders -= 1
        if _holders == 0 and _limiter is not None:
            _release_openblas()
            _limiter.restore_original_limits()
            _release_openblas()
            _limiter = None


@contextmanager
def fit_threads(limit: int | None = None) -> Iterator[None]:
    """Run the body with the BLAS thread pools capped (see the module docstring).

    Args:
        limit: threads per BLAS pool (None: :func:`blas_threads`; 0: leave them alone).
    """
    limit = blas_threads() if limit is None else int(limit)
    if limit <= 0:
        yield
        return
    _enter(limit)
    try:
        yield
    finally:
        _leave()
