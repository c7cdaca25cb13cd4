"""The shipped glove maps, and resolving a map's columns against a file's columns.

Shipped maps live as package data in ``studio/gloves/maps/*.json`` and are read through
:mod:`importlib.resources`, so they load from an installed wheel or zip as well as from a
source tree:

- ``cyberglove18``: CyberGlove, 18 sensors, nominal calibration for 0-255 counts.
- ``cyberglove22``: CyberGlove II, 22 sensors, nominal calibration for 0-255 counts.
- ``ninapro_cyberglove2``: NinaPro DB1-DB3 ``glove`` arrays (22 index-addressed channels,
  100 Hz); the channel order is a documented best guess that must be checked.
- ``west_hogan_r2g``: the 23 joint-angle columns [rad] of the West & Hogan reach-to-grasp
  MATLAB cell arrays.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from studio.errors import SensorMapError, choices
from studio.gloves.sensor_map import Channel, SensorMap

_MAPS_PACKAGE = "studio.gloves"
_MAPS_FOLDER = "maps"


def _maps_dir():
    return resources.files(_MAPS_PACKAGE).joinpath(_MAPS_FOLDER)


def shipped_glove_maps() -> list[str]:
    """Names of the glove maps shipped with the studio, sorted."""
    return sorted(
        entry.name[: -len(".json")]
        for entry in _maps_dir().iterdir()
        if entry.is_file() and entry.name.endswith(".json")
    )


def load_shipped_glove_map(name: str) -> SensorMap:
    """A shipped sensor map by name only: never a path (for requests from a client, which
    must not make the server read its files).

    Raises:
        SensorMapError: not a shipped name (the message lists them).
    """
    shipped = shipped_glove_maps()
    if not isinstance(name, str) or name not in shipped:
        raise SensorMapError(
            f"unknown sensor map {str(name)[:80]!r}; shipped maps: {choices(shipped)} "
            "(or upload the map's JSON as map_file)"
        )
    return load_glove_map(name)


def load_glove_map(name_or_path: str | Path | SensorMap) -> SensorMap:
    """A sensor map by shipped name or from a JSON file.

    Args:
        name_or_path: a shipped name (see :func:`shipped_glove_maps`), a path to a sensor
            map JSON file, or a SensorMap (returned unchanged).

    Returns:
        The validated SensorMap.

    Raises:
        SensorMapError: unknown name (the message lists the shipped names), missing file or
            invalid JSON/map.
    """
    if isinstance(name_or_path, SensorMap):
        return name_or_path
    shipped = shipped_glove_maps()
    text = str(name_or_path)
    if not isinstance(name_or_path, Path) and text in shipped:
        doc_text = _maps_dir().joinpath(f"{text}.json").read_text(encoding="utf-8")
        try:
            doc = json.loads(doc_text)
        except json.JSONDecodeError as exc:  # a packaging bug, not a user error
            raise SensorMapError(f"shipped glove map {text!r} is not valid JSON: {exc}") from None
        return SensorMap.from_dict(doc, name=text)
    path = Path(name_or_path)
    if path.suffix.lower() == ".json" or path.exists():
        return SensorMap.from_file(path)
    raise SensorMapError(
        f"unknown glove map {text!r}: not a shipped map and not a JSON file; "
        f"shipped maps: {choices(shipped)}"
    )


def _column_list(header: Sequence[str] | None, n_columns: int) -> str:
    if header is None:
        return f"the file has no header row and {n_columns} columns (indices 0..{n_columns - 1})"
    return f"columns in the file: {choices(header)} (or zero-based indices 0..{n_columns - 1})"


def resolve_column(
    spec: str | int,
    header: Sequence[str] | None,
    n_columns: int,
    source: str,
    what: str,
) -> int:
    """The zero-based index of one column addressed by header name or index.

    Args:
        spec: header name (str) or zero-based index (int).
        header: the file's column names, or None when it has no header row.
        n_columns: number of columns in the file.
        source: file name, for the message.
        what: what asks for the column (e.g. ``"channel 'index_mcp'"``), for the message.

    Raises:
        SensorMapError: the column does not exist; the message lists the columns that do.
    """
    if isinstance(spec, int) and not isinstance(spec, bool):
        if 0 <= spec < n_columns:
            return spec
        raise SensorMapError(
            f"{source}: {what} names column index {spec}, which does not exist; "
            + _column_list(header, n_columns)
        )
    if header is None:
        raise SensorMapError(
            f"{source}: {what} names column {spec!r} by name, but "
            + _column_list(header, n_columns)
            + "; address columns by index in the sensor map"
        )
    names = list(header)
    if spec in names:
        return names.index(spec)
    raise SensorMapError(
        f"{source}: {what} names column {spec!r}, which does not exist; "
        + _column_list(header, n_columns)
    )


def resolve_channel_columns(
    sensor_map: SensorMap, header: Sequence[str] | None, n_columns: int, source: str
) -> np.ndarray:
    """File column index of every channel of ``sensor_map``, shape (n_channels,), int."""
    return np.array(
        [
            resolve_column(
                c.column,
                header,
                n_columns,
                source,
                f"sensor map {sensor_map.name!r} channel {c.label!r}",
            )
            for c in sensor_map.channels
        ],
        dtype=int,
    )


def sensor_map_from_columns(
    columns: Sequence[None | str | dict[str, Any]],
    names: Sequence[str] | None = None,
    unit: str = "rad",
    name: str = "matlab_cells",
    sample_rate: float | None = None,
) -> SensorMap:
    """A sensor map for index-addressed columns from a plain list, one entry per column.

    Args:
        columns: per column: ``None`` (kept as a raw channel, mapped to no joint), a joint
            name (gain 1, offset 0, ``unit``), or a dict with ``joint`` and optional
            ``gain`` (e.g. -1 to flip the sign), ``offset``, ``unit``.
        names: channel names, one per column (default ``"col0"``, ``"col1"``...).
        unit: unit of the angles, ``"rad"`` or ``"deg"``.
        name: the map's name (stored as the recordings' ``glove``).
        sample_rate: sample rate [Hz] for data without time stamps; None: time stamps.
    """
    if names is not None and len(names) != len(columns):
        raise SensorMapError(f"{len(names)} column names for {len(columns)} columns")
    channels = []
    for i, spec in enumerate(columns):
        label = str(names[i]) if names is not None else f"col{i}"
        if spec is None or isinstance(spec, str):
            spec = {"joint": spec}
        if not isinstance(spec, dict) or not set(spec) <= {"joint", "gain", "offset", "unit"}:
            raise SensorMapError(
                f"column {i}: expected None, a joint name or a dict with joint/gain/offset/unit, "
                f"got {spec!r}"
            )
        channels.append(
            Channel(
                column=i,
                name=label,
                joint=spec.get("joint"),
                gain=float(spec.get("gain", 1)),
                offset=float(spec.get("offset", 0)),
                unit=str(spec.get("unit", unit)),
            )
        )
    time_column = "time" if sample_rate is None else None
    return SensorMap(
        name=name, channels=tuple(channels), time_column=time_column, sample_rate=sample_rate
    )
