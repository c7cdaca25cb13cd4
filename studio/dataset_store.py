"""A dataset folder's recordings in memory, with the arrays derived from them cached.

The dataset (a folder of MCAP recordings) is loaded once; recordings are added and removed
through :class:`DatasetStore`, which keeps the folder and its in-memory view in step.
Normalised demonstrations (fingertips and joint angles at N steps) and full-rate fingertips
are cached per recording id, so a refit never recomputes kinematics. The cache is bounded
by bytes (``cache_bytes``, default :data:`DEFAULT_CACHE_BYTES`): past the bound the least
recently used arrays are dropped (and recomputed when asked for again). A store can also
hold recordings that live in no folder (``DatasetStore.in_memory``). Thread-safe.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from studio.errors import FormatError, NotFoundError
from studio.primitives.library import KinematicsCache
from studio.primitives.normalise import DEFAULT_STEPS, normalised_demo
from studio.recordings.dataset import load_dataset
from studio.recordings.recording import Recording

DEFAULT_CACHE_BYTES = 256 * 2**20


def _nbytes(value: Any) -> int:
    """Bytes held by an array or a tuple of arrays."""
    if isinstance(value, tuple):
        return sum(_nbytes(v) for v in value)
    return int(getattr(value, "nbytes", 0))


class ByteLRU:
    """A mapping bounded by the bytes of its values, least recently used dropped first.

    A value larger than the whole bound is returned but not kept. Not thread-safe on its
    own (the store's lock guards it).

    Args:
        max_bytes: the bound [bytes] (> 0).
    """

    def __init__(self, max_bytes: int = DEFAULT_CACHE_BYTES) -> None:
        if not int(max_bytes) > 0:
            raise ValueError(f"the cache bound must be > 0 bytes, got {max_bytes}")
        self.max_bytes = int(max_bytes)
        self.nbytes = 0
        self._items: OrderedDict[Hashable, tuple[Any, int]] = OrderedDict()

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items

    def keys(self) -> list[Hashable]:
        return list(self._items)

    def get_or_make(self, key: Hashable, make: Callable[[], Any]) -> Any:
        """The cached value of ``key`` (now the most recent), else ``make()`` kept."""
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key][0]
        value = make()
        size = _nbytes(value)
        if size <= self.max_bytes:
            self._items[key] = (value, size)
            self.nbytes += size
            while self.nbytes > self.max_bytes:
                self.pop(next(iter(self._items)))
        return value

    def pop(self, key: Hashable) -> None:
        """Forget ``key`` (nothing when absent)."""
        item = self._items.pop(key, None)
        if item is not None:
            self.nbytes -= item[1]


class DatasetStore:
    """The recordings of a dataset folder, by id (file stem), with cached derived arrays.

    Args:
        folder: the dataset folder (must exist; may be empty).
        warm: compute the normalised demonstrations at the default N now (the server's
            start-up, so that the first refit is quick).
        cache_bytes: memory the cached derived arrays may use (None: 256 MiB).
    """

    def __init__(self, folder: Path, warm: bool = True, cache_bytes: int | None = None) -> None:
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
        self.cache = ByteLRU(cache_bytes or DEFAULT_CACHE_BYTES)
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
        store.cache = ByteLRU()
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
        with self.lock:
            rec = self.get(rec_id)
            return self.cache.get_or_make(
                ("normalised", rec_id, int(n_steps)),
                lambda: normalised_demo(rec, self.kinematics, int(n_steps)),
            )

    def fingertips(self, rec_id: str) -> np.ndarray:
        """Full-rate fingertips (5, n, 3) [m] of a recording at its hand scale (cached)."""
        with self.lock:
            rec = self.get(rec_id)
            return self.cache.get_or_make(
                ("fingertips", rec_id),
                lambda: self.kinematics(rec.hand_scale).fingertips(rec.joint_angles()),
            )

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
            for key in self.cache.keys():
                if isinstance(key, tuple) and key[1] == rec_id:
                    self.cache.pop(key)
            return rec
