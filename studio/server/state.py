"""Server state: the shared dataset on disk, per-session grasp libraries, event hooks.

The dataset (:class:`~studio.dataset_store.DatasetStore`: the recordings and their cached
derived arrays) is loaded once and shared by every client. Each session (``studio-session``
header or cookie) has its own library; a route works on ``state.workspace(session)``, the
application core's view of both, and keeps the library it leaves with ``state.commit``.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import Any

from studio.dataset_store import DatasetStore as DatasetStore
from studio.primitives import GraspLibrary
from studio.workspace import Workspace

MAX_SESSIONS = 64

Listener = Callable[[str, dict[str, Any]], None]


class Events:
    """Publish/subscribe hook: listeners (a log, a front end) hear what changed.

    Listeners are called synchronously with ``(event, payload)``; events are
    ``recording_added``, ``recording_deleted``, ``model_fitted``, ``library_imported`` and
    ``replayed``. A failing listener never breaks the request that published the event.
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


class SessionLibraries:
    """One GraspLibrary per session id, least recently used dropped beyond ``max_sessions``.

    Args:
        initial: the library every new session starts from (a library is a value: shared,
            never changed in place).
        max_sessions: sessions kept in memory.
    """

    def __init__(
        self, initial: GraspLibrary | None = None, max_sessions: int = MAX_SESSIONS
    ) -> None:
        self._initial = initial
        self._max = max_sessions
        self._libs: OrderedDict[str, GraspLibrary] = OrderedDict()
        self.lock = threading.RLock()

    def _fresh(self) -> GraspLibrary:
        return self._initial if self._initial is not None else GraspLibrary()

    def get(self, session: str) -> GraspLibrary:
        with self.lock:
            if session not in self._libs:
                self._libs[session] = self._fresh()
            self._libs.move_to_end(session)
            while len(self._libs) > self._max:
                self._libs.popitem(last=False)
            return self._libs[session]

    def set(self, session: str, library: GraspLibrary) -> None:
        with self.lock:
            self._libs[session] = library
            self._libs.move_to_end(session)


class StudioState:
    """Everything the routes share: ``app.state.studio``.

    Args:
        data_dir: dataset folder.
        max_upload_bytes: limit of a request body and of each uploaded file.
        library: initial library of every session (None: empty).
        sessions_dir: where studio sessions are saved (None: ``data_dir``'s parent).

    ``viewer`` is the 3D hand viewer when an extension started one (else None).
    """

    def __init__(
        self,
        data_dir: Path,
        max_upload_bytes: int,
        library: GraspLibrary | None = None,
        sessions_dir: Path | None = None,
    ) -> None:
        self.store = DatasetStore(Path(data_dir))
        self.max_upload_bytes = int(max_upload_bytes)
        self.sessions = SessionLibraries(library)
        self.events = Events()
        self.sessions_dir = Path(sessions_dir) if sessions_dir else self.store.folder.parent
        self.viewer: Any = None
        self.access: Any = None  # the AccessPolicy studio serve installed, if any

    def workspace(self, session: str) -> Workspace:
        """The session's view of the core: the shared dataset and cache, its own library."""
        return Workspace(self.store, self.sessions.get(session))

    def commit(self, session: str, workspace: Workspace) -> None:
        """Keep the library a workspace operation left as the session's."""
        self.sessions.set(session, workspace.library)
