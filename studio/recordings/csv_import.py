"""Import glove recordings from CSV and whitespace-separated text files.

One file is one recording: one row per sample, one column per glove channel, and a time
column unless the sensor map gives a sample rate. A header row is optional; the sensor map
addresses columns by header name or zero-based index. The delimiter is detected (see
:func:`detect_delimiter`); a decimal comma is accepted when the delimiter is not a comma.
Blank lines and lines starting with ``#`` are skipped. Messages name the file and its
1-based line number (as a text editor shows it), the column and the channel.

A folder of folders (``root/<label>/<file>``) is imported by :func:`import_csv_tree`: the
grasp label is the sub-folder's name and the demo index the file's position among the
sorted file names of that folder.
"""

from __future__ import annotations

import csv
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from studio.errors import FormatError, RecordingError, StudioError
from studio.gloves.library import load_glove_map, resolve_channel_columns, resolve_column
from studio.gloves.sensor_map import TIME_UNITS, SensorMap
from studio.recordings.from_glove import recording_from_raw
from studio.recordings.limits import current_limits
from studio.recordings.recording import Recording

CSV_SUFFIXES = (".csv", ".txt", ".tsv", ".dat")
DELIMITERS = {"tab": "\t", "semicolon": ";", "comma": ",", "whitespace": None}
"""Delimiter names and characters, in detection priority order (None: runs of whitespace)."""


def detect_delimiter(lines: list[str]) -> str:
    """The name of the delimiter of some content lines (a key of :data:`DELIMITERS`).

    The first of tab, semicolon, comma that occurs the same non-zero number of times in at
    least half of the lines wins (tab and semicolon before comma, so that a decimal comma in a
    tab- or semicolon-separated file is not taken for the delimiter); otherwise whitespace.
    A whitespace-separated file with decimal commas is read as comma-separated: pass
    ``delimiter="whitespace"`` for it.
    """
    for name, char in DELIMITERS.items():
        if char is None:
            break
        counts = Counter(line.count(char) for line in lines)
        count, times = counts.most_common(1)[0]
        if count > 0 and times * 2 >= len(lines):
            return name
    return "whitespace"


def _read_lines(path: Path) -> list[tuple[int, str]]:
    """(1-based line number, text) of every content line of ``path``.

    Raises:
        LimitError: the file is larger than the uncompressed-size limit or has more rows
            than the samples limit (:func:`~studio.recordings.limits.current_limits`).
        FormatError: unreadable, binary or empty.
    """
    limits = current_limits()
    try:
        limits.check_bytes(str(path), path.stat().st_size, "is")
        data = path.read_bytes()
    except OSError as exc:
        raise FormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if b"\x00" in data:
        raise FormatError(f"{path}: is a binary file, not CSV or text")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    lines = [
        (i, line)
        for i, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise FormatError(f"{path}: is empty (no data rows)")
    limits.check_samples(str(path), len(lines) - 1)  # the first may be a header
    return lines


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _check_widths(path: Path, rows: list[list[str]], line_numbers: np.ndarray) -> None:
    widths = np.fromiter((len(r) for r in rows), dtype=int, count=len(rows))
    expected = int(widths[0])
    bad = np.flatnonzero(widths != expected)
    if bad.size:
        k = int(bad[0])
        if k == len(rows) - 1 and widths[k] < expected:
            raise FormatError(
                f"{path}: last row (line {line_numbers[k]}) is truncated: "
                f"{widths[k]} of {expected} columns"
            )
        raise FormatError(
            f"{path}: line {line_numbers[k]} has {widths[k]} columns, expected {expected} "
            f"(as in line {line_numbers[0]})"
        )


def _to_float(path, cells: np.ndarray, columns, names, line_numbers, decimal_comma) -> np.ndarray:
    """Convert an (n, k) array of strings at once; errors name the line and column."""
    if decimal_comma:
        cells = np.char.replace(cells.astype(str), ",", ".")
    try:
        return cells.astype(str).astype(float)
    except ValueError:
        ok = np.vectorize(_is_number, otypes=[bool])(cells)
        r, c = np.argwhere(~ok)[0]
        raise FormatError(
            f"{path}: line {line_numbers[r]}, column {names[c]!r} (index {columns[c]}): "
            f"{str(cells[r, c])!r} is not a number"
        ) from None


def _read_table(path: Path, delimiter: str, has_header: bool | None):
    """(cells (n, width) object array of str, header or None, line numbers (n,), delimiter)."""
    numbered = _read_lines(path)
    line_numbers = np.array([n for n, _ in numbered])
    texts = [t for _, t in numbered]
    if delimiter == "auto":
        delimiter = detect_delimiter(texts[:50])
    elif delimiter not in DELIMITERS:
        raise FormatError(f"unknown delimiter {delimiter!r}; valid: auto, {', '.join(DELIMITERS)}")
    char = DELIMITERS[delimiter]
    if char is None:
        rows = [line.split() for line in texts]
    else:
        rows = [[cell.strip() for cell in row] for row in csv.reader(texts, delimiter=char)]
    if has_header is None:
        has_header = not all(_is_number(c) for c in rows[0])
    header = [c.strip('"') for c in rows[0]] if has_header else None
    _check_widths(path, rows, line_numbers)
    if has_header:
        rows, line_numbers = rows[1:], line_numbers[1:]
    if not rows:
        raise FormatError(f"{path}: has a header row but no data rows")
    return np.array(rows, dtype=object), header, line_numbers, delimiter


def read_csv_recording(
    path: str | Path,
    sensor_map: SensorMap | str | Path,
    label: str | None = "",
    subject: str | None = None,
    subject_column: str | int | None = None,
    demo_index: int = 0,
    delimiter: str = "auto",
    has_header: bool | None = None,
    sample_rate: float | None = None,
) -> Recording:
    """Read one CSV/text file into a Recording through ``recording_from_raw``.

    Args:
        path: the file.
        sensor_map: SensorMap, shipped map name or map JSON path.
        label: grasp label.
        subject: subject id; else the value of ``subject_column``; else ``"unknown"``.
        subject_column: header name or index of a column holding the subject id (constant).
        demo_index: index of this demonstration.
        delimiter: ``"auto"`` or a key of :data:`DELIMITERS`.
        has_header: True/False, or None to detect (a first row with a non-numeric cell).
        sample_rate: sample rate [Hz]; overrides the map's time column or rate (the stored
            map then says so).

    Raises:
        FormatError: unreadable, empty, truncated, ragged or non-numeric content.
        SensorMapError: the map names a column the file does not have.
        RecordingError: NaN/inf samples, or time not strictly increasing.
    """
    path = Path(path)
    sensor_map = load_glove_map(sensor_map)
    if sample_rate is not None:
        sensor_map = replace(sensor_map, time_column=None, sample_rate=float(sample_rate))
    cells, header, line_numbers, delimiter = _read_table(path, delimiter, has_header)
    width = cells.shape[1]
    columns = resolve_channel_columns(sensor_map, header, width, str(path))
    if sensor_map.time_column is not None:
        t_col = resolve_column(sensor_map.time_column, header, width, str(path), "time column")
        columns = np.r_[columns, t_col]
    names = [header[c] if header else str(c) for c in columns]
    values = _to_float(path, cells[:, columns], columns, names, line_numbers, delimiter != "comma")
    channel_names = list(sensor_map.sensor_names) + ["time"]
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        kind = "NaN" if np.isnan(values[r, c]) else "inf"
        raise RecordingError(
            f"{path}: line {line_numbers[r]}: {kind} in channel {channel_names[c]!r} "
            f"(column {names[c]!r})"
        )
    raw = values[:, : len(sensor_map.channels)]
    if sensor_map.time_column is not None:
        t = values[:, -1] * TIME_UNITS[sensor_map.time_unit]
        steps = np.flatnonzero(np.diff(t) <= 0)
        if steps.size:
            k = int(steps[0]) + 1
            raise RecordingError(
                f"{path}: line {line_numbers[k]}: time {float(values[k, -1])!r} is not after the "
                f"previous sample's {float(values[k - 1, -1])!r} (line {line_numbers[k - 1]})"
            )
    else:  # a SensorMap has either a time column or a sample rate
        t = np.arange(raw.shape[0]) / float(sensor_map.sample_rate or 0.0)
    if subject is None:
        subject = _subject_from_column(path, cells, header, width, subject_column, line_numbers)
    extra = {"import": {"format": "csv", "delimiter": delimiter, "has_header": header is not None}}
    return recording_from_raw(
        t,
        raw,
        sensor_map,
        label=label or "",
        subject=subject,
        demo_index=demo_index,
        source=str(path),
        extra=extra,
    )


def _subject_from_column(path, cells, header, width, column, line_numbers) -> str:
    if column is None:
        return "unknown"
    k = resolve_column(column, header, width, str(path), "subject column")
    values = [str(v) for v in cells[:, k]]
    changed = np.flatnonzero(np.array(values) != values[0])
    if changed.size:
        r = int(changed[0])
        raise FormatError(
            f"{path}: line {line_numbers[r]}: subject column changes from {values[0]!r} to "
            f"{values[r]!r}; one file must hold one subject's recording"
        )
    return str(values[0]) or "unknown"


def _data_files(folder: Path) -> list[Path]:
    return sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and not p.name.startswith(".") and p.suffix.lower() in CSV_SUFFIXES
    )


def import_csv_tree(
    root: str | Path,
    sensor_map: SensorMap | str | Path,
    label: str | None = None,
    errors: dict[str, str] | None = None,
    **options,
) -> list[Recording]:
    """One recording per data file of a folder of label folders (``root/<label>/<file>``).

    Args:
        root: the folder. Files directly inside it get the label ``label`` or, without one,
            the root folder's own name.
        sensor_map: SensorMap, shipped map name or map JSON path.
        label: a label for every file, overriding the folder names.
        errors: None to raise on the first bad file; a dict to record ``{file: message}`` for
            each bad file and import the others.
        **options: passed to :func:`read_csv_recording` (subject, subject_column,
            delimiter, has_header, sample_rate).

    Returns:
        Recordings sorted by label folder, then file name; ``demo_index`` counts the files
        of each label folder from 0.
    """
    root = Path(root)
    if not root.is_dir():
        raise FormatError(f"{root}: is not a folder")
    if "demo_index" in options:
        raise FormatError("demo_index cannot be given for a folder: it is each file's position")
    sensor_map = load_glove_map(sensor_map)
    subfolders = (p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    folders = [root, *sorted(subfolders)]
    recordings, n_files = [], 0
    for folder in folders:
        for i, f in enumerate(_data_files(folder)):
            n_files += 1
            try:
                recordings.append(
                    read_csv_recording(
                        f, sensor_map, label=label or folder.name, demo_index=i, **options
                    )
                )
            except StudioError as exc:
                if errors is None:
                    raise
                errors[str(f)] = str(exc)
    if not n_files:
        raise FormatError(
            f"{root}: no data files ({', '.join(CSV_SUFFIXES)}) in it or its label sub-folders"
        )
    return recordings


def import_csv(
    path: str | Path,
    sensor_map: SensorMap | str | Path,
    errors: dict[str, str] | None = None,
    **options,
) -> list[Recording]:
    """Import a CSV/text file (one recording) or a folder of label folders (one per file).

    ``errors`` (a dict) collects per-file errors of a folder, see :func:`import_csv_tree`;
    a single file raises.
    """
    path = Path(path)
    if path.is_dir():
        return import_csv_tree(path, sensor_map, errors=errors, **options)
    if not path.exists():
        raise FormatError(f"{path}: does not exist")
    return [read_csv_recording(path, sensor_map, **options)]
