"""Server state: the shared dataset on disk, per-session grasp libraries, the fit pool,
event hooks.

The dataset (:class:`~studio.dataset_store.DatasetStore`: the recordings and their cached
derived arrays, bounded by bytes) is loaded once and shared by every client. Each session
(``studio-session`` header or cookie) has its own library (:class:`SessionLibraries`: the
most recent in memory, the others kept on disk); a route works on
``state.workspace(session)``, the application core's view of both, and keeps the library it
leaves with ``state.commit``. Fits run through ``await state.run(request, work)``: in the
bounded :class:`WorkPool` (503 when full), cancelled when the client leaves.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import threading
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from queue import SimpleQueue
from typing import Any, TypeVar

from studio.atomic import atomic_write_text
from studio.dataset_store import DatasetStore as DatasetStore
from studio.errors import StudioError
from studio.primitives import GraspLibrary
from studio.primitives.library import parse_json
from studio.recordings.staging import clean_leftovers
from studio.session_ids import check_session
from studio.workspace import Workspace

MAX_SESSIONS = 64
"""Session libraries held in memory; the least recently used beyond are kept on disk."""
MAX_SPILL_BYTES = 256 * 2**20
"""Disk the libraries kept on disk may use; beyond, the least recently used are removed."""
DEFAULT_FIT_TIMEOUT = 30.0
"""Seconds a fit/all may take before it stops (checked between grasps; 400)."""
DEFAULT_QUEUE = 8
"""Fits waiting for a worker beyond those running; one more is answered 503."""
POLL_SECONDS = 0.05
"""How often a waiting request checks whether its client left."""
SPILL_FOLDER = ".libraries"
DEFAULT_MAX_WORK = 20_000_000
"""The largest fit accepted (routes_models.estimated_work: demonstrations x n_steps x c x
max_iter x the method's weight), about 20 s on a 2-core machine; a fit/all of the demo
data at c = 30, n_steps = 200, gk (972,000,000) took 119 s and more before this limit."""

log = logging.getLogger("studio.server")
T = TypeVar("T")

Listener = Callable[[str, dict[str, Any]], None]


class Events:
    """Publish/subscribe hook: listeners (a log, a front end) hear what changed.

    Listeners are called synchronously with ``(event, payload)``; events are
    ``recording_added``, ``recording_changed``, ``recording_deleted``, ``model_fitted``,
    ``library_imported`` and ``replayed``. A failing listener never breaks the request that
    published the event.
    """

    def __init__(self) -> None:
        self._listeners: list[Listener] = []

    def subscribe(self, listener: Listener) -> None:
        self._listeners.append(listener)

    def publish(self, event: str, **payload: Any) -> None:
        for listener in list(self._listeners):
            try:
                listener(event, payload)
            except Exception:  # noqa: BLE001 - a viewer must not break the API
                import logging

                logging.getLogger(__name__).exception("event listener failed on %s", event)


class ServerBusyError(StudioError):
    """Every worker is busy and the queue is full (HTTP 503 with ``Retry-After``)."""

    def __init__(self, workers: int, queue: int, retry_after: int) -> None:
        self.retry_after = retry_after
        super().__init__(
            f"the server is busy: {workers} fits running and {queue} waiting (the limits); "
            f"try again in {retry_after} s"
        )


class WorkCancelled(StudioError):
    """The work was cancelled: its client went away, or the server is stopping."""


class Job:
    """One piece of work in the pool; ``check()`` between steps stops it once cancelled."""

    def __init__(self) -> None:
        self._cancelled = threading.Event()

    def cancel(self) -> None:
        self._cancelled.set()

    @property
    def cancelled(self) -> bool:
        return self._cancelled.is_set()

    def check(self, *_progress: Any) -> None:
        """Raise WorkCancelled once cancelled (usable as a ``progress`` callback)."""
        if self._cancelled.is_set():
            raise WorkCancelled("the work was cancelled (its client left, or the server stops)")


_Item = tuple[Callable[[Job], Any], Job, Future]


class WorkPool:
    """A bounded pool of daemon worker threads for fits, with a bounded queue.

    At most ``workers`` jobs run at once and ``queue`` more wait; one more is refused with
    :class:`ServerBusyError` at once (nothing is queued without bound). The threads are
    daemons, so a stopping server never waits for a fit; :meth:`close` cancels every job.

    Args:
        workers: jobs running at once (default: the machine's cores).
        queue: jobs waiting beyond those.
        retry_after: the seconds a refused client is told to wait.
    """

    def __init__(
        self, workers: int | None = None, queue: int = DEFAULT_QUEUE, retry_after: int = 2
    ) -> None:
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.queue_limit = max(0, int(queue))
        self.retry_after = int(retry_after)
        self._items: SimpleQueue[_Item | None] = SimpleQueue()
        self._lock = threading.Lock()
        self._jobs: set[Job] = set()
        self._threads: list[threading.Thread] = []
        self._closed = False

    @property
    def admitted(self) -> int:
        """Jobs running or waiting."""
        with self._lock:
            return len(self._jobs)

    def submit(self, fn: Callable[[Job], Any]) -> tuple[Job, Future]:
        """Queue ``fn(job)``; its future holds the result (ServerBusyError when full)."""
        job, future = Job(), Future()  # type: ignore[var-annotated]
        with self._lock:
            if self._closed:
                raise WorkCancelled("the server is stopping")
            if len(self._jobs) >= self.workers + self.queue_limit:
                raise ServerBusyError(self.workers, self.queue_limit, self.retry_after)
            self._jobs.add(job)
            if len(self._threads) < self.workers:
                self._start_thread()
        self._items.put((fn, job, future))
        return job, future

    def _start_thread(self) -> None:
        thread = threading.Thread(target=self._work, name="studio-fit", daemon=True)
        self._threads.append(thread)
        thread.start()

    def _work(self) -> None:
        while (item := self._items.get()) is not None:
            fn, job, future = item
            try:
                if job.cancelled:
                    raise WorkCancelled("cancelled before it started")
                future.set_result(fn(job))
            except BaseException as exc:  # noqa: BLE001 - handed to the waiting request
                future.set_exception(exc)
            finally:
                with self._lock:
                    self._jobs.discard(job)

    def close(self) -> None:
        """Cancel every job (running ones stop at their next check) and end the threads."""
        with self._lock:
            self._closed = True
            jobs, threads = list(self._jobs), list(self._threads)
        for job in jobs:
            job.cancel()
        for _ in threads:
            self._items.put(None)


class SessionLibraries:
    """One GraspLibrary per session id: the most recent ``max_sessions`` in memory, the
    others kept on disk (``spill_dir/<session>.json``, written atomically) and read back
    when their session returns.

    The disk they use is bounded by ``max_spill_bytes``: past it the libraries of the
    sessions unused for the longest time are removed (logged). Without ``spill_dir`` an
    evicted library is dropped (logged) and its session starts again from ``initial``.

    Args:
        initial: the library every new session starts from (a library is a value: shared,
            never changed in place).
        max_sessions: sessions kept in memory.
        spill_dir: where evicted libraries are kept (None: nowhere).
        max_spill_bytes: disk those files may use together [bytes].
    """

    def __init__(
        self,
        initial: GraspLibrary | None = None,
        max_sessions: int = MAX_SESSIONS,
        spill_dir: Path | None = None,
        max_spill_bytes: int = MAX_SPILL_BYTES,
    ) -> None:
        self._initial = initial
        self._max = max(1, int(max_sessions))
        self._libs: OrderedDict[str, GraspLibrary] = OrderedDict()
        self.spill_dir = Path(spill_dir) if spill_dir is not None else None
        self.max_spill_bytes = int(max_spill_bytes)
        self.lock = threading.RLock()

    def _fresh(self) -> GraspLibrary:
        return self._initial if self._initial is not None else GraspLibrary()

    def _spill_path(self, session: str) -> Path | None:
        if self.spill_dir is None:
            return None
        return self.spill_dir / f"{check_session(session, 'session')}.json"

    def _read_back(self, session: str) -> GraspLibrary | None:
        """The session's library kept on disk (the file is removed: memory holds it now)."""
        path = self._spill_path(session)
        if path is None or not path.is_file():
            return None
        try:
            lib = GraspLibrary.from_dict(parse_json(path.read_text("utf-8"), path.name), path.name)
        except (StudioError, OSError, UnicodeDecodeError) as exc:
            log.error("session %s: its kept library %s is unreadable (%s)", session, path, exc)
            return None
        path.unlink(missing_ok=True)
        return lib

    def _spill(self, session: str, lib: GraspLibrary) -> None:
        """Keep an evicted library on disk (a session's untouched start needs no file)."""
        path = self._spill_path(session)
        if lib is self._initial or (self._initial is None and not lib.labels):
            return
        if path is None:
            log.warning("session %s: library dropped (no folder to keep it in)", session)
            return
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, json.dumps(lib.to_dict(), allow_nan=False))
        except (OSError, ValueError) as exc:
            log.error("session %s: its library could not be kept on disk (%s)", session, exc)
            return
        self._bound_disk()

    def _bound_disk(self) -> None:
        """Remove the least recently kept libraries while they use more than the limit."""
        assert self.spill_dir is not None
        files = sorted(self.spill_dir.glob("*.json"), key=lambda p: p.stat().st_mtime)
        total = sum(p.stat().st_size for p in files)
        while files and total > self.max_spill_bytes:
            oldest = files.pop(0)
            total -= oldest.stat().st_size
            oldest.unlink(missing_ok=True)
            log.warning(
                "removed the kept library %s: kept libraries are limited to %d bytes",
                oldest.name,
                self.max_spill_bytes,
            )

    def in_memory(self) -> list[str]:
        """Session ids whose library is in memory, least recently used first."""
        with self.lock:
            return list(self._libs)

    def get(self, session: str) -> GraspLibrary:
        with self.lock:
            if session not in self._libs:
                self._libs[session] = self._read_back(session) or self._fresh()
            self._libs.move_to_end(session)
            self._evict()
            return self._libs[session]

    def set(self, session: str, library: GraspLibrary) -> None:
        with self.lock:
            self._libs[session] = library
            self._libs.move_to_end(session)
            self._evict()
            path = self._spill_path(session)
            if path is not None:
                path.unlink(missing_ok=True)  # memory holds the newer one

    def _evict(self) -> None:
        while len(self._libs) > self._max:
            session, lib = self._libs.popitem(last=False)
            self._spill(session, lib)


class StudioState:
    """Everything the routes share: ``app.state.studio``.

    Args:
        data_dir: dataset folder.
        max_upload_bytes: limit of a request body and of each uploaded file.
        library: initial library of every session (None: empty).
        sessions_dir: where studio sessions are saved (None: ``data_dir``'s parent); the
            libraries of sessions evicted from memory are kept in its ``.libraries/``.
        workers, queue: the fit pool's size and queue limit (:class:`WorkPool`).
        cache_bytes: memory the dataset's derived arrays may use (None: the default).

    ``viewer`` is the 3D hand viewer when an extension started one (else None).
    """

    def __init__(
        self,
        data_dir: Path,
        max_upload_bytes: int,
        library: GraspLibrary | None = None,
        sessions_dir: Path | None = None,
        workers: int | None = None,
        queue: int = DEFAULT_QUEUE,
        cache_bytes: int | None = None,
    ) -> None:
        # what a crash left (staging folders, temporary files) is finished or removed before
        # anything is read: only at start-up, when no other process writes here
        self.cleaned = clean_leftovers(Path(data_dir)) if Path(data_dir).is_dir() else []
        self.store = DatasetStore(Path(data_dir), cache_bytes=cache_bytes)
        self.max_upload_bytes = int(max_upload_bytes)
        self.sessions_dir = Path(sessions_dir) if sessions_dir else self.store.folder.parent
        if self.sessions_dir.is_dir():
            self.cleaned += clean_leftovers(self.sessions_dir)
        for line in self.cleaned:
            logging.getLogger("studio.server").warning("start-up: %s", line)
        self.sessions = SessionLibraries(library, spill_dir=self.sessions_dir / SPILL_FOLDER)
        self.pool = WorkPool(workers, queue)
        self.max_work = DEFAULT_MAX_WORK  # create_app sets the server's
        self.fit_timeout = DEFAULT_FIT_TIMEOUT
        self.events = Events()
        self.viewer: Any = None
        self.access: Any = None  # the AccessPolicy studio serve installed, if any

    def workspace(self, session: str) -> Workspace:
        """The session's view of the core: the shared dataset and cache, its own library."""
        return Workspace(self.store, self.sessions.get(session))

    def commit(self, session: str, workspace: Workspace) -> None:
        """Keep the library a workspace operation left as the session's."""
        self.sessions.set(session, workspace.library)

    async def run(self, request: Any, work: Callable[[Job], T]) -> T:
        """Run ``work(job)`` in the fit pool and wait for it, watching the client.

        Raises:
            ServerBusyError: the pool and its queue are full (nothing was started).
            WorkCancelled: the client disconnected (the job is cancelled: it stops at its
                next ``job.check()``, and a job still queued never starts).
        """
        job, future = self.pool.submit(work)
        waiting = asyncio.wrap_future(future)
        try:
            while True:
                done, _ = await asyncio.wait({waiting}, timeout=POLL_SECONDS)
                if done:
                    return waiting.result()
                if await request.is_disconnected():
                    job.cancel()
                    raise WorkCancelled("the client disconnected; its work was cancelled")
        except asyncio.CancelledError:  # the server stops, or the connection was dropped
            job.cancel()
            raise
