"""``studio import SRC... --out sessions/NAME``: bring glove recordings into a dataset."""

from __future__ import annotations

import argparse
from pathlib import Path

from studio.cli.limits import add_limit_options
from studio.cli.output import print_json, progress_bar
from studio.errors import StudioError


def add_parser(sub) -> None:
    p = sub.add_parser(
        "import",
        help="import glove recordings (MCAP, CSV, NinaPro, MATLAB cells) into a dataset folder",
        description="Import recordings into a dataset folder of MCAP files (one recording per "
        "file). Each source is a file or a folder; a folder of folders imports one recording per "
        "file with the grasp label taken from the sub-folder's name. Every bad file is reported "
        "and the good ones are still imported; files are written atomically. A recording whose "
        "content (times, joint angles) is already in the dataset, or earlier in the same "
        "import, is skipped and listed with the name of the one that holds it, whatever its "
        "label or file name: importing a folder twice imports nothing twice.",
        epilog="Examples:\n"
        "  studio import gloves/ --format csv --map my_glove.json --out sessions/mine\n"
        "  studio import S1_A1_E1.mat --format ninapro --out sessions/ninapro\n"
        "  studio import X_R2G.mat --format matcells --time-file t_R2G.mat "
        "--map west_hogan_r2g --out sessions/r2g",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("sources", nargs="+", type=Path, metavar="SRC", help="files or folders")
    p.add_argument(
        "--out", type=Path, required=True, help="dataset folder to write (sessions/NAME)"
    )
    p.add_argument(
        "--format",
        default="auto",
        help="auto (default: by extension and content), mcap, csv, ninapro or matcells",
    )
    p.add_argument(
        "--map",
        dest="sensor_map",
        help="sensor map: a shipped name (cyberglove18, cyberglove22, ninapro_cyberglove2, "
        "west_hogan_r2g) or a JSON file; see the README for the format",
    )
    p.add_argument("--label", help="grasp label for every imported recording (csv)")
    p.add_argument("--subject", help="subject / operator for every imported recording")
    p.add_argument(
        "--label-names",
        nargs="+",
        metavar="NAME",
        help="names for numbered labels: NinaPro movements 1..k, or the columns (objects) of "
        "MATLAB cell arrays",
    )
    p.add_argument(
        "--subject-names", nargs="+", metavar="NAME", help="MATLAB cells: names of the rows"
    )
    p.add_argument("--sample-rate", type=float, help="sample rate [Hz] where the file has no time")
    p.add_argument("--time-file", type=Path, help="MATLAB cells: the file holding the time stamps")
    p.add_argument("--data-var", help="MATLAB cells: variable holding the joint angles")
    p.add_argument("--time-var", help="MATLAB cells: variable holding the time stamps")
    p.add_argument("--overwrite", action="store_true", help="replace files of the same name")
    p.add_argument(
        "--allow-duplicates",
        action="store_true",
        help="keep recordings whose content is already in the dataset (default: skip them)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document")
    add_limit_options(p)
    p.set_defaults(func=run)


def _options(args: argparse.Namespace) -> dict:
    keys = (
        "label",
        "subject",
        "label_names",
        "subject_names",
        "sample_rate",
        "time_file",
        "data_var",
        "time_var",
    )
    return {k: getattr(args, k) for k in keys if getattr(args, k) is not None}


def _duplicate_row(dup, name: str) -> dict:
    rec = dup.recording
    return {
        "recording": name,
        "label": rec.label,
        "subject": rec.subject,
        "demo_index": rec.demo_index,
        "source": rec.source,
        "existing": dup.existing,
        "in_batch": dup.in_batch,
    }


def run(args: argparse.Namespace) -> int:
    from studio.gloves.library import load_glove_map
    from studio.recordings.dataset import save_recordings
    from studio.recordings.duplicates import (
        Duplicate,
        describe,
        duplicate_message,
        existing_recordings,
        split_new,
    )
    from studio.recordings.importers import import_path

    sensor_map = load_glove_map(args.sensor_map) if args.sensor_map else None
    options = _options(args)
    imported: list = []
    origins: list[str] = []
    errors: dict[str, str] = {}
    written: list = []
    for src in args.sources:
        found: list[str] = []
        try:
            recs = import_path(
                src,
                format=args.format,
                sensor_map=sensor_map,
                errors=errors,
                origins=found,
                **options,
            )
        except StudioError as exc:
            errors[str(src)] = str(exc)
            continue
        imported.extend(recs)
        origins.extend(found)
    dups: list[Duplicate] = []
    if imported and not args.allow_duplicates:
        names = [describe(r, o) for r, o in zip(imported, origins, strict=True)]
        imported, dups = split_new(imported, existing_recordings(args.out), names)
    if imported:
        with progress_bar(len(imported), "writing", enabled=not args.json) as bar:
            written = save_recordings(
                args.out, imported, overwrite=args.overwrite, progress=bar.update
            )
    result = {
        "out": str(args.out),
        "imported": len(written),
        "files": [str(p) for p in written],
        "skipped_duplicates": [_duplicate_row(d, origins[d.index]) for d in dups],
        "errors": errors,
    }
    if args.json:
        print_json(result)
    else:
        print(f"imported {len(written)} recording(s) into {args.out}")
        if dups:
            print(
                f"skipped {len(dups)} recording(s) already in the dataset (same times and "
                "joint angles as a recording there or earlier in this import; "
                "--allow-duplicates keeps them):"
            )
            for d in dups:
                print(f"  {duplicate_message(d, origins[d.index], hint='')}")
        for src, msg in errors.items():
            print(f"failed: {msg}" if str(src) in msg else f"failed: {src}: {msg}")
    # skipped duplicates are not failures: the dataset holds their content
    if errors and not written and not dups:
        return 2
    return 1 if errors else 0
