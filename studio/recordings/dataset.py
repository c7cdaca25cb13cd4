"""Datasets: a folder of MCAP recordings (``sessions/NAME/*.mcap``), one recording per file."""

from __future__ import annotations

import re
import shutil
from collections import Counter, defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from studio.errors import FormatError, StudioError
from studio.recordings.limits import ReadLimits
from studio.recordings.mcap_io import read_recording, write_recording
from studio.recordings.recording import Recording
from studio.recordings.staging import FILES_DIR, commit_batch, new_staging, pending_names

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_name(text: str, default: str = "x") -> str:
    """A file-name-safe version of ``text`` (letters, digits, ``._-``; no leading dot), at
    most 80 characters; a shortened name keeps its extension (``.mcap``, ``.csv``...)."""
    name = _UNSAFE.sub("_", str(text)).strip("._")
    stem, dot, ext = name.rpartition(".")
    if len(name) > 80 and dot and 0 < len(ext) <= 10:
        return f"{stem[: 79 - len(ext)]}.{ext}"
    return name[:80] or default


def recording_file_name(rec: Recording) -> str:
    """``LABEL__SUBJECT__NN.mcap`` for a recording."""
    return (
        f"{safe_name(rec.label, 'unlabelled')}__{safe_name(rec.subject, 'unknown')}"
        f"__{rec.demo_index:02d}.mcap"
    )


@dataclass
class LoadReport:
    """What loading a folder found: recordings by id (file stem) and the files that failed."""

    recordings: dict[str, Recording] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)


def load_dataset(
    folder: str | Path, strict: bool = True, limits: ReadLimits | None = None
) -> LoadReport:
    """Load every ``*.mcap`` file of a folder (sorted by name).

    Args:
        folder: the dataset folder.
        strict: raise on the first bad file (else collect errors in the report).
        limits: what each file may decompress to and hold (default: ``current_limits()``).

    Files that a committed batch is still moving in (:mod:`studio.recordings.staging`)
    are left out until the whole batch is there.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FormatError(f"{folder}: not a dataset folder (expected a folder of .mcap files)")
    report = LoadReport()
    for path in visible_files(folder):
        try:
            report.recordings[path.stem] = read_recording(path, limits)
        except StudioError as exc:
            if strict:
                raise
            report.errors[str(path)] = str(exc)
    if not report.recordings and not report.errors:
        raise FormatError(f"{folder}: holds no .mcap recordings")
    return report


def visible_files(folder: str | Path) -> list[Path]:
    """The ``*.mcap`` files of a dataset folder, sorted, without those that a committed
    batch is still moving in (:func:`~studio.recordings.staging.pending_names`, read
    before and after the listing, so a batch shows whole or not at all)."""
    folder = Path(folder)
    hidden = pending_names(folder)
    paths = sorted(folder.glob("*.mcap"))
    hidden |= pending_names(folder)
    return [p for p in paths if p.name not in hidden]


def save_recordings(
    folder: str | Path, recordings: Iterable[Recording], overwrite: bool = False, progress=None
) -> list[Path]:
    """Write recordings into a dataset folder, all of them or none (one batch, see
    :mod:`studio.recordings.staging`: staged in a hidden folder, then committed).

    A name already taken (by an existing file, or earlier in this call) gets a ``-2``,
    ``-3``... suffix unless ``overwrite`` is set; nothing stored is lost.

    Args:
        progress: called with 1 after each file is staged.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    recordings = list(recordings)
    taken = set() if overwrite else {p.name for p in folder.glob("*.mcap")}
    names = unique_file_names(recordings, taken)
    staging = new_staging(folder)
    try:
        for rec, name in zip(recordings, names, strict=True):
            write_recording(staging / FILES_DIR / name, rec)
            if progress is not None:
                progress(1)
        return commit_batch(staging, folder, names)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def unique_file_names(recordings: Iterable[Recording], taken: set[str]) -> list[str]:
    """A file name per recording, none in ``taken`` nor repeated (``-2``, ``-3``... suffixes);
    the names are added to ``taken``."""
    names = []
    for rec in recordings:
        name = recording_file_name(rec)
        stem, k = name[: -len(".mcap")], 1
        while name in taken:
            k += 1
            name = f"{stem}-{k}.mcap"
        taken.add(name)
        names.append(name)
    return names


def summarize(recordings: dict[str, Recording]) -> dict:
    """Counts per label and subject, durations, sample rates and channels (JSON-able)."""
    recs = list(recordings.values())
    by_label: dict[str, list[Recording]] = defaultdict(list)
    for r in recs:
        by_label[r.label].append(r)
    labels = {}
    for label in sorted(by_label):
        rs = by_label[label]
        dur = np.array([r.duration for r in rs])
        labels[label] = {
            "recordings": len(rs),
            "subjects": dict(sorted(Counter(r.subject for r in rs).items())),
            "duration_s": {
                "min": float(dur.min()),
                "mean": float(dur.mean()),
                "max": float(dur.max()),
            },
        }
    rates = np.array([r.sample_rate for r in recs]) if recs else np.zeros(0)
    sensors = sorted({s for r in recs for s in (r.sensor_names or ())})
    return {
        "recordings": len(recs),
        "labels": labels,
        "subjects": dict(sorted(Counter(r.subject for r in recs).items())),
        "gloves": dict(sorted(Counter(r.glove or "unknown" for r in recs).items())),
        "sample_rate_hz": sorted({round(float(x), 3) for x in rates}),
        "samples": int(sum(r.n_samples for r in recs)),
        "joint_channels": list(recs[0].joint_names) if recs else [],
        "raw_channels": sensors,
    }
