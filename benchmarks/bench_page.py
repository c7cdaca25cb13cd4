"""The web studio's speed in a real browser (Debian's Chromium under Playwright).

1. Slider to redrawn plots: the cluster count slider is moved like a user (a new value and
   an ``input`` event), and the page measures from that event to the paint of the refitted
   plots (``window.studio.lastRedraw.ms``: the POST /api/fit round trip, the JSON, the 15
   Bokeh subplots and two animation frames). Printed: median, 95th percentile, max, and the
   cores Chromium's GPU process used meanwhile (the 3D viewer's cost, on a machine without a
   GPU). The moves start right after the page is ready, while the viewer is still loading.
2. 3D playback: the model plays forward at 1x for a few seconds; printed are the frames per
   second the page drew and sent, the postures per second the server applied to the viser
   hand, the frames per second the viser client rendered (counted inside its iframe), and how
   far the page's clock drifted from real time (falling behind would show as a lag).

    python benchmarks/bench_page.py [--moves 60] [--play-seconds 5]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from live_server import (  # noqa: E402
    REPO,
    browser_missing_reason,
    chromium,
    copy_dataset,
    move_slider,
    studio_context,
    studio_server,
    viewer_state,
    wait_redraw,
    wait_viewer_client,
)


def gpu_process_seconds() -> float | None:
    """CPU time [s] used so far by Chromium's GPU processes (Linux /proc), None elsewhere.

    With no GPU this process composites the page and runs the 3D viewer's software WebGL, so
    it is where a costly viewer shows up while the plots are redrawn.
    """
    proc = Path("/proc")
    if not proc.is_dir():
        return None
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if b"--type=gpu-process" not in (entry / "cmdline").read_bytes():
                continue
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick  # utime + stime
    return total


def percentile(values, q) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q))


def slider_latency(page, moves: int) -> list[float]:
    values = [4, 6, 8, 10, 12, 14, 16, 9, 5, 11]
    times = []
    for k in range(moves):
        c = values[k % len(values)]
        if page.evaluate("window.studio.lastRedraw && window.studio.lastRedraw.c") == c:
            c += 1
        before = move_slider(page, "#c", c)
        wait_redraw(page, before, c, timeout_ms=20_000)
        times.append(page.evaluate("window.studio.lastRedraw.ms"))
        page.wait_for_timeout(30)  # a user does not move the slider in the same frame
    return times


COUNT_RAF = """() => new Promise(resolve => {
  let n = 0; const t0 = performance.now();
  function tick() { n++; if (performance.now() - t0 < 2000) requestAnimationFrame(tick);
                    else resolve(n / ((performance.now() - t0) / 1000)); }
  requestAnimationFrame(tick);
})"""


def playback(page, url: str, seconds: float) -> dict:
    received = {"n": 0}

    def on_ws(ws):
        if "/studio/" in ws.url:
            ws.on("framereceived", lambda _payload: received.__setitem__("n", received["n"] + 1))

    page.on("websocket", on_ws)
    page.reload()  # the viser iframe's socket opens again, now with the counter attached
    page.wait_for_function("window.studio && window.studio.ready === true", timeout=30_000)
    session = page.evaluate("window.studio.session")
    wait_viewer_client(page)
    page.select_option("#speed", "1")
    # long playback: loop the model by scrubbing back whenever it reaches the end
    server0 = viewer_state(url, session)
    frames0 = page.evaluate("window.studio.player.frames")
    recv0 = received["n"]
    page.locator("#play-forward").click()
    t0 = time.perf_counter()
    lags = []
    viser_fps = None
    while time.perf_counter() - t0 < seconds:
        player = page.evaluate("window.studio.player")
        state = viewer_state(url, session)
        if state["t"] is not None:
            lags.append(abs(player["x"] - state["t"]))
        if not player["playing"]:
            page.locator("#play-forward").click()
        page.wait_for_timeout(200)
    elapsed = time.perf_counter() - t0
    viser_frame = next(
        (f for f in page.frames if "/studio/" in (f.url or "") or f.name == "viewer"), None
    )
    if viser_frame is None:
        viser_frame = next((f for f in page.frames if f != page.main_frame), None)
    if viser_frame is not None:
        viser_fps = viser_frame.evaluate(COUNT_RAF)
    page.locator("#pause").click()
    frames = page.evaluate("window.studio.player.frames") - frames0
    state = viewer_state(url, session)
    return {
        "seconds": elapsed,
        "page_fps": frames / elapsed,
        "server_fps": (state["frames"] - server0["frames"]) / elapsed,
        "viser_messages_per_s": (received["n"] - recv0) / elapsed,
        "viser_render_fps": viser_fps,
        "lag_steps_median": float(np.median(lags)) if lags else float("nan"),
        "lag_steps_max": float(np.max(lags)) if lags else float("nan"),
    }


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--moves", type=int, default=60, help="slider moves to time (default 60)")
    ap.add_argument("--play-seconds", type=float, default=5.0, help="playback to measure [s]")
    args = ap.parse_args()
    reason = browser_missing_reason()
    if reason:
        print(f"bench_page skipped: {reason}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        data = copy_dataset(REPO / "sessions" / "demo", Path(tmp) / "demo")
        with studio_server(data, sessions_dir=Path(tmp)) as live, chromium() as browser:
            context = studio_context(browser, viewport={"width": 1600, "height": 1000})
            page = context.new_page()
            page.goto(live.url + "/")
            page.wait_for_function("window.studio && window.studio.ready === true", timeout=30_000)
            slider_latency(page, 5)  # warm-up
            gpu0, t0 = gpu_process_seconds(), time.perf_counter()
            times = slider_latency(page, args.moves)
            gpu1, elapsed = gpu_process_seconds(), time.perf_counter() - t0
            print(f"slider -> redrawn plots, {len(times)} moves of the cluster count (ms):")
            print(
                f"  median {percentile(times, 50):.1f}  p95 {percentile(times, 95):.1f}  "
                f"max {max(times):.1f}   (budget: p95 <= 150)"
            )
            if gpu0 is not None and gpu1 is not None:
                print(
                    f"  Chromium's GPU process (compositing, the viewer's WebGL) meanwhile: "
                    f"{(gpu1 - gpu0) / elapsed:.2f} cores"
                )
            play = playback(page, live.url, args.play_seconds)
            print(f"3D playback, model forward at 1x for {play['seconds']:.1f} s:")
            print(f"  page frames drawn and sent     {play['page_fps']:.1f} /s")
            print(f"  postures applied by the server {play['server_fps']:.1f} /s")
            print(f"  viser messages received        {play['viser_messages_per_s']:.1f} /s")
            if play["viser_render_fps"] is not None:
                print(f"  viser client render rate       {play['viser_render_fps']:.1f} fps")
            print(
                f"  applied posture behind the page clock: median {play['lag_steps_median']:.3f}, "
                f"max {play['lag_steps_max']:.3f} steps (budget: >= 30 fps, no growing lag)"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
