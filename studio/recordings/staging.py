"""All-or-nothing batches of recording files, and clean-up after a crash.

A batch (the recordings of one upload or one import) is written into a hidden staging
folder inside the dataset folder (``.upload-XXXX/``, same file system, so renames are
atomic) and made visible in three steps:

1. every file is written in the staging folder (``<staging>/out/NAME.mcap``);
2. **the commit point**: the manifest ``<staging>/COMMIT.json`` (``{"files": [NAME...],
   "dir": "out", "remove": [OLD...]}``) is written by one atomic rename;
3. each file is renamed into the dataset folder, each file of ``remove`` (the old name of a
   renamed recording) is deleted, then the staging folder is removed.

A crash before step 2 leaves a staging folder without a manifest: :func:`clean_leftovers`
removes it (nothing of the batch appears). A crash during step 3 leaves a manifest:
:func:`clean_leftovers` moves the files still staged into the dataset (all of the batch
appears, and the files it replaces are gone). While step 3 runs,
:func:`load_dataset <studio.recordings.dataset.load_dataset>` hides every file a manifest
lists (:func:`pending_names`), so no reader sees part of a batch.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TypeGuard

from studio.atomic import atomic_write_text
from studio.errors import FormatError

STAGING_PREFIX = ".upload-"
"""Name prefix of staging folders (hidden: ``*.mcap`` globs of the dataset skip them)."""
MANIFEST = "COMMIT.json"
FILES_DIR = "out"
"""Sub-folder of a staging folder holding the batch's files."""


def new_staging(folder: str | Path) -> Path:
    """A new, empty staging folder ``folder/.upload-XXXX`` (with its ``out/``)."""
    path = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=folder))
    (path / FILES_DIR).mkdir()
    return path


def commit_batch(
    staging: Path, folder: Path, names: Sequence[str], remove: Sequence[str] = ()
) -> list[Path]:
    """Move the files ``staging/out/NAME`` into ``folder`` as one batch.

    Writes the manifest (the commit point), renames each file into ``folder`` (replacing a
    file of the same name), deletes the files ``remove`` of ``folder`` (plain names not in
    ``names``: what a rename leaves), then removes the manifest. If a rename fails, the
    files already moved are moved back and the error is raised: nothing of the batch stays.

    Returns:
        The files in ``folder``, in the order of ``names``.
    """
    staging, folder = Path(staging), Path(folder)
    names, remove = list(names), list(remove)
    if any(r in names or not _plain(r) for r in remove):
        raise ValueError(f"remove must list other plain file names than the batch's: {remove}")
    manifest = staging / MANIFEST
    atomic_write_text(manifest, json.dumps({"files": names, "dir": FILES_DIR, "remove": remove}))
    fsync_dir(staging)  # the commit point is on disk before anything moves
    moved: list[str] = []
    try:
        for name in names:
            os.replace(staging / FILES_DIR / name, folder / name)
            moved.append(name)
    except BaseException:
        for name in reversed(moved):  # back to staging: the manifest still rolls forward
            os.replace(folder / name, staging / FILES_DIR / name)
        manifest.unlink()
        raise
    for name in remove:  # past the commit point: a crash here is rolled forward
        (folder / name).unlink(missing_ok=True)
    fsync_dir(folder)  # the renames are on disk before the manifest goes
    manifest.unlink()
    return [folder / n for n in names]


def _plain(name: str) -> bool:
    """A plain, visible file name (no folder part, no leading dot)."""
    return bool(name) and name == Path(name).name and not name.startswith(".")


def fsync_dir(folder: Path) -> None:
    """Flush a folder's entries (renames, new files) to disk: a power cut keeps them."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _manifest(staging: Path) -> dict | None:
    """The manifest of a staging folder, or None when it has none (or an unreadable one:
    its atomic write never completed, so the batch was not committed)."""
    try:
        doc = json.loads((staging / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict):
        return None
    files, remove = doc.get("files"), doc.get("remove", [])
    if not (_plain_names(files) and _plain_names(remove)):
        return None  # only plain file names: a manifest never touches files elsewhere
    if set(files) & set(remove):
        return None
    return {**doc, "remove": remove}


def _plain_names(names: object) -> TypeGuard[list[str]]:
    """Whether ``names`` is a list of plain file names."""
    return isinstance(names, list) and all(isinstance(f, str) and _plain(f) for f in names)


def pending_names(folder: str | Path) -> set[str]:
    """File names that committed batches are still moving into ``folder`` (hide them)."""
    out: set[str] = set()
    for staging in Path(folder).glob(STAGING_PREFIX + "*"):
        doc = _manifest(staging) if staging.is_dir() else None
        if doc is not None:
            out.update(doc["files"])
    return out


def clean_leftovers(folder: str | Path) -> list[str]:
    """Finish or undo what a crash left in ``folder``; call it at start-up, before loading.

    - a staging folder (``.upload-*``) whose batch was committed: its remaining files are
      moved into ``folder`` (the whole batch appears) and the files it replaces
      (``remove``) are deleted, then the folder is removed;
    - any other staging folder: removed (nothing of its batch appears);
    - hidden temporary files of an interrupted atomic write (``.*.tmp``): removed.

    Only ``folder`` itself is looked at (not sub-folders); nothing else is touched. Never
    call it while another process may be writing into ``folder``.

    Returns:
        One line per thing done, e.g. ``"removed staging folder .upload-ab12 (not
        committed)"``, for the log.

    Raises:
        FormatError: ``folder`` is not a folder.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FormatError(f"{folder}: not a folder")
    done: list[str] = []
    for staging in sorted(folder.glob(STAGING_PREFIX + "*")):
        if not staging.is_dir() or staging.is_symlink():
            continue
        doc = _manifest(staging)
        if doc is not None:
            moved = _roll_forward(staging, folder, doc["files"], doc["remove"])
            done.append(f"completed batch {staging.name}: moved {moved} file(s) into {folder}")
        else:
            done.append(f"removed staging folder {staging.name} (batch not committed)")
        shutil.rmtree(staging, ignore_errors=True)
    for tmp in sorted(folder.glob(".*.tmp")):
        if tmp.is_file() and not tmp.is_symlink():
            tmp.unlink(missing_ok=True)
            done.append(f"removed temporary file {tmp.name}")
    return done


def _roll_forward(staging: Path, folder: Path, names: list[str], remove: list[str]) -> int:
    """Move the batch files still in ``staging`` into ``folder`` and delete the files it
    replaces (``remove``, only once every file of the batch is in); how many were moved."""
    moved = 0
    for name in names:
        src = staging / FILES_DIR / name
        if src.is_file():
            os.replace(src, folder / name)
            moved += 1
    if all((folder / name).is_file() for name in names):
        for name in remove:
            (folder / name).unlink(missing_ok=True)
    return moved
