"""``studio calibrate``: a per-subject sensor map from flat-hand and fist reference poses."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from studio.cli.output import print_json, print_table


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="re-solve a sensor map's gains and offsets from flat-hand and fist recordings",
        description="Read raw glove samples of a subject holding a flat hand and a fist (CSV "
        "files with the map's columns), re-solve each flexion channel's gain and offset by a "
        "two-point fit (flat = 0 rad; fist = the documented fist angles, see "
        "studio.gloves.calibration.FIST_POSE), re-zero the abduction channels at the flat hand, "
        "and write the subject's sensor map. Use it with 'studio import --map'.",
    )
    p.add_argument(
        "--map", dest="sensor_map", required=True, help="nominal map: shipped name or JSON file"
    )
    p.add_argument("--flat", type=Path, required=True, help="CSV of raw samples, flat hand")
    p.add_argument("--fist", type=Path, required=True, help="CSV of raw samples, fist")
    p.add_argument("--out", type=Path, required=True, help="JSON file for the subject's sensor map")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from studio.atomic import atomic_write_text
    from studio.gloves.calibration import calibrate_from_poses
    from studio.gloves.library import load_glove_map
    from studio.recordings.csv_import import read_csv_recording

    nominal = load_glove_map(args.sensor_map)
    flat = read_csv_recording(args.flat, nominal)
    fist = read_csv_recording(args.fist, nominal)
    fitted = calibrate_from_poses(nominal, flat.raw, fist.raw)
    atomic_write_text(args.out, json.dumps(fitted.to_dict(), indent=2) + "\n")
    rows = [
        [c.label, c.joint, n.gain, c.gain, n.offset, c.offset]
        for n, c in zip(nominal.channels, fitted.channels, strict=True)
        if c.joint is not None
    ]
    if args.json:
        keys = ["channel", "joint", "nominal_gain", "gain", "nominal_offset", "offset"]
        print_json(
            {
                "out": str(args.out),
                "channels": [dict(zip(keys, r, strict=True)) for r in rows],
            }
        )
    else:
        print_table(
            ["channel", "joint", "nominal gain", "gain", "nominal offset", "offset"],
            rows,
            title=f"calibrated {nominal.name} -> {args.out}",
        )
    return 0
