"""Duplicate recordings: the same motion stored twice, whatever its name or metadata says.

Two recordings are duplicates when their :attr:`~studio.recordings.recording.Recording.content_hash`
is equal: same sample times (relative to the first sample), joint names and joint angles.
Label, subject, demonstration index, file name and source are left out, so a renamed or
relabelled copy is a duplicate too.

Imports and uploads refuse a recording whose content is already in the dataset (or earlier
in the same batch) unless duplicates are allowed; an evaluation refuses a split that has the
same content in its training and its test set (:func:`studio.recognition.splits.check_disjoint`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from studio.errors import StudioError
from studio.recordings.recording import Recording


class DuplicateError(StudioError, ValueError):
    """A recording repeats the content of another one where that is not allowed."""


@dataclass(frozen=True)
class Duplicate:
    """A new recording whose content is already there.

    Attributes:
        index: position of the new recording in its batch.
        recording: the new recording.
        existing: name of the recording that already holds the content: its id (file
            stem) in the dataset, or, for a repeat within the batch, the earlier recording's
            batch name (see :func:`find_duplicates`).
        in_batch: True when ``existing`` is an earlier recording of the same batch.
    """

    index: int
    recording: Recording
    existing: str
    in_batch: bool = False


def describe(rec: Recording, name: str | None = None) -> str:
    """A recording for a message: ``NAME (label/subject/#demo_index, from SOURCE)``."""
    text = f"{rec.label or 'unlabelled'}/{rec.subject or 'unknown'}/#{rec.demo_index}"
    if not name:
        return f"{text} (from {rec.source})" if rec.source else text
    if rec.source and rec.source != name:
        text += f", from {rec.source}"
    return f"{name} ({text})"


def existing_recordings(folder: str | Path) -> dict[str, Recording]:
    """The readable recordings of a dataset folder by id; ``{}`` when it has none (or does
    not exist). Unreadable files are left out (they hold no comparable content)."""
    from studio.recordings.dataset import load_dataset  # MCAP reading only when needed

    folder = Path(folder)
    if not folder.is_dir() or not any(folder.glob("*.mcap")):
        return {}
    return load_dataset(folder, strict=False).recordings


def index_by_hash(recordings: Mapping[str, Recording]) -> dict[str, str]:
    """``{content hash: name}`` of a set of recordings; the first name wins for a repeat."""
    index: dict[str, str] = {}
    for name, rec in recordings.items():
        index.setdefault(rec.content_hash, name)
    return index


def find_duplicates(
    new: Sequence[Recording],
    existing: Mapping[str, Recording],
    batch_names: Sequence[str] | None = None,
) -> list[Duplicate]:
    """The recordings of ``new`` whose content is in ``existing`` or earlier in ``new``.

    Args:
        new: the recordings about to be added, in order.
        existing: the dataset's recordings by name (id / file stem).
        batch_names: a name for each recording of ``new`` (used for a repeat within the
            batch); default: :func:`describe` of the earlier recording.

    Returns:
        One :class:`Duplicate` per repeated recording, in batch order; the first of a
        repeated group within the batch is not in the list (it is new).
    """
    index = index_by_hash(existing)
    seen: dict[str, int] = {}
    out: list[Duplicate] = []
    for i, rec in enumerate(new):
        h = rec.content_hash
        if h in index:
            out.append(Duplicate(i, rec, index[h]))
        elif h in seen:
            j = seen[h]
            name = batch_names[j] if batch_names is not None else describe(new[j])
            out.append(Duplicate(i, rec, name, in_batch=True))
        else:
            seen[h] = i
    return out


def split_new(
    new: Sequence[Recording],
    existing: Mapping[str, Recording],
    batch_names: Sequence[str] | None = None,
) -> tuple[list[Recording], list[Duplicate]]:
    """``(the recordings to add, the duplicates left out)`` of a batch (see
    :func:`find_duplicates`)."""
    dups = find_duplicates(new, existing, batch_names)
    skip = {d.index for d in dups}
    return [r for i, r in enumerate(new) if i not in skip], dups


def duplicate_message(
    dup: Duplicate,
    name: str | None = None,
    hint: str = "use --allow-duplicates to keep both",
    batch: str = "this import",
) -> str:
    """``"NAME (label/subject/#i, from SOURCE) has the same content as EXISTING already in
    the dataset (HINT)"``; ``name`` names the new recording (e.g. its file name)."""
    where = f"earlier in {batch}" if dup.in_batch else "already in the dataset"
    tail = f" ({hint})" if hint else ""
    return f"{describe(dup.recording, name)} has the same content as {dup.existing} {where}{tail}"


def duplicate_groups(recordings: Iterable[Recording]) -> list[list[int]]:
    """Indices of the recordings sharing a content hash, groups of 2 or more, in order."""
    groups: dict[str, list[int]] = {}
    for i, rec in enumerate(recordings):
        groups.setdefault(rec.content_hash, []).append(i)
    return [g for g in groups.values() if len(g) > 1]
