"""Import an uploaded glove file into the dataset: all of it, or nothing.

Steps: copy the upload (size-limited, sanitised name) into a hidden workspace inside the
dataset folder; import it with :func:`studio.recordings.importers.import_path` within the
read limits tied to the upload limit (:meth:`ReadLimits.for_upload`: a decompression bomb is
refused before it is inflated); compute every recording's normalised fingertips (so
kinematics problems surface now); write each as MCAP in the workspace; only then commit the
batch into the dataset folder (:func:`studio.recordings.staging.commit_batch`: a manifest,
then renames; a crash in between is finished at start-up by ``clean_leftovers``). A failure
at any step leaves the folder and the store unchanged.

An upload is idempotent: a recording whose content (times, joint angles: its
``content_hash``) is already in the dataset, or earlier in the same upload, is not added
again; the answer names the recording that holds it. ``allow_duplicates`` keeps copies.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fastapi import UploadFile

from studio.errors import StudioError, choices
from studio.gloves.library import load_glove_map, load_shipped_glove_map
from studio.primitives.normalise import DEFAULT_STEPS, normalised_demo
from studio.recordings.dataset import unique_file_names
from studio.recordings.duplicates import Duplicate, split_new
from studio.recordings.importers import detect_format, import_path
from studio.recordings.limits import ReadLimits
from studio.recordings.mat_guard import variable_names
from studio.recordings.mcap_io import write_recording
from studio.recordings.name_rule import parse_rule
from studio.recordings.recording import Recording
from studio.recordings.staging import FILES_DIR, commit_batch
from studio.server.errors import UploadError
from studio.server.state import DatasetStore
from studio.server.uploads import copy_upload, upload_name, workspace

UPLOAD_FORMATS = ("auto", "mcap", "csv", "ninapro")
MAX_RULE_NAME = 200
"""Longest file name a name_rule reads [characters] (bounds the rule's matching work)."""


@dataclass
class ImportRequest:
    """What to import and how (the form fields of ``POST /api/recordings``)."""

    file: UploadFile
    format: str = "auto"
    sensor_map: str | None = None
    map_file: UploadFile | None = None
    options: dict[str, Any] = field(default_factory=dict)
    allow_duplicates: bool = False
    name_rule: str | None = None


@dataclass
class UploadOutcome:
    """What an upload changed.

    Attributes:
        added: ``{file name: Recording}`` written into the dataset.
        existing: ``{id: Recording}`` of the dataset's recordings whose content the upload
            repeated (nothing was added for those), in upload order.
    """

    added: dict[str, Recording] = field(default_factory=dict)
    existing: dict[str, Recording] = field(default_factory=dict)


def _scrub(message: str, work: Path) -> str:
    """Error messages name the uploaded file, never the server's temporary path."""
    for sub in ("in", "map"):
        message = message.replace(str(work / sub) + os.sep, "")
    return message.replace(str(work), "upload")


def read_upload(req: ImportRequest, work: Path, limit: int) -> list[Recording]:
    """Import an upload in the scratch folder ``work``; nothing is stored.

    Raises:
        StudioError: as the importers do; messages name the uploaded file, not ``work``.
    """
    try:
        return _read(req, work, limit)
    except StudioError as exc:
        exc.args = (_scrub(str(exc), work),)
        raise


def _read(req: ImportRequest, work: Path, limit: int) -> list[Recording]:
    if req.format not in UPLOAD_FORMATS:
        raise UploadError(
            f"unknown format {req.format!r}; valid formats: {choices(UPLOAD_FORMATS)}"
        )
    (work / "in").mkdir()
    path = copy_upload(req.file, work / "in", limit)
    fmt = detect_format(path) if req.format == "auto" else req.format
    if fmt == "matcells":
        raise UploadError(
            f"{path.name}: not a NinaPro file (it has no 'glove' and 'restimulus' variables; "
            f"variables in the file: {choices(variable_names(path)[:20]) or 'none'}); MATLAB "
            "cell arrays are imported with 'studio import --format matcells'"
        )
    if fmt not in UPLOAD_FORMATS:
        raise UploadError(
            f"{path.name}: format {fmt!r} cannot be uploaded; "
            f"valid formats: {choices(UPLOAD_FORMATS)}"
        )
    sensor_map = None
    if req.map_file is not None and req.map_file.filename:
        (work / "map").mkdir()
        map_path = copy_upload(req.map_file, work / "map", limit, "map.json")
        sensor_map = load_glove_map(map_path)
    elif req.sensor_map:
        sensor_map = load_shipped_glove_map(req.sensor_map)  # a name, never a server path
    options = dict(req.options)
    if req.name_rule:
        options = {**_from_name(req, fmt), **options}  # the form's own fields come first
    limits = ReadLimits.for_upload(limit)
    recs = import_path(path, fmt, sensor_map, None, limits=limits, **options)
    if not recs:
        raise UploadError(f"{path.name}: holds no recordings")
    return [r.replace(source=_scrub(r.source, work)) for r in recs]


def _from_name(req: ImportRequest, fmt: str) -> dict[str, Any]:
    """The label, subject and demo index that ``req.name_rule`` reads from the uploaded
    file's name (CSV only: the other formats carry their own).

    Raises:
        UploadError: not a CSV file, or a name that does not follow the rule.
        ParameterError: a malformed rule.
    """
    rule = parse_rule(str(req.name_rule))
    raw = (req.file.filename or "").replace("\\", "/").rsplit("/", 1)[-1]
    shown = upload_name(req.file)
    if fmt != "csv":
        raise UploadError(
            f"{shown}: name_rule is for CSV files (which carry no label); this file is {fmt}"
        )
    if len(raw) > MAX_RULE_NAME:
        raise UploadError(
            f"{shown}: the file name has {len(raw)} characters; a name_rule reads at most "
            f"{MAX_RULE_NAME}"
        )
    got = rule.read(raw)
    if got is None:
        raise UploadError(
            f"{shown}: the file name does not follow name_rule {rule.text!r} (e.g. "
            "{label}_{subject}_{n} reads cylinder_anna_3.csv); give label and subject instead"
        )
    keys = {"label": "label", "subject": "subject", "n": "demo_index"}
    return {keys[k]: v for k, v in got.items()}


def import_upload(store: DatasetStore, req: ImportRequest, limit: int) -> UploadOutcome:
    """Import one upload into ``store``: what was added, and what was already there.

    Raises:
        StudioError: any import or validation error (message names the uploaded file);
            the dataset folder and store are then unchanged.
    """
    with workspace(store.folder) as work:
        recs = read_upload(req, work, limit)
        unlabelled = [r for r in recs if not r.label.strip()]
        if unlabelled:  # a nameless class would be fitted and ranked like any other
            name = upload_name(req.file, "upload")
            raise UploadError(
                f"{name}: {len(unlabelled)} of {len(recs)} recording(s) carry no grasp label; "
                "give one with the form field 'label' or 'name_rule' (CSV) or 'label_names' "
                "(NinaPro)"
            )
        for rec in recs:  # kinematics problems surface before anything is stored
            normalised_demo(rec, store.kinematics, DEFAULT_STEPS)
        out = work / FILES_DIR
        out.mkdir()
        with store.lock:  # the duplicate check and the add are one step
            dups: list[Duplicate] = []
            if not req.allow_duplicates:
                recs, dups = split_new(recs, store.recordings)
            names = unique_file_names(recs, store.taken_names())
            for name, rec in zip(names, recs, strict=True):
                write_recording(out / name, rec)
            commit_batch(work, store.folder, names)  # all at once, also across a crash
            added = dict(zip(names, recs, strict=True))
            store.add(added)
            existing: dict[str, Recording] = {}
            by_hash = {r.content_hash: name[: -len(".mcap")] for name, r in added.items()}
            for dup in dups:  # a repeat within the upload: the copy just added holds it
                rec_id = by_hash[dup.recording.content_hash] if dup.in_batch else dup.existing
                existing.setdefault(rec_id, store.recordings[rec_id])
    return UploadOutcome(added, existing)
