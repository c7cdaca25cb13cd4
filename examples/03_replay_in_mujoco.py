"""Replay a learned grasp on the simulated hand (MuJoCo).

Shows the path from demonstrations to a robot hand: fit one grasp primitive
(``Workspace.fit`` puts it into the library), then ``Workspace.replay`` evaluates its
fingertip TS model over time at a speed factor, turns the fingertip targets into joint
angles with the TS inverse kinematics, and drives the MuJoCo hand against the grasp's object
(placed as in the demonstrations): each finger closes until it touches, then holds. The
script prints when each finger made contact.

With ``--out FILE.mcap`` the replayed joint trajectory is written as a ``studio.Recording``
(``studio.write_recording``), which Foxglove plays back and ``studio import`` reads.

Run it::

    python examples/03_replay_in_mujoco.py                         # cylinder at speed 1
    python examples/03_replay_in_mujoco.py --grasp big_ball --speed 2 --out /tmp/ball.mcap
    python examples/03_replay_in_mujoco.py --no-sim                # IK trajectory only
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import studio

DEMO = Path(__file__).resolve().parent.parent / "sessions" / "demo"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "dataset", nargs="?", type=Path, default=DEMO, help=f"dataset folder (default {DEMO})"
    )
    p.add_argument("--grasp", default="cylinder", help="grasp label (default cylinder)")
    p.add_argument("--speed", type=float, default=1.0, help="speed factor 0.25 to 4 (default 1)")
    p.add_argument("--no-sim", action="store_true", help="skip MuJoCo (no contacts)")
    p.add_argument("--out", type=Path, help="write the replay as an MCAP recording")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    start = time.perf_counter()
    ws = studio.Workspace.open(args.dataset)
    fitted = ws.fit(studio.ModelSpec(), label=args.grasp)
    print(f"fitted {args.grasp} on {len(fitted.recording_ids)} demonstrations")

    result = ws.replay(args.grasp, speed=args.speed, simulate=not args.no_sim)
    closing = float(result.t[-1] - result.t[0]) - result.motion_s
    print(
        f"motion {result.motion_s:.2f} s at speed {args.speed:g}, "
        f"+ {closing:.2f} s closing until contact, IK error {result.ik_error_mm:.3f} mm"
    )
    if result.object_label:
        print(f"object of '{result.object_label}': contact time per finger")
        for finger, t in result.contact_time.items():
            print(f"  {finger:<7} " + ("no contact" if t is None else f"{t:.3f} s"))
        print(f"touched: {', '.join(result.touched) or 'none'}")
    else:
        print("not simulated: no contacts")

    if args.out is not None:
        recording = studio.Recording(
            t=result.t,
            q=result.q,
            label=args.grasp,
            subject="replay",
            source="examples/03_replay_in_mujoco.py",
            extra={"replay": {"speed": args.speed, **result.to_dict()}},
        )
        path = studio.write_recording(args.out, recording)
        print(f"wrote {path} ({result.t.size} samples)")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
