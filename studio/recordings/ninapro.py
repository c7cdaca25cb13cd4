"""Import NinaPro .mat files (DB1-DB3 layout): one recording per movement repetition.

A NinaPro file (``scipy.io.loadmat``) holds, row by row at a fixed rate (DB1: 100 Hz):
``glove`` (n, 22) raw CyberGlove II readings, ``restimulus`` (n, 1) the movement label after
relabelling (0 = rest) and ``rerepetition`` (n, 1) its repetition number, plus ``subject``
and ``exercise``. One repetition is one contiguous run of rows where ``restimulus == k > 0``
and ``rerepetition == r``; rest rows are dropped.

The 22 glove channels are addressed by zero-based index through a sensor map. Their order is
not settled (see the shipped ``ninapro_cyberglove2`` map's description): treat the map as
configuration and check it. Raw values are uncalibrated 0-255 counts; the nominal gains give
rough angles only, calibrate per subject for usable ones.

Time is the file's sample index divided by the sample rate, so recordings keep their place
in the session (``t`` does not start at 0). The glove was upsampled, so rows repeat; that
is kept as recorded.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from studio.errors import FormatError, RecordingError
from studio.gloves.library import load_glove_map, resolve_channel_columns
from studio.gloves.sensor_map import SensorMap
from studio.recordings.from_glove import recording_from_raw
from studio.recordings.limits import ReadLimits
from studio.recordings.matlab_cells import load_mat
from studio.recordings.recording import Recording

DEFAULT_SAMPLE_RATE = 100.0
"""Sample rate [Hz] of NinaPro DB1 (and the rate DB2/DB3 are distributed at)."""

REQUIRED_VARIABLES = ("glove", "restimulus", "rerepetition")


def repetition_runs(stimulus: np.ndarray, repetition: np.ndarray) -> np.ndarray:
    """The contiguous runs of constant (stimulus > 0, repetition), vectorised.

    Args:
        stimulus: movement label per sample, shape (n,), int; 0 = rest.
        repetition: repetition number per sample, shape (n,), int.

    Returns:
        int array, shape (n_runs, 4): start row, stop row (exclusive), stimulus, repetition,
        in file order.
    """
    n = stimulus.size
    change = np.flatnonzero((np.diff(stimulus) != 0) | (np.diff(repetition) != 0)) + 1
    starts = np.r_[0, change]
    stops = np.r_[change, n]
    keep = stimulus[starts] > 0
    starts, stops = starts[keep], stops[keep]
    return np.column_stack([starts, stops, stimulus[starts], repetition[starts]]).astype(int)


def _numeric(data: dict, name: str, path: Path) -> np.ndarray:
    """Variable ``name`` as a float array; FormatError naming it when it is not numeric
    (a string, a cell or struct array, complex values)."""
    arr = np.asarray(data[name])
    if arr.dtype.kind not in "biuf":
        raise FormatError(
            f"{path}: {name!r} must be a numeric array, got {_kind(arr)} of shape {arr.shape}"
        )
    return arr.astype(float)


def _kind(arr: np.ndarray) -> str:
    """What a MATLAB variable is, in MATLAB's words."""
    return {"U": "a string", "S": "a string", "O": "a cell or struct array", "c": "complex"}.get(
        arr.dtype.kind, f"dtype {arr.dtype}"
    )


def _column(data: dict, name: str, n: int, path: Path) -> np.ndarray:
    arr = _numeric(data, name, path)
    if arr.size != n:
        raise FormatError(f"{path}: {name!r} has {arr.size} values but 'glove' has {n} rows")
    values = arr.ravel().astype(float)
    if not np.isfinite(values).all() or (values != np.round(values)).any() or (values < 0).any():
        raise FormatError(f"{path}: {name!r} must hold non-negative integers")
    return values.astype(int)


def _scalar_name(data: dict, name: str) -> str | None:
    value = np.asarray(data.get(name, [])).ravel()
    if value.size != 1:
        return None
    item = value[0]
    return str(int(item)) if np.issubdtype(value.dtype, np.number) else str(item)


def import_ninapro(
    path: str | Path,
    sensor_map: SensorMap | str | Path | None = None,
    labels: Sequence[str] | None = None,
    sample_rate: float | None = None,
    subject: str | None = None,
    min_samples: int = 2,
    limits: ReadLimits | None = None,
) -> list[Recording]:
    """One recording per repetition of each movement in a NinaPro .mat file.

    Args:
        path: the .mat file.
        sensor_map: map of the 22 index-addressed glove channels (SensorMap, shipped name or
            JSON path; default ``"ninapro_cyberglove2"``).
        labels: name per movement, ``labels[k - 1]`` for movement k; must cover every
            movement in the file. None: the movement number as a string (``"1"``...).
        sample_rate: sample rate [Hz]; default: the map's sample rate, else 100 Hz.
        subject: subject id; default ``"S<n>"`` from the file's ``subject`` variable, else
            ``"unknown"``.
        min_samples: runs shorter than this are skipped with a warning.
        limits: what the file may take to load (default: ``current_limits()``), checked from
            its variable headers before it is loaded.

    Returns:
        Recordings in file order; ``demo_index`` counts the repetitions of each label from 0,
        ``extra["import"]`` keeps movement, repetition, exercise and first row.

    Raises:
        FormatError: unreadable file, missing variables, inconsistent lengths, labels that
            do not cover the movements.
        SensorMapError: the map addresses a channel the glove array does not have.
    """
    path = Path(path)
    sensor_map = load_glove_map(sensor_map or "ninapro_cyberglove2")
    rate = float(sample_rate or sensor_map.sample_rate or DEFAULT_SAMPLE_RATE)
    if not (np.isfinite(rate) and rate > 0):
        raise FormatError(f"sample_rate must be > 0 Hz, got {sample_rate}")
    data = load_mat(path, limits)
    missing = [v for v in REQUIRED_VARIABLES if v not in data]
    if missing:
        raise FormatError(
            f"{path}: not a NinaPro file: missing variable(s) {missing}; "
            f"variables in the file: {', '.join(sorted(data)) or 'none'}"
        )
    glove = _numeric(data, "glove", path)
    if glove.ndim != 2 or glove.shape[0] == 0 or glove.shape[1] == 0:
        raise FormatError(f"{path}: 'glove' must be an (n, channels) array, got {glove.shape}")
    bad = np.argwhere(~np.isfinite(glove))
    if bad.size:
        r, c = bad[0]
        raise RecordingError(
            f"{path}: 'glove' row {r + 1}, channel {c}: {glove[r, c]} is not a finite number "
            f"({len(bad)} such value(s))"
        )
    n = glove.shape[0]
    stimulus = _column(data, "restimulus", n, path)
    repetition = _column(data, "rerepetition", n, path)
    runs = repetition_runs(stimulus, repetition)
    if runs.size == 0:
        raise FormatError(f"{path}: no movement rows (restimulus is 0 everywhere)")
    movements = np.unique(runs[:, 2])
    if labels is not None and len(labels) < movements.max():
        raise FormatError(
            f"{path}: {len(labels)} label name(s) given but the file has movements "
            f"{movements.tolist()}; give one name per movement 1..{movements.max()}"
        )
    columns = resolve_channel_columns(sensor_map, None, glove.shape[1], f"{path}: 'glove'")
    raw_all = glove[:, columns]
    subject = subject or (f"S{s}" if (s := _scalar_name(data, "subject")) else "unknown")
    exercise = _scalar_name(data, "exercise")
    short = runs[:, 1] - runs[:, 0] < min_samples
    if short.any():
        warnings.warn(
            f"{path}: skipped {int(short.sum())} repetition(s) shorter than {min_samples} samples",
            stacklevel=2,
        )
    out: list[Recording] = []
    seen: dict[str, int] = {}
    for start, stop, k, r in runs[~short].tolist():
        label = str(labels[k - 1]) if labels is not None else str(k)
        out.append(
            recording_from_raw(
                np.arange(start, stop) / rate,
                raw_all[start:stop],
                sensor_map,
                label=label,
                subject=subject,
                demo_index=seen.get(label, 0),
                source=str(path),
                extra={
                    "import": {
                        "format": "ninapro",
                        "movement": k,
                        "repetition": r,
                        "exercise": exercise,
                        "first_row": start,
                        "sample_rate": rate,
                    }
                },
            )
        )
        seen[label] = seen.get(label, 0) + 1
    return out
