"""Import MATLAB cell arrays of joint angles: a grid of trials, subjects x objects.

Layout (as in the West & Hogan reach-to-grasp data, ``../shared/data/cyberglove-reach-to-grasp``):
a data variable holds an R x C cell array, each cell an (n, k) float array, one row per
sample and one column per glove channel; a time variable (in the same or another .mat file)
holds the matching R x C cells of (n, 1) time stamps. Rows are subjects and columns objects
(grasp labels) unless ``rows="objects"``. Empty cells (missing trials) are skipped.

A cell may hold several trials one after another: wherever its time stamps jump *back*, a
new trial starts (the reach-to-grasp cells hold 4 trials each, time running ~4 s -> ~15 s
and back). With ``split_at_time_resets=True`` (default) each trial becomes its own
recording, ``demo_index`` counting the trials of one subject and label from 0; otherwise a
reset is an error. Time stamps are kept as they are (they need not start at 0).

The columns are described by a SensorMap with index-addressed channels: the shipped
``west_hogan_r2g`` map (the default), a map file, or one built from a plain column list by
:func:`sensor_map_from_columns`. A map may carry defaults for the layout in
``extra["cell_layout"]`` (``labels``, ``rows``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.io

from studio.errors import FormatError, RecordingError, StudioError, choices
from studio.gloves.library import (
    load_glove_map,
    resolve_channel_columns,
    sensor_map_from_columns,  # noqa: F401 (re-exported: part of this importer's API)
)
from studio.gloves.sensor_map import TIME_UNITS, SensorMap
from studio.recordings.from_glove import recording_from_raw
from studio.recordings.limits import ReadLimits, current_limits
from studio.recordings.mat_guard import check_mat
from studio.recordings.recording import Recording

ROW_KINDS = ("subjects", "objects")


def load_mat(path: str | Path, limits: ReadLimits | None = None) -> dict[str, Any]:
    """The variables of a MATLAB .mat file (v4-v7.2), without ``__header__`` and friends.

    The variable headers and compressed sizes are checked against ``limits`` (default:
    :func:`~studio.recordings.limits.current_limits`) before anything is loaded
    (:func:`studio.recordings.mat_guard.check_mat`).

    Raises:
        LimitError: the file would take more than the limits to load.
        FormatError: missing, unreadable, truncated or v7.3 (HDF5) file.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: does not exist or is not a file")
    check_mat(path, limits or current_limits())
    try:
        data = scipy.io.loadmat(str(path))
    except NotImplementedError:
        raise FormatError(
            f"{path}: MATLAB v7.3 (HDF5) files are not supported; re-save with save(..., '-v7')"
        ) from None
    except Exception as exc:  # scipy raises ValueError, MatReadError, TypeError, OSError...
        raise FormatError(f"{path}: not a readable MATLAB .mat file ({exc})") from None
    return {k: v for k, v in data.items() if not k.startswith("__")}


def _cell_variable(variables: dict[str, Any], name: str | None, path, what: str) -> np.ndarray:
    cells = {k: v for k, v in variables.items() if isinstance(v, np.ndarray) and v.dtype == object}
    if name is None:
        if len(cells) != 1:
            raise FormatError(
                f"{path}: give the {what} variable name; cell-array variables in the file: "
                f"{choices(sorted(cells)) or 'none'}"
            )
        name = next(iter(cells))
    if name not in cells:
        raise FormatError(
            f"{path}: no cell-array variable {name!r}; cell-array variables in the file: "
            f"{choices(sorted(cells)) or 'none'} (all variables: {choices(sorted(variables))})"
        )
    grid = cells[name]
    if grid.ndim != 2:
        raise FormatError(f"{path}: {name!r} is a {grid.ndim}-D cell array, expected 2-D")
    return grid


def _names(given, default, n: int, what: str, path) -> list[str]:
    names = list(given) if given is not None else list(default)
    if len(names) != n:
        raise FormatError(
            f"{path}: {len(names)} {what} name(s) {names} for {n} {what}s in the cell array"
        )
    return [str(x) for x in names]


def import_matlab_cells(
    data_file: str | Path,
    data_variable: str | None = None,
    time_file: str | Path | None = None,
    time_variable: str | None = None,
    sensor_map: SensorMap | str | Path | None = None,
    labels: Sequence[str] | None = None,
    subjects: Sequence[str] | None = None,
    rows: str | None = None,
    split_at_time_resets: bool = True,
    sample_rate: float | None = None,
    errors: dict[str, str] | None = None,
    limits: ReadLimits | None = None,
) -> list[Recording]:
    """Import every trial of a subjects x objects cell array of joint angles.

    Args:
        data_file: .mat file with the data cell array.
        data_variable: its variable name (None: the file's only cell-array variable).
        time_file: .mat file with the time-stamp cells [s, or the map's time unit]; None: the
            data file.
        time_variable: its variable name (None: the only cell-array variable of a separate
            time file). With neither a time file nor a time variable, the map's sample rate
            gives the time.
        sensor_map: map of the columns (SensorMap, shipped name or JSON path; default
            ``"west_hogan_r2g"``).
        labels: grasp label per object (default: the map's ``cell_layout.labels``, else
            ``"object1"``...).
        subjects: subject name per subject (default ``"S1"``...``"Sn"``).
        rows: ``"subjects"`` or ``"objects"``: what the rows of the cell array are (default:
            the map's ``cell_layout.rows``, else subjects).
        split_at_time_resets: a backward jump of the time stamps starts a new trial (True)
            or is an error (False).
        sample_rate: sample rate [Hz] for data without time stamps (default: the map's).
        errors: None to raise on the first bad cell; a dict to record ``{cell: message}``
            for each bad cell and import the others.
        limits: what each .mat file may take to load (default: ``current_limits()``).

    Returns:
        Recordings ordered by subject, label, trial.
    """
    sensor_map = load_glove_map(sensor_map or "west_hogan_r2g")
    rate = sample_rate or sensor_map.sample_rate
    layout = sensor_map.extra.get("cell_layout", {})
    rows = rows or layout.get("rows", "subjects")
    if rows not in ROW_KINDS:
        raise FormatError(f"unknown rows={rows!r}; valid: {choices(ROW_KINDS)}")
    grid = _cell_variable(load_mat(data_file, limits), data_variable, data_file, "data")
    times = _time_grid(data_file, time_file, time_variable, grid.shape, rate, limits)
    if rows == "objects":
        grid, times = grid.T, (None if times is None else times.T)
    n_subj, n_obj = grid.shape
    subjects = _names(subjects, [f"S{i + 1}" for i in range(n_subj)], n_subj, "subject", data_file)
    default_labels = layout.get("labels", [f"object{j + 1}" for j in range(n_obj)])
    labels = _names(labels, default_labels, n_obj, "object", data_file)
    if all(np.size(cell) == 0 for cell in grid.ravel()):
        raise FormatError(f"{data_file}: every cell of the cell array is empty")
    scale = TIME_UNITS[sensor_map.time_unit] if sensor_map.time_column is not None else 1.0
    out: list[Recording] = []
    for i, j in np.ndindex(grid.shape):
        where = f"{data_file}: cell (subject {subjects[i]!r}, object {labels[j]!r})"
        meta = {"source": str(data_file), "subject": subjects[i], "label": labels[j]}
        try:
            x = _numeric(where, grid[i, j])
            if x.size == 0:
                continue
            t = None if times is None else _numeric(where, times[i, j]).ravel() * scale
            out += _cell_recordings(
                where, x, t, rate, sensor_map, split_at_time_resets, meta, [i, j]
            )
        except StudioError as exc:
            if errors is None:
                raise
            errors[where] = str(exc)
    return out


def _time_grid(data_file, time_file, time_variable, shape, rate, limits) -> np.ndarray | None:
    """The time-stamp cells (same shape as the data cells), or None to use ``rate``."""
    if time_file is None and time_variable is None:
        if rate is None:
            raise FormatError(
                f"{data_file}: no time stamps: give time_file/time_variable, or a sensor map "
                "with a sample rate"
            )
        return None
    source = time_file if time_file is not None else data_file
    times = _cell_variable(load_mat(source, limits), time_variable, source, "time")
    if times.shape != shape:
        raise FormatError(f"{source}: time cells have shape {times.shape}, data cells {shape}")
    return times


def _numeric(where: str, cell) -> np.ndarray:
    try:
        return np.asarray(cell, dtype=float)
    except (TypeError, ValueError):
        raise FormatError(f"{where}: not a numeric array") from None


def _trials(where: str, x: np.ndarray, t: np.ndarray | None, split: bool) -> list[tuple]:
    """(start, stop) row ranges of the trials in one cell."""
    if x.ndim != 2:
        raise FormatError(f"{where}: expected an (n, k) array, got shape {x.shape}")
    if t is None:
        return [(0, x.shape[0])]
    if t.size != x.shape[0]:
        raise FormatError(f"{where}: {x.shape[0]} data rows but {t.size} time stamps")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise RecordingError(f"{where}: time stamp of row {bad[0] + 1} is not finite")
    dt = np.diff(t)
    stuck = np.flatnonzero(dt == 0) + 1
    if stuck.size:
        k = int(stuck[0])
        raise RecordingError(f"{where}: row {k + 1} repeats the time stamp {float(t[k])!r}")
    resets = np.flatnonzero(dt < 0) + 1
    if resets.size and not split:
        k = int(resets[0])
        raise RecordingError(
            f"{where}: time jumps back at row {k + 1} ({float(t[k - 1])!r} -> {float(t[k])!r}); "
            "pass split_at_time_resets=True to split the trials"
        )
    edges = np.r_[0, resets, x.shape[0]].tolist()
    return list(zip(edges[:-1], edges[1:], strict=True))


def _cell_recordings(where, x, t, rate, sensor_map, split, meta, cell) -> list[Recording]:
    """The recordings of one non-empty cell: (n, k) data ``x``, time stamps ``t`` or None."""
    trials = _trials(where, x, t, split)
    raw = x[:, resolve_channel_columns(sensor_map, None, x.shape[1], where)]
    bad = ~np.isfinite(raw)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise RecordingError(
            f"{where}: row {r + 1}: {raw[r, c]} in channel {sensor_map.channels[c].label!r}"
        )
    out = []
    for k, (a, b) in enumerate(trials):
        info = {"format": "matcells", "trial": k, "cell": cell, "first_row": int(a)}
        tt = t[a:b] if t is not None else np.arange(b - a) / rate
        rec = recording_from_raw(
            tt, raw[a:b], sensor_map, demo_index=k, extra={"import": info}, **meta
        )
        out.append(rec)
    return out
