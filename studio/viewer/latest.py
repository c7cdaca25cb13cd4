"""Newest-wins hand-off of postures from the web socket to the viewer.

:meth:`LatestPostures.offer` never blocks and keeps at most one pending posture per
session: a newer one replaces it (it is *superseded*, never applied). One daemon thread
applies whatever is pending, so a slow viewer drops intermediate postures instead of
falling behind. Postures are (q [rad] (20,), t) as in :mod:`studio.viewer.sessions`.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import numpy as np

log = logging.getLogger("studio.viewer")
Apply = Callable[[str, np.ndarray, "float | None"], object]


class LatestPostures:
    """Pending postures by session, applied by one background thread.

    Args:
        apply: called as ``apply(session, q, t)`` for each posture taken (errors are logged).
    """

    def __init__(self, apply: Apply) -> None:
        self._apply = apply
        self._pending: dict[str, tuple[np.ndarray, float | None]] = {}
        self._wake = threading.Condition()
        self._stopping = False
        self._busy = False
        self._thread: threading.Thread | None = None
        self.superseded = 0
        """Postures replaced by a newer one before they were applied."""

    def start(self) -> None:
        """Start the applying thread (once). After a :meth:`stop` whose join timed out, the
        old thread (still applying) carries on as the one applier instead of a second."""
        with self._wake:
            self._stopping = False
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(
                    target=self._run, name="studio-viewer-postures", daemon=True
                )
                self._thread.start()

    def stop(self, timeout: float = 2.0) -> bool:
        """Stop the thread; postures still pending are dropped.

        Args:
            timeout: how long to wait for a posture being applied [s].

        Returns:
            True when the thread has ended (or never ran), False when it is still applying
            after ``timeout`` (it ends after that posture; until then :meth:`start` reuses it).
        """
        with self._wake:
            self._stopping = True
            self._pending.clear()
            self._wake.notify_all()
            thread = self._thread
        if thread is None:
            return True
        if thread is not threading.current_thread():
            thread.join(timeout)
        return not thread.is_alive()

    def offer(self, session: str, q: np.ndarray, t: float | None) -> bool:
        """Leave the newest posture of ``session``; True when it replaced a pending one."""
        with self._wake:
            replaced = session in self._pending
            self.superseded += int(replaced)
            self._pending[session] = (q, t)
            self._wake.notify_all()  # the applier, and idle() waiters
            return replaced

    def idle(self, timeout: float = 2.0) -> bool:
        """Wait until nothing is pending or being applied; False on timeout."""
        with self._wake:
            return self._wake.wait_for(lambda: not self._pending and not self._busy, timeout)

    def _run(self) -> None:
        while True:
            with self._wake:
                self._busy = False
                self._wake.notify_all()
                self._wake.wait_for(lambda: self._pending or self._stopping)
                if self._stopping:
                    self._thread = None  # cleared by the thread itself: no second applier
                    return
                batch, self._pending = self._pending, {}
                self._busy = True
            for session, (q, t) in batch.items():
                try:
                    self._apply(session, q, t)
                except Exception:  # noqa: BLE001 - one bad client must not stop the viewer
                    log.exception("applying a posture to session %s failed", session)
