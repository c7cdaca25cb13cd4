"""Put a dataset's recordings right: relabel, rename, delete into a trash and restore.

Every change keeps what is stored whole, also across a crash:

- **relabel / rename** (:func:`rewrite_recording`): the recording is written under its
  (new) name in a staging folder and committed as a batch of one
  (:func:`~studio.recordings.staging.commit_batch`, the old name in ``remove``): a reader
  or a restart sees the old file or the new one, never both, neither or part of one. A
  rename alone keeps the file's bytes (a hard link or copy, not a rewrite).
- **delete** (:func:`trash_recording`): the file is moved, byte for byte, into
  ``.trash/TOKEN/`` inside the dataset folder (hidden: ``*.mcap`` globs of the dataset
  skip it) beside a note of its name and label; :func:`restore_recording` moves it back
  under its name. The trash keeps the last :data:`MAX_TRASH` deletions.

Names are checked as whole strings (:func:`check_recording_id`, :func:`check_label`,
:func:`check_token`) before anything is touched.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from studio.atomic import atomic_write_text
from studio.errors import NotFoundError, ParameterError, StudioError
from studio.recordings.mcap_io import write_recording
from studio.recordings.recording import Recording
from studio.recordings.staging import FILES_DIR, commit_batch, fsync_dir, new_staging

TRASH_DIR = ".trash"
"""Sub-folder of a dataset folder holding deleted recordings until they are purged."""
MAX_TRASH = 50
"""Deletions the trash keeps (the oldest beyond are removed for good)."""
NOTE = "deleted.json"
MAX_LABEL = 80
"""Longest label or subject [characters], as the upload form allows."""
_ID_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,79}")
_TOKEN_RE = re.compile(r"[0-9a-f]{32}")
_CONTROL_RE = re.compile(r"[\x00-\x1f\x7f]")


class RecordingConflictError(StudioError):
    """A change that the dataset as it is now cannot take (HTTP 409): a name already
    taken, a recording whose content the dataset holds already."""


class DatasetWriteError(StudioError):
    """The dataset folder cannot be changed (not writable, disk full; HTTP 409)."""


class UnknownUndoError(NotFoundError):
    """An undo token the trash does not hold (HTTP 404)."""

    def __init__(self, token: str) -> None:
        self.kind, self.key, self.valid = "undo token", token, []
        StudioError.__init__(
            self,
            f"nothing to undo for token {token[:40]!r}: that deletion was undone already, or "
            f"is older than the last {MAX_TRASH} deletions the trash keeps",
        )


def check_recording_id(text: str, field: str = "id") -> str:
    """``text`` when it is a usable recording id (a file stem), else ParameterError."""
    if not isinstance(text, str) or not _ID_RE.fullmatch(text):
        raise ParameterError(
            f"{field} {str(text)[:80]!r} is not a recording name: 1-80 letters, digits, "
            "'.', '_' or '-', starting with a letter or digit"
        )
    return text


def check_label(text: str, field: str = "label") -> str:
    """A label or subject stripped of surrounding spaces; ParameterError when empty, longer
    than :data:`MAX_LABEL` or holding control characters (a line break, a tab)."""
    value = str(text).strip()
    if not value:
        raise ParameterError(f"{field} is empty: give the grasp (or subject) a name")
    if len(value) > MAX_LABEL:
        raise ParameterError(f"{field} has {len(value)} characters; at most {MAX_LABEL}")
    if _CONTROL_RE.search(value):
        raise ParameterError(f"{field} {value[:40]!r} holds a control character (line break, tab)")
    return value


def check_token(text: str) -> str:
    """``text`` when it has the form of an undo token (32 hex digits), else ParameterError."""
    if not isinstance(text, str) or not _TOKEN_RE.fullmatch(text):
        raise ParameterError(
            f"{str(text)[:40]!r} is not an undo token (32 lower-case hex digits, as a "
            "delete answers)"
        )
    return text


def rewrite_recording(folder: Path, old_id: str, new_id: str, rec: Recording | None) -> Path:
    """Replace ``folder/old_id.mcap`` by ``folder/new_id.mcap`` holding ``rec`` (None: the
    old file's bytes), as one committed batch; on any failure the old file stays as it was.
    The caller checks that ``new_id`` is free."""
    folder = Path(folder)
    old, new = folder / f"{old_id}.mcap", f"{new_id}.mcap"
    staging = new_staging(folder)
    try:
        target = staging / FILES_DIR / new
        if rec is not None:
            write_recording(target, rec)
        else:
            _copy_bytes(old, target)
        remove = [old.name] if new != old.name else []
        (path,) = commit_batch(staging, folder, [new], remove=remove)
        return path
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _copy_bytes(src: Path, dst: Path) -> None:
    """``dst`` with the bytes of ``src``: a hard link (same file system), else a copy."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)


@dataclass(frozen=True)
class TrashEntry:
    """One deletion the trash holds: its undo token, the recording's id and label, when."""

    token: str
    rec_id: str
    label: str
    deleted_at: str

    def path(self, folder: Path) -> Path:
        return Path(folder) / TRASH_DIR / self.token / f"{self.rec_id}.mcap"


def trash_recording(folder: Path, rec_id: str, label: str) -> TrashEntry:
    """Move ``folder/rec_id.mcap`` into the trash (one rename: the bytes are kept as they
    are) and keep the last :data:`MAX_TRASH` deletions; the entry holds its undo token."""
    folder = Path(folder)
    entry = TrashEntry(
        secrets.token_hex(16), rec_id, label, datetime.now(UTC).isoformat(timespec="seconds")
    )
    place = folder / TRASH_DIR / entry.token
    place.mkdir(parents=True)
    try:
        note = {"id": rec_id, "label": label, "deleted_at": entry.deleted_at}
        atomic_write_text(place / NOTE, json.dumps(note))
        os.replace(folder / f"{rec_id}.mcap", entry.path(folder))
    except BaseException:
        shutil.rmtree(place, ignore_errors=True)
        raise
    try:
        fsync_dir(folder)
        _purge(folder / TRASH_DIR)
    except OSError:  # the file is in the trash already: the delete is done, tidying is not
        pass
    return entry


def trash_entry(folder: Path, token: str) -> TrashEntry:
    """The deletion ``token`` names (UnknownUndoError when the trash does not hold it)."""
    place = Path(folder) / TRASH_DIR / check_token(token)
    try:
        note = json.loads((place / NOTE).read_text("utf-8"))
        rec_id = check_recording_id(note["id"])
        entry = TrashEntry(token, rec_id, str(note.get("label", "")), str(note["deleted_at"]))
    except (OSError, ValueError, KeyError, TypeError, StudioError):
        raise UnknownUndoError(token) from None
    if not entry.path(folder).is_file():
        raise UnknownUndoError(token)
    return entry


def restore_recording(folder: Path, entry: TrashEntry) -> Path:
    """Move a deleted recording back to ``folder/ID.mcap`` (byte for byte) and forget its
    trash entry. The caller checks that the id is free."""
    folder = Path(folder)
    dest = folder / f"{entry.rec_id}.mcap"
    os.replace(entry.path(folder), dest)
    try:
        fsync_dir(folder)
    except OSError:  # the file is back already: the restore is done
        pass
    shutil.rmtree(folder / TRASH_DIR / entry.token, ignore_errors=True)
    return dest


def _purge(trash: Path) -> None:
    """Remove the oldest deletions beyond :data:`MAX_TRASH`."""
    places = [p for p in trash.iterdir() if p.is_dir() and _TOKEN_RE.fullmatch(p.name)]
    places.sort(key=lambda p: p.stat().st_mtime_ns)
    for old in places[: max(0, len(places) - MAX_TRASH)]:
        shutil.rmtree(old, ignore_errors=True)
