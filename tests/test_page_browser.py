"""The web page in a real browser: Debian's Chromium driven by Playwright against a real
studio server (uvicorn, the viser viewer on its own port) on a copy of the demo data.

What a user does: the page loads; changing the cluster count redraws all fifteen plots with
that many time centres; playing backward moves the 3D hand; classify ranks the fifteen grasp
models with the true grasp of a held-out demonstration first; two tabs keep their own state.
A screenshot of the page is kept in ``test-artifacts/``.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from live_server import (
    ARTIFACTS,
    REPO,
    chromium,
    copy_dataset,
    move_slider,
    require_browser,
    studio_server,
    viewer_state,
    wait_redraw,
    wait_viewer_client,
)

DEMO = REPO / "sessions" / "demo"
N_GRASPS = 15


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    require_browser()
    root = tmp_path_factory.mktemp("studio")
    data = copy_dataset(DEMO, root / "demo")
    with studio_server(data, sessions_dir=root) as live:
        yield live


@pytest.fixture(scope="module")
def browser(server):
    with chromium() as b:
        yield b


@pytest.fixture()
def page(browser, server):
    context = browser.new_context(viewport={"width": 1600, "height": 1000})
    pg = context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda exc: errors.append(str(exc)))
    pg.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
    pg.errors = errors
    pg.goto(server.url + "/")
    pg.wait_for_function("window.studio && window.studio.ready === true", timeout=30_000)
    yield pg
    context.close()


def poll_viewer(server, session: str, condition, timeout: float = 20.0) -> dict:
    """The session's viewer state once ``condition(state)`` holds (AssertionError on timeout)."""
    deadline = time.monotonic() + timeout
    while True:
        state = viewer_state(server.url, session)
        if condition(state):
            return state
        if time.monotonic() > deadline:
            raise AssertionError(f"viewer state never satisfied the condition: {state}")
        time.sleep(0.05)


def centres_drawn(pg) -> list[int]:
    return pg.eval_on_selector_all(".plot", "els => els.map(e => Number(e.dataset.centres))")


def test_page_loads_with_fifteen_plots_and_a_viewer(page, server):
    assert page.locator("#plots .plot").count() == 15
    fingers = page.eval_on_selector_all(
        ".plot", "els => els.map(e => e.dataset.finger + '/' + e.dataset.coord)"
    )
    assert len(set(fingers)) == 15
    assert page.locator("#viewer").get_attribute("src").startswith("http://127.0.0.1:")
    assert page.locator("#grasp option").count() >= N_GRASPS
    # the iframe stays covered until the tab's viser client connected (no start-up flash)
    page.wait_for_function("window.studio.viewerShown !== null", timeout=30_000)
    assert page.evaluate("window.studio.viewerShown.clients") >= 1
    assert page.locator("#viewer-note").is_hidden()
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.wait_for_timeout(500)  # let the 3D view draw a few more frames
    shot = ARTIFACTS / "studio-page.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 20_000
    assert not page.errors, page.errors


@pytest.mark.parametrize("c", [4, 13])
def test_changing_the_cluster_count_redraws_with_that_many_centres(page, server, c):
    default = centres_drawn(page)
    assert len(default) == 15 and len(set(default)) == 1 and default[0] != c
    session = page.evaluate("window.studio.session")
    hand = poll_viewer(server, session, lambda s: s["frames"] >= 1)
    before = move_slider(page, "#c", c)
    wait_redraw(page, before, c)
    assert centres_drawn(page) == [c] * 15
    last = page.evaluate("window.studio.lastRedraw")
    assert last["centres"] == [c] * 5 and last["ms"] > 0
    # once the slider rests, the paused hand takes the refitted model (its joints fetched)
    later = poll_viewer(server, session, lambda s: s["frames"] > hand["frames"])
    assert later["q"] != hand["q"]
    assert not page.errors, page.errors


def test_playing_backward_moves_the_hand(page, server):
    session = page.evaluate("window.studio.session")
    wait_viewer_client(page)
    page.locator("#play-forward").click()
    page.wait_for_function("window.studio.player.x > 8", timeout=20_000)
    page.locator("#pause").click()
    start = poll_viewer(server, session, lambda s: s["frames"] >= 1)
    x0 = page.evaluate("window.studio.player.x")
    frames0 = page.evaluate("window.studio.player.frames")
    page.locator("#play-backward").click()
    page.wait_for_function(
        f"window.studio.player.x < {x0} - 3 && window.studio.player.frames >= {frames0 + 6}",
        timeout=20_000,
    )
    player = page.evaluate("window.studio.player")
    page.locator("#pause").click()
    later = poll_viewer(
        server, session, lambda s: s["frames"] > start["frames"] + 1 and s["t"] < start["t"]
    )
    assert player["direction"] == -1 and player["x"] < x0
    assert later["received"] >= start["received"] + 6, (start, later)
    moved = np.abs(np.asarray(later["q"]) - np.asarray(start["q"])).max()
    assert moved > 1e-3, f"the hand moved only {moved:.2e} rad"
    assert not page.errors, page.errors


def test_classify_ranks_the_true_grasp_of_a_held_out_demo_first(page, tmp_path):
    from studio.demo import generate_demo
    from studio.recordings.mcap_io import write_recording

    # operator 5 is not in the demo dataset the models are fitted on
    held_out = [
        r for r in generate_demo(seed=0, n_operators=5, demos_per_operator=1) if r.subject == "op5"
    ]
    rec = next(r for r in held_out if r.label == "cylinder")
    path = tmp_path / "held_out_cylinder.mcap"
    write_recording(path, rec)

    page.locator("#fit-all").click()
    page.wait_for_function(
        f"window.studio.library && window.studio.library.labels.length === {N_GRASPS}",
        timeout=30_000,
    )
    page.set_input_files("#classify-file", str(path))
    page.locator("#classify-run").click()
    page.wait_for_function(
        f"document.querySelectorAll('#classify-results .rank-row').length === {N_GRASPS}",
        timeout=30_000,
    )
    rows = page.eval_on_selector_all(
        "#classify-results .rank-row",
        "els => els.map(e => [e.dataset.grasp, Number(e.dataset.norm)])",
    )
    assert len({g for g, _ in rows}) == N_GRASPS
    assert rows[0][0] == "cylinder", rows[:3]
    norms = [n for _, n in rows]
    assert norms == sorted(norms)
    assert not page.errors, page.errors


def test_two_tabs_keep_their_own_state(browser, server):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    a, b = context.new_page(), context.new_page()
    for pg in (a, b):
        pg.goto(server.url + "/")
        pg.wait_for_function("window.studio && window.studio.ready === true", timeout=30_000)
    sa, sb = a.evaluate("window.studio.session"), b.evaluate("window.studio.session")
    assert sa != sb
    b_centres = centres_drawn(b)
    # b's own first posture (its model at the cursor) must have landed before we compare
    b_hand = poll_viewer(server, sb, lambda s: s["frames"] >= 1)

    before = move_slider(a, "#c", 7)
    wait_redraw(a, before, 7)
    a_frames = a.evaluate("window.studio.player.frames")
    a.locator("#play-forward").click()
    a.wait_for_function(f"window.studio.player.frames >= {a_frames + 6}", timeout=20_000)
    a.locator("#pause").click()
    poll_viewer(server, sa, lambda s: s["received"] >= a_frames + 6)

    assert centres_drawn(a) == [7] * 15
    assert centres_drawn(b) == b_centres != [7] * 15
    assert b.locator("#c").input_value() != "7"
    b_after = viewer_state(server.url, sb)
    assert b_after["frames"] == b_hand["frames"] and b_after["q"] == b_hand["q"]
    context.close()


def open_tab(pg, name: str) -> None:
    pg.locator(f".tab[data-tab='{name}']").click()
    pg.wait_for_selector(f".panel[data-panel='{name}']", state="visible")


def status(pg) -> tuple[str, bool]:
    el = pg.locator("#status")
    return el.text_content(), "error" in (el.get_attribute("class") or "")


def test_upload_from_the_page_adds_a_recording_and_reports_a_bad_file(page, server, tmp_path):
    from studio.demo import generate_demo
    from studio.recordings.mcap_io import write_recording

    rec = next(
        r
        for r in generate_demo(seed=0, n_operators=5, demos_per_operator=1)
        if r.subject == "op5" and r.label == "hammer"
    )
    good = tmp_path / "hammer_op5.mcap"
    write_recording(good, rec)
    bad = tmp_path / "broken.csv"
    bad.write_text("time,a\n0.0,1\n0.1,oops\n")
    stored = sorted(p.name for p in server.app.state.studio.store.folder.glob("*.mcap"))

    open_tab(page, "upload")
    page.set_input_files("#upload-file", str(bad))
    page.locator("#upload-run").click()
    page.wait_for_function("document.querySelector('#status').classList.contains('error')")
    text, is_error = status(page)
    assert is_error and "broken.csv" in text, text
    assert sorted(p.name for p in server.app.state.studio.store.folder.glob("*.mcap")) == stored

    page.set_input_files("#upload-file", str(good))
    page.locator("#upload-run").click()
    page.wait_for_function(
        "document.querySelector('#upload-results') && "
        "document.querySelector('#upload-results').textContent.includes('op5')",
        timeout=20_000,
    )
    added = set(server.app.state.studio.store.ids()) - {n[:-5] for n in stored}
    assert len(added) == 1 and next(iter(added)).startswith("hammer__op5")
    page.select_option("#grasp", "hammer")
    page.wait_for_function(
        "[...document.querySelectorAll('#recording option')].some(o => o.value.includes('op5'))"
    )
    assert not [e for e in page.errors if "broken.csv" not in e and "400" not in e], page.errors


def test_replay_shows_the_moments_of_contact_and_plays_in_3d(page, server):
    session = page.evaluate("window.studio.session")
    page.select_option("#grasp", "cylinder")
    page.wait_for_function("window.studio.lastRedraw && window.studio.redraws >= 2", timeout=20_000)
    open_tab(page, "replay")
    page.select_option("#replay-grasp", "cylinder")
    page.locator("#replay-run").click()
    page.wait_for_selector("#replay-contacts tr[data-finger]", timeout=60_000)
    hits = page.eval_on_selector_all(
        "#replay-contacts tr.hit", "els => els.map(e => [e.dataset.finger, e.textContent])"
    )
    assert len(hits) >= 3, hits  # the cylinder is held by most fingers
    assert all(" s" in text for _, text in hits)
    assert page.evaluate("window.studio.player.mode") == "replay"
    wait_viewer_client(page)
    before = viewer_state(server.url, session)
    frames = page.evaluate("window.studio.player.frames")
    page.locator("#play-forward").click()
    page.wait_for_function(f"window.studio.player.frames >= {frames + 6}", timeout=20_000)
    page.locator("#pause").click()
    poll_viewer(
        server,
        session,
        lambda s: s["received"] > before["received"] and s["object"] == "cylinder",
        timeout=30,
    )
    assert not page.errors, page.errors


def test_a_session_is_saved_and_loaded_from_the_page(page, server):
    sessions_dir = server.app.state.studio.sessions_dir
    before = move_slider(page, "#c", 7)
    wait_redraw(page, before, 7)
    open_tab(page, "session")
    name = f"browser-{int(time.time() * 1000)}"
    page.fill("#session-name", name)
    page.locator("#session-save").click()
    page.wait_for_selector(f"#session-list li[data-name='{name}']", timeout=20_000)
    saved = json.loads((sessions_dir / f"{name}.studio.json").read_text())
    assert saved["parameters"]["c"] == 7
    assert saved["library"]["params"]["model"]["n_clusters"] == 7

    before = move_slider(page, "#c", 12)
    wait_redraw(page, before, 12)
    before = page.evaluate("window.studio.redraws")
    page.fill("#session-name", name)
    page.locator("#session-load").click()
    wait_redraw(page, before, 7)
    assert page.locator("#c").input_value() == "7"
    assert centres_drawn(page) == [7] * 15
    assert not page.errors, page.errors
