"""Benchmark: what drawing the 3D hand costs Chromium's software WebGL.

Run: ``.venv/bin/python benchmarks/bench_hand_render.py [SECONDS] [RATE_HZ]`` (default 8 s
at 60 Hz). A ``HandViewer`` alone (no studio server) and headless Debian Chromium on its
client URL at the page's iframe size (440 x 356 CSS px); a thread sets a new posture at
RATE_HZ (a slow open-close wave of every joint), so the client redraws at that rate (viser
renders on demand: one frame per scene change). Printed: the postures the viser client
received per second, the frames per second its page ran (requestAnimationFrame, counted
inside it), and the CPU cores Chromium's GPU process (where software WebGL rasterises) and
its renderer (three.js, scene updates) used meanwhile. The cost per drawn frame is what the
hand's geometry decides; compare two trees by running this file with each on PYTHONPATH.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from live_server import browser_missing_reason, chromium  # noqa: E402

from studio.hand.spec import DEFAULT_HAND  # noqa: E402
from studio.viewer import HandViewer  # noqa: E402

SESSION = "render"
SIZE = {"width": 440, "height": 356}
COUNT_RAF = """(ms) => new Promise(resolve => {
  let n = 0; const t0 = performance.now();
  function tick() { n++; if (performance.now() - t0 < ms) requestAnimationFrame(tick);
                    else resolve(n / ((performance.now() - t0) / 1000)); }
  requestAnimationFrame(tick);
})"""


def _descendants() -> set[int]:
    """Process ids started (directly or not) by this process: our own Chromium only."""
    parent: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parent[int(entry.name)] = int(
                    (entry / "stat").read_text().rsplit(")", 1)[1].split()[1]
                )
            except (OSError, ValueError, IndexError):
                continue
    mine, grew = {os.getpid()}, True
    while grew:
        more = {pid for pid, ppid in parent.items() if ppid in mine and pid not in mine}
        mine |= more
        grew = bool(more)
    return mine - {os.getpid()}


def process_seconds(kind: str) -> float:
    """CPU time [s] used so far by our Chromium's processes of ``--type=kind`` (Linux /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in _descendants():
        entry = Path("/proc") / str(pid)
        try:
            if f"--type={kind}".encode() not in (entry / "cmdline").read_bytes():
                continue
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick
    return total


def main() -> int:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 8.0
    rate = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
    reason = browser_missing_reason()
    if reason:
        print(f"bench_hand_render skipped: {reason}")
        return 0
    lower, upper = DEFAULT_HAND.limits()
    with contextlib.redirect_stdout(io.StringIO()):
        viewer = HandViewer(host="127.0.0.1", port=0).start()
    try:
        viewer.set_posture(SESSION, np.zeros(20))
        stop = threading.Event()

        def drive() -> None:
            k = 0
            while not stop.is_set():
                share = 0.5 - 0.5 * np.cos(2 * np.pi * k / (2.0 * rate))  # a 2 s wave
                viewer.set_posture(SESSION, lower + 0.8 * share * (upper - lower))
                k += 1
                stop.wait(1.0 / rate)

        with chromium() as browser:
            page = browser.new_page(viewport=SIZE)
            received = {"n": 0}
            page.on(
                "websocket",
                lambda ws: ws.on(
                    "framereceived", lambda _p: received.__setitem__("n", received["n"] + 1)
                ),
            )
            page.goto(viewer.url("127.0.0.1", SESSION))
            viewer.wait_for_clients(SESSION, 1, timeout=30.0)
            page.wait_for_timeout(3000)  # start-up work done
            thread = threading.Thread(target=drive, daemon=True)
            thread.start()
            page.wait_for_timeout(1000)
            gpu0, ren0, n0, t0 = (
                process_seconds("gpu-process"),
                process_seconds("renderer"),
                received["n"],
                time.perf_counter(),
            )
            fps = page.evaluate(COUNT_RAF, int(seconds * 1000))
            elapsed = time.perf_counter() - t0
            gpu1, ren1, n1 = (
                process_seconds("gpu-process"),
                process_seconds("renderer"),
                received["n"],
            )
            stop.set()
            thread.join(timeout=2)
        print(
            f"hand render, {rate:.0f} postures/s for {elapsed:.1f} s "
            f"at {SIZE['width']}x{SIZE['height']}:"
        )
        print(f"  viser messages received  {(n1 - n0) / elapsed:.1f} /s")
        print(f"  client page frames       {fps:.1f} fps (requestAnimationFrame)")
        print(f"  Chromium GPU process     {(gpu1 - gpu0) / elapsed:.2f} cores (software WebGL)")
        per_frame = 1e3 * (gpu1 - gpu0) / max(1, n1 - n0)
        print(f"  GPU process per message  {per_frame:.1f} ms of CPU")
        print(f"  Chromium renderer        {(ren1 - ren0) / elapsed:.2f} cores")
        print(f"  load average             {os.getloadavg()[0]:.2f}")
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            viewer.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
