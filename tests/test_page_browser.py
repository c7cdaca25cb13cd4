"""The web page in a real browser: Debian's Chromium driven by Playwright against a real
studio server (uvicorn, the viser viewer on its own port) on a copy of the demo data.

What a user does: the page loads; changing the cluster count redraws all fifteen plots with
that many time centres; playing backward moves the 3D hand; classify ranks the fifteen grasp
models with the true grasp of a held-out demonstration first; two tabs keep their own state.
Exploring is not training: a slider refit leaves the library as it is, and only Add to
library / Fit all grasps change it; a library recording classified after Fit all comes out
held out; the parameter controls are generated from /api/config. A screenshot of the page is
kept in ``test-artifacts/``.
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
    page_api,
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
    assert page.locator("#replay-grasp option").count() == 0  # a new tab's library is empty
    page.locator("#add-to-library").click()
    page.wait_for_function("window.studio.library.labels.includes('cylinder')", timeout=30_000)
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
    page.locator("#fit-all").click()  # the library with c = 7 (the slider alone leaves it)
    page.wait_for_function(
        f"window.studio.library.labels.length === {N_GRASPS} && window.studio.library.spec.c === 7",
        timeout=60_000,
    )
    open_tab(page, "session")
    name = f"browser-{int(time.time() * 1000)}"
    page.fill("#session-name", name)
    page.locator("#session-save").click()
    page.wait_for_selector(f"#session-list li[data-name='{name}']", timeout=20_000)
    saved = json.loads((sessions_dir / f"{name}.studio.json").read_text())
    assert saved["parameters"]["c"] == 7
    assert saved["library"]["spec"]["n_clusters"] == 7

    before = move_slider(page, "#c", 12)
    wait_redraw(page, before, 12)
    page.locator("#fit-all").click()
    page.wait_for_function("window.studio.library.spec.c === 12", timeout=60_000)
    before = page.evaluate("window.studio.redraws")
    page.fill("#session-name", name)
    page.locator("#session-load").click()
    wait_redraw(page, before, 7)
    assert page.locator("#c").input_value() == "7"
    assert centres_drawn(page) == [7] * 15
    # the loaded library's parameters are shown, and match the restored sliders
    page.wait_for_function("window.studio.library.spec.c === 7")
    assert "c=7" in page.locator("#library-spec").text_content()
    assert page.locator("#library-diff").is_hidden()
    assert not page.errors, page.errors


# ------------------------------------------------------------------- exploring vs training
def library_of(pg) -> dict:
    """``GET /api/models`` from the page's own session."""
    got = page_api(pg, "/api/models")
    assert got["status"] == 200, got
    return got["json"]


def fit_all(pg) -> None:
    pg.locator("#fit-all").click()
    pg.wait_for_function(
        f"window.studio.library.labels.length === {N_GRASPS}"
        " && !document.querySelector('#fit-all').disabled",
        timeout=60_000,
    )


def select_recording(pg, rec_id: str) -> None:
    before = pg.evaluate("window.studio.redraws")
    pg.select_option("#recording", rec_id)
    wait_redraw(pg, before)


def test_a_slider_refit_leaves_the_library_and_add_puts_the_whole_grasp_in(page, server):
    fit_all(page)
    before = library_of(page)
    assert before["library"]["spec"]["c"] == 10 and len(before["library"]["grasps"]) == N_GRASPS
    assert "c=10" in page.locator("#library-spec").text_content()
    assert page.locator("#library-diff").is_hidden()

    select_recording(page, "cylinder__op1__00")
    # one demonstration: the model error and a zero spread, named in plain words
    line = page.locator("#summary-errors")
    assert "model error" in line.text_content() and "spread of the demos" in line.text_content()
    assert "one demonstration" in line.text_content()
    assert "mean trajectory" in line.get_attribute("title")
    drawn = move_slider(page, "#c", 6)
    wait_redraw(page, drawn, 6)
    assert library_of(page) == before  # exploring is not training
    assert page.evaluate("window.studio.library.differs") == ["c"]
    diff = page.locator("#library-diff")
    assert diff.is_visible() and "c = 10" in diff.text_content()
    assert "restarts" in diff.text_content()

    # Add to library fits the grasp on all its demonstrations, not the selected recording
    ids = server.app.state.studio.store.ids()
    n_cylinder = sum(1 for i in ids if i.startswith("cylinder__"))
    assert n_cylinder > 1
    add = page.locator("#add-to-library")
    tip = add.get_attribute("title")
    assert f"all its {n_cylinder} demonstrations" in tip and "cylinder__op1__00" in tip
    add.click()
    page.wait_for_function("window.studio.library.labels.length === 1", timeout=30_000)
    after = library_of(page)["library"]
    assert after["grasps"] == ["cylinder"] and after["spec"]["c"] == 6
    assert after["demonstrations"] == {"cylinder": n_cylinder}
    assert "restarted" in page.locator("#library-note").text_content()
    assert page.locator("#library-diff").is_hidden()
    assert page.locator("#recording").input_value() == "cylinder__op1__00"  # selection kept
    assert not page.errors, page.errors


def classify_selected(pg) -> dict:
    pg.evaluate("window.studio.classify = null")
    pg.locator("#classify-run").click()
    pg.wait_for_function("window.studio.classify !== null", timeout=60_000)
    return pg.evaluate("window.studio.classify")


def shown_rows(pg) -> list[tuple[str, float, float, str]]:
    return pg.eval_on_selector_all(
        "#classify-results .rank-row",
        "els => els.map(e => [e.dataset.grasp, Number(e.dataset.norm),"
        " Number(e.dataset.confidence), e.querySelector('.conf').textContent])",
    )


def test_a_library_recording_is_classified_held_out_unless_asked(page):
    fit_all(page)
    select_recording(page, "cylinder__op1__00")
    box = page.locator("#classify-in-sample")
    assert not box.is_checked()
    assert "refitted without" in page.locator("#classify-in-sample-label").get_attribute("title")

    held = classify_selected(page)
    answer = page.locator("#classify-answer")
    assert answer.is_visible() and answer.text_content().startswith("held out")
    assert "cylinder" in answer.text_content() and held["held_out"] is True
    rows = shown_rows(page)
    assert len(rows) == N_GRASPS and rows[0][0] == "cylinder"
    assert rows[0][1] > 0  # refitted without it: the recording is not its own model
    assert sum(c for _, _, c, _ in rows) == pytest.approx(1.0, abs=1e-6)
    assert rows[0][3].endswith("%") and rows[0][2] > rows[1][2]

    box.check()
    seen = classify_selected(page)
    assert answer.text_content().startswith("seen in training"), answer.text_content()
    assert seen["held_out"] is False and seen["seen_in_training"] == ["cylinder"]
    own = {g: n for g, n, _, _ in shown_rows(page)}
    # the mean of the cylinder's demonstrations includes this one: closer than held out
    assert 0 < own["cylinder"] < rows[0][1]
    assert not page.errors, page.errors


NON_SLIDER = ("c", "m", "m_proj", "method")


def test_the_parameter_controls_come_from_the_config(page):
    cfg = page_api(page, "/api/config")["json"]
    advanced = [p for p in cfg["parameters"] if p["name"] not in NON_SLIDER]
    assert len(advanced) >= 8
    for p in cfg["parameters"]:
        if p["name"] in ("c", "m", "m_proj"):
            el = page.locator(f"#{p['name']}")
            assert float(el.get_attribute("max")) == p["max"]
            low = float(el.get_attribute("min"))
            assert low > p["min"] if p["min_open"] else low == p["min"]
            assert float(el.input_value()) == p["default"]
    page.locator("#advanced summary").click()
    for p in advanced:
        el = page.locator(f"#advanced [data-param='{p['name']}']")
        assert el.count() == 1, p["name"]
        wrap = el.locator("xpath=..")
        assert p["help"] in wrap.get_attribute("title")
        if "options" in p:
            options = el.locator("option").evaluate_all("os => os.map(o => o.value)")
            assert options == p["options"] and el.input_value() == p["default"]
        else:
            assert el.get_attribute("type") == "number"
            assert float(el.get_attribute("min")) == p["min"]
            assert float(el.get_attribute("max")) == p["max"]
            assert float(el.input_value()) == p["default"]
        # only the selected method's own parameters are shown
        assert wrap.is_visible() == (p.get("only_for") in (None, "fce")), p["name"]
    before = page.evaluate("window.studio.redraws")
    page.select_option("#method", "gk")
    wait_redraw(page, before)
    assert page.locator("#param-gamma").is_visible() and page.locator("#param-rho").is_visible()
    assert page.locator("#param-alpha").is_hidden()

    # every parameter is sent with every fit, an advanced one as set on the page
    sent = []
    page.on(
        "request",
        lambda r: sent.append(r.post_data_json) if r.url.endswith("/api/fit") else None,
    )
    before = page.evaluate("window.studio.redraws")
    page.fill("#param-max_iter", "120")
    page.locator("#param-max_iter").dispatch_event("change")
    wait_redraw(page, before)
    assert page.evaluate("window.studio.lastRedraw.trigger") == "param:max_iter"
    assert sent and all(set(cfg["defaults"]) <= set(body) for body in sent)
    # (a 3D-hand refit of the previous look may be among them: it rests 250 ms first)
    assert any(body["max_iter"] == 120 and body["method"] == "gk" for body in sent), sent
    assert all(body.get("add_to_library") is not True for body in sent)
    assert not page.errors, page.errors


def test_a_new_parameter_of_the_config_gets_a_control_without_a_page_edit(browser, server):
    """A parameter added to studio.spec appears on the page: here one added to /api/config."""
    extra = {
        "name": "zeta",
        "type": "float",
        "default": 0.25,
        "help": "a parameter the page has never heard of",
        "group": "model",
        "min": 0.0,
        "max": 1.0,
        "min_open": False,
    }
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    pg = context.new_page()
    sent = []

    def config(route):
        resp = route.fetch()
        cfg = resp.json()
        cfg["parameters"].append(extra)
        cfg["defaults"]["zeta"] = extra["default"]
        route.fulfill(response=resp, json=cfg)

    def fit(route):  # the real server refuses an unknown field: take it out after noting it
        body = dict(route.request.post_data_json)
        sent.append(dict(body))
        body.pop("zeta", None)
        route.continue_(post_data=json.dumps(body))

    pg.route("**/api/config", config)
    pg.route("**/api/fit", fit)
    pg.goto(server.url + "/")
    pg.wait_for_function("window.studio && window.studio.ready === true", timeout=30_000)
    pg.locator("#advanced summary").click()
    box = pg.locator("#advanced [data-param='zeta']")
    assert box.is_visible() and box.input_value() == "0.25"
    assert extra["help"] in box.locator("xpath=..").get_attribute("title")
    assert sent and sent[0]["zeta"] == 0.25
    context.close()
