"""``studio replay GRASP --models LIB.json --out FILE.mcap``: a learned grasp on the
simulated hand."""

from __future__ import annotations

import argparse
from pathlib import Path

from studio.cli.output import print_json, print_table


def add_parser(sub) -> None:
    p = sub.add_parser(
        "replay",
        help="replay a learned grasp on the simulated hand until the fingers touch the object",
        description="Evaluate a grasp primitive's fingertip model at speed factor S (forward, or "
        "backward with --reverse: the hand opens), turn the targets into joint angles with the TS "
        "inverse kinematics, and (forward) drive the MuJoCo hand with the grasp's object placed "
        "as in the demonstration: each finger moves until it touches the object, then holds. "
        "Writes joint states and fingertip frames as MCAP (Foxglove plays it back).",
    )
    p.add_argument("grasp", help="grasp label in the library")
    p.add_argument("--models", type=Path, required=True, help="library written by 'studio fit'")
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="speed factor 0.25 to 4 (default 1: the demonstrations' mean duration)",
    )
    p.add_argument(
        "--reverse",
        action="store_true",
        help="play backwards: open the hand (not simulated against the object)",
    )
    p.add_argument(
        "--object",
        dest="object_label",
        help=(
            "grasp of the grasp-to-object table whose object to use, placed as in that grasp "
            "(default: the grasp's own; needed for a grasp without an entry; add your own "
            "objects with a catalogue file named in $STUDIO_OBJECTS, see studio.objects)"
        ),
    )
    p.add_argument(
        "--no-sim", action="store_true", help="skip MuJoCo: write the IK joint trajectory only"
    )
    p.add_argument("--out", type=Path, required=True, help="MCAP file to write")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from studio.hand.joints import FINGERS
    from studio.primitives import GraspLibrary
    from studio.recordings.mcap_io import write_recording
    from studio.recordings.recording import Recording
    from studio.workspace import Workspace

    ws = Workspace.of_recordings({}, GraspLibrary.load(args.models))
    result = ws.replay(
        args.grasp, args.speed, args.reverse, args.object_label, simulate=not args.no_sim
    )
    summary = {
        "grasp": args.grasp,
        "speed": args.speed,
        "reverse": args.reverse,
        **result.to_dict(),
    }
    rec = Recording(
        t=result.t,
        q=result.q,
        label=args.grasp,
        subject="replay",
        source=str(args.models),
        extra={"replay": summary},
    )
    write_recording(args.out, rec)
    summary["out"] = str(args.out)
    if args.json:
        print_json(summary)
        return 0
    closing = summary["duration_s"] - summary["motion_s"]
    print(
        f"{args.grasp}: motion {summary['motion_s']:.2f} s at speed {args.speed:g}"
        f"{' backwards' if args.reverse else ''}"
        + (f" + {closing:.2f} s closing until contact" if closing > 1e-9 else "")
        + f", IK error {result.ik_error_mm:.3f} mm -> {args.out}"
    )
    if result.object_label and not args.reverse and not args.no_sim:
        rows = [
            [
                f,
                "yes" if result.contact_time[f] is not None else "no",
                "" if result.contact_time[f] is None else f"{result.contact_time[f]:.3f}",
            ]
            for f in FINGERS
        ]
        print_table(
            ["finger", "touched", "contact time [s]"],
            rows,
            title=f"object of '{result.object_label}'",
        )
    return 0
