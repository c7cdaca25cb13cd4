"""One entry point for every importer: detect a file's format and import it.

Formats (:data:`IMPORT_FORMATS`):

- ``"mcap"``: the studio's own recordings (``studio.recordings.mcap_io.read_recording``).
- ``"csv"``: CSV / text, one recording per file; a folder is a tree of label folders
  (:mod:`studio.recordings.csv_import`). Needs a sensor map.
- ``"ninapro"``: NinaPro .mat files (:mod:`studio.recordings.ninapro`).
- ``"matcells"``: MATLAB cell arrays of joint angles, subjects x objects
  (:mod:`studio.recordings.matlab_cells`).

Every importer returns a list of Recording values and writes nothing.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

from studio.errors import FormatError, SensorMapError, StudioError, choices
from studio.gloves.library import shipped_glove_maps
from studio.gloves.sensor_map import SensorMap
from studio.recordings import csv_import, mat_guard, matlab_cells, ninapro
from studio.recordings.limits import ReadLimits, current_limits, use_limits
from studio.recordings.recording import Recording

IMPORT_FORMATS = {"mcap", "csv", "ninapro", "matcells"}
"""The formats :func:`import_path` accepts (besides ``"auto"``)."""

MCAP_MAGIC = b"\x89MCAP0\r\n"


def _is_ninapro(path: Path) -> bool:
    """Whether a .mat file has NinaPro's ``glove`` and ``restimulus`` variables (from the
    variable headers only: nothing is inflated)."""
    return {"glove", "restimulus"} <= set(mat_guard.variable_names(path))


def detect_format(path: str | Path) -> str:
    """The import format of a file or folder, by extension and content.

    A folder is a CSV tree (or, when it holds ``.mcap`` files and no CSV/text files, a
    folder of MCAP recordings); a file starting with the MCAP magic bytes (or named ``.mcap``) is
    MCAP; a ``.mat`` file with ``glove`` and ``restimulus`` variables is NinaPro, any other
    ``.mat`` file MATLAB cells; ``.csv``/``.txt``/``.tsv``/``.dat`` are CSV.

    Raises:
        FormatError: the path does not exist, or its format is not recognised (the message
            lists the recognised extensions).
    """
    path = Path(path)
    if path.is_dir():
        files = [p.suffix.lower() for p in path.iterdir() if p.is_file()]
        has_csv = any(s in csv_import.CSV_SUFFIXES for s in files)
        return "mcap" if ".mcap" in files and not has_csv else "csv"
    if not path.is_file():
        raise FormatError(f"{path}: does not exist")
    try:
        with path.open("rb") as fh:
            head = fh.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise FormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    suffix = path.suffix.lower()
    if head == MCAP_MAGIC or suffix == ".mcap":
        return "mcap"
    if suffix == ".mat":
        return "ninapro" if _is_ninapro(path) else "matcells"
    if suffix in csv_import.CSV_SUFFIXES:
        return "csv"
    raise FormatError(
        f"{path}: unrecognised file type {suffix or '(no extension)'!r}; recognised: a folder "
        f"(CSV tree), .mcap, .mat, {', '.join(csv_import.CSV_SUFFIXES)}; or pass the format "
        f"explicitly ({choices(sorted(IMPORT_FORMATS))})"
    )


def _read_mcap(
    path: Path,
    errors: dict[str, str] | None = None,
    origins: list[str] | None = None,
    limits: ReadLimits | None = None,
) -> list[Recording]:
    """One MCAP file, or every ``*.mcap`` file of a folder (sorted by name); the file of
    each recording is appended to ``origins`` when given."""
    from studio.recordings import mcap_io  # imported only when needed

    if not path.is_dir():
        rec = mcap_io.read_recording(path, limits)
        if origins is not None:
            origins.append(str(path))
        return [rec]
    out = []
    for file in sorted(path.glob("*.mcap")):
        try:
            out.append(mcap_io.read_recording(file, limits))
        except StudioError as exc:
            if errors is None:
                raise
            errors[str(file)] = str(exc)
            continue
        if origins is not None:
            origins.append(str(file))
    return out


_IMPORTERS: dict[str, Callable[..., list[Recording]]] = {
    "csv": csv_import.import_csv,
    "ninapro": ninapro.import_ninapro,
    "matcells": matlab_cells.import_matlab_cells,
}


def _parameters(func, *skip: str) -> list[str]:
    return [n for n in inspect.signature(func).parameters if n not in skip]


VALID_OPTIONS: dict[str, list[str]] = {
    "csv": _parameters(csv_import.read_csv_recording, "path", "sensor_map"),
    "ninapro": _parameters(ninapro.import_ninapro, "path", "sensor_map", "limits"),
    "matcells": _parameters(
        matlab_cells.import_matlab_cells, "data_file", "sensor_map", "errors", "limits"
    ),
    "mcap": [],
}
"""Options :func:`import_path` passes on to each format's importer."""

OPTION_ALIASES = {
    "label_names": "labels",
    "subject_names": "subjects",
    "data_var": "data_variable",
    "time_var": "time_variable",
}
"""Format-neutral option names (as the command line spells them) -> importer parameters."""


def import_path(
    path: str | Path,
    format: str = "auto",
    sensor_map: SensorMap | str | Path | None = None,
    errors: dict[str, str] | None = None,
    origins: list[str] | None = None,
    limits: ReadLimits | None = None,
    **options: Any,
) -> list[Recording]:
    """Import a file or folder into Recording values.

    Args:
        path: file or folder.
        format: ``"auto"`` (see :func:`detect_format`) or one of :data:`IMPORT_FORMATS`.
        sensor_map: SensorMap, shipped map name or JSON path. Required for CSV; NinaPro and
            MATLAB cells default to ``"ninapro_cyberglove2"`` and ``"west_hogan_r2g"``;
            ignored for MCAP.
        errors: None to raise on the first error; a dict to record ``{item: message}`` for
            each bad file of a folder (CSV tree, MCAP folder) or bad cell (MATLAB cells) and
            import the rest. A file that cannot be imported at all still raises.
        origins: None, or a list to which the input file of each returned recording is
            appended, in order (an MCAP recording's ``source`` names the file it was first
            imported from, not the ``.mcap`` file read now; for the other formats it is
            ``source``). Messages about a recording (e.g. a duplicate) name this file.
        limits: what one file may decompress to and how many samples it may hold
            (MCAP, NinaPro, MATLAB cells; default ``DEFAULT_LIMITS``); checked before the
            memory is spent.
        **options: importer options (see :data:`VALID_OPTIONS`; the aliases of
            :data:`OPTION_ALIASES` are accepted too); an option the format does not take is
            an error that lists the ones it does.

    Returns:
        The recordings, in the importer's order.

    Raises:
        FormatError: unknown format (the message lists the valid ones) or option, or any
            error of the importer; SensorMapError and RecordingError pass through.
    """
    path = Path(path)
    if format == "auto":
        format = detect_format(path)
    if format not in IMPORT_FORMATS:
        raise FormatError(
            f"unknown import format {format!r}; "
            f"valid formats: auto, {choices(sorted(IMPORT_FORMATS))}"
        )
    options = {OPTION_ALIASES.get(k, k): v for k, v in options.items()}
    unknown = sorted(set(options) - set(VALID_OPTIONS[format]))
    if unknown:
        raise FormatError(
            f"unknown option(s) {unknown} for format {format!r}; valid options: "
            f"{choices(VALID_OPTIONS[format]) or 'none'}"
        )
    with use_limits(limits or current_limits()):  # CSV reads them from the context
        return _import(path, format, sensor_map, errors, origins, limits, options)


def _import(path, format, sensor_map, errors, origins, limits, options) -> list[Recording]:
    """:func:`import_path` once the format and options are checked."""
    if format == "mcap":
        return _read_mcap(path, errors, origins, limits)
    if format == "csv" and sensor_map is None:
        raise SensorMapError(
            f"{path}: CSV import needs a sensor map (which column is which joint); "
            f"shipped maps: {choices(shipped_glove_maps())}, or a path to a map JSON file"
        )
    if format in ("csv", "matcells"):
        options["errors"] = errors
    if format in ("ninapro", "matcells"):
        options["limits"] = limits
    recs = _IMPORTERS[format](path, sensor_map=sensor_map, **options)
    if origins is not None:
        origins.extend(r.source or str(path) for r in recs)
    return recs
