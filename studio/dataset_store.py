"""A dataset folder's recordings in memory, with the arrays derived from them cached.

The dataset (a folder of MCAP recordings) is loaded once; recordings are added and removed
through :class:`DatasetStore`, which keeps the folder and its in-memory view in step.
Normalised demonstrations (fingertips and joint angles at N steps) and full-rate fingertips
are cached per recording id, so a refit never recomputes kinematics. A store can also hold
recordings that live in no folder (``DatasetStore.in_memory``). Thread-safe.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from studio.errors import FormatError, NotFoundError
from studio.primitives.library import KinematicsCache
from studio.primitives.normalise import DEFAULT_STEPS, normalised_demo
from studio.recordings.dataset import load_dataset
from studio.recordings.recording import Recording


class DatasetStore:
    """The recordings of a dataset folder, by id (file stem), with cached derived arrays.

    Args:
        folder: the dataset folder (must exist; may be empty).
        warm: compute the normalised demonstrations at the default N now (the server's
            start-up, so that the first refit is quick).
    """

    def __init__(self, folder: Path, warm: bool = True) -> None:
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
        if warm:
            for rec_id in self.recordings:  # the refit hot path, once
                self.normalised(rec_id, DEFAULT_STEPS)

    @classmethod
    def in_memory(cls, recordings: Mapping[str, Recording]) -> DatasetStore:
        """A store of recordings that live in no folder (ids as given); read-only."""
        store = cls.__new__(cls)
        store.folder = None  # type: ignore[assignment]
        store.lock = threading.RLock()
        store.kinematics = KinematicsCache()
        store.recordings = dict(recordings)
        store.load_errors = {}
        store._normalised = {}
        store._tips = {}
        return store

    def by_hash(self) -> dict[str, str]:
        """Recording id by content hash (``Recording.content_hash``)."""
        with self.lock:
            return {r.content_hash: rec_id for rec_id, r in self.recordings.items()}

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
