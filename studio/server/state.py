"""Server state: the shared dataset on disk, per-session grasp libraries, event hooks.

The dataset (a folder of MCAP recordings) is loaded once and shared by every client;
recordings are added and removed through :class:`DatasetStore`, which keeps the folder and
its in-memory view in step. Normalised demonstrations (fingertips and joint angles at N
steps) and full-rate fingertips are cached per recording id, so a refit never recomputes
kinematics. Each session (``studio-session`` header or cookie) has its own fitted library.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from studio.errors import FormatError
from studio.primitives import GraspLibrary
from studio.primitives.library import KinematicsCache
from studio.primitives.normalise import DEFAULT_STEPS, normalised_demo
from studio.recordings.dataset import load_dataset
from studio.recordings.recording import Recording
from studio.server.errors import NotFoundError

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


class DatasetStore:
    """The recordings of a dataset folder, by id (file stem), with cached derived arrays.

    Args:
        folder: the dataset folder (must exist; may be empty).
    """

    def __init__(self, folder: Path) -> None:
        folder = Path(folder)
        if not folder.is_dir():
            raise FormatError(
                f"{folder}: not a dataset folder (create it, or pass an existing one)"
            )
        self.folder = folder
        self.lock = threading.RLock()
        self.kinematics = KinematicsCache()
        self.recordings: dict[str, Recording] = {}
        self.load_errors: dict[str, str] = {}
        if any(folder.glob("*.mcap")):
            report = load_dataset(folder, strict=False)
            self.recordings = report.recordings
            self.load_errors = {Path(k).name: v for k, v in report.errors.items()}
        self._normalised: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}
        self._tips: dict[str, np.ndarray] = {}
        for rec_id in self.recordings:  # warm the refit hot path once, at start-up
            self.normalised(rec_id, DEFAULT_STEPS)

    # ------------------------------------------------------------------ look-ups
    def ids(self) -> list[str]:
        with self.lock:
            return list(self.recordings)

    def get(self, rec_id: str) -> Recording:
        """The recording ``rec_id``, or NotFoundError listing the valid ids."""
        with self.lock:
            rec = self.recordings.get(rec_id)
            if rec is None:
                raise NotFoundError("recording", rec_id, self.recordings)
            return rec

    def ids_with_label(self, label: str) -> list[str]:
        with self.lock:
            return [k for k, r in self.recordings.items() if r.label == label]

    def labels(self) -> list[str]:
        with self.lock:
            return sorted({r.label for r in self.recordings.values()})

    def normalised(
        self, rec_id: str, n_steps: int = DEFAULT_STEPS
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fingertips (5, N, 3) [m] and joint angles (N, 20) [rad] at N steps (cached)."""
        key = (rec_id, int(n_steps))
        with self.lock:
            if key not in self._normalised:
                self._normalised[key] = normalised_demo(
                    self.get(rec_id), self.kinematics, int(n_steps)
                )
            return self._normalised[key]

    def fingertips(self, rec_id: str) -> np.ndarray:
        """Full-rate fingertips (5, n, 3) [m] of a recording at its hand scale (cached)."""
        with self.lock:
            if rec_id not in self._tips:
                rec = self.get(rec_id)
                self._tips[rec_id] = self.kinematics(rec.hand_scale).fingertips(rec.joint_angles())
            return self._tips[rec_id]

    # ------------------------------------------------------------------ changes
    def taken_names(self) -> set[str]:
        """File names in use (on disk or in memory): a new recording must avoid them."""
        with self.lock:
            return {p.name for p in self.folder.glob("*.mcap")} | {
                f"{k}.mcap" for k in self.recordings
            }

    def add(self, files: dict[str, Recording]) -> None:
        """Register recordings already moved into the folder, by file name."""
        with self.lock:
            for name, rec in files.items():
                rec_id = name[: -len(".mcap")]
                self.recordings[rec_id] = rec
                self.normalised(rec_id, DEFAULT_STEPS)

    def delete(self, rec_id: str) -> Recording:
        """Remove a recording from the folder and the store (NotFoundError when unknown)."""
        with self.lock:
            rec = self.get(rec_id)
            (self.folder / f"{rec_id}.mcap").unlink(missing_ok=True)
            del self.recordings[rec_id]
            self._tips.pop(rec_id, None)
            for key in [k for k in self._normalised if k[0] == rec_id]:
                del self._normalised[key]
            return rec


class SessionLibraries:
    """One GraspLibrary per session id, least recently used dropped beyond ``max_sessions``.

    Args:
        initial: the library every new session starts from (copied by reference of its
            primitives: they are never mutated, only replaced).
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
        base = self._initial
        if base is None:
            return GraspLibrary()
        lib = GraspLibrary(base.model_params, base.combine, base.n_steps)
        lib.primitives = dict(base.primitives)
        return lib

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
