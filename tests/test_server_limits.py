"""Server limits: the fit pool (503 when full, cancelled when the client leaves), the work
budget, the byte-bounded cache, session libraries kept on disk, the BLAS thread cap, no
absolute paths in answers, saved sessions overwritten only by their owner, the OpenAPI
error statuses, and a keep-alive connection that survives a 500."""

from __future__ import annotations

import asyncio
import http.client
import json
import shutil
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from studio.dataset_store import ByteLRU, DatasetStore
from studio.errors import ParameterError
from studio.primitives import GraspLibrary
from studio.server import create_app
from studio.server.state import Job, SessionLibraries, WorkCancelled, WorkPool
from studio.spec import ModelSpec
from studio.workspace import Workspace

DEMO = Path(__file__).resolve().parents[1] / "sessions" / "demo"
GRASPS = ("cylinder", "hammer", "small_ball")


@pytest.fixture()
def data(tmp_path) -> Path:
    """Three demonstrations of three grasps, copied (sessions/demo is never touched)."""
    folder = tmp_path / "data"
    folder.mkdir()
    for grasp in GRASPS:
        for path in sorted(DEMO.glob(f"{grasp}__op1__0*.mcap"))[:3]:
            shutil.copy(path, folder / path.name)
    return folder


def fitted_library(data: Path, grasp: str = "cylinder", c: int = 4) -> GraspLibrary:
    ws = Workspace.open(data)
    ws.fit(ModelSpec(n_clusters=c), grasp)
    return ws.library


# ----------------------------------------------------------------------------- the pool
def test_a_full_pool_answers_503_with_retry_after_and_recovers(data):
    app = create_app(data, workers=1, queue=0)
    client = TestClient(app)
    release = threading.Event()
    app.state.studio.pool.submit(lambda job: release.wait(30))  # the only worker is busy
    r = client.post("/api/fit", json={"label": "cylinder", "c": 4})
    assert r.status_code == 503, r.text
    assert int(r.headers["retry-after"]) >= 1
    assert "busy" in r.json()["error"] and "1 fits running" in r.json()["error"]
    release.set()
    deadline = time.monotonic() + 10
    while app.state.studio.pool.admitted and time.monotonic() < deadline:
        time.sleep(0.01)
    assert client.post("/api/fit", json={"label": "cylinder", "c": 4}).status_code == 200


def test_the_queue_holds_work_until_a_worker_is_free():
    pool = WorkPool(workers=1, queue=1)
    release = threading.Event()
    pool.submit(lambda job: release.wait(30))
    _, waiting = pool.submit(lambda job: "done")
    with pytest.raises(Exception, match="busy"):
        pool.submit(lambda job: "one too many")
    release.set()
    assert waiting.result(timeout=10) == "done"
    pool.close()


class _GoneClient:
    """A request whose client has disconnected."""

    async def is_disconnected(self) -> bool:
        return True


def test_a_client_that_leaves_cancels_its_work_and_frees_the_slot(data):
    app = create_app(data, workers=1, queue=0)
    state = app.state.studio
    seen: dict[str, Job] = {}
    stopped = threading.Event()

    def long_work(job: Job) -> None:
        seen["job"] = job
        while not job.cancelled:  # a fit loop checking its flag between steps
            time.sleep(0.01)
        stopped.set()
        job.check()

    with pytest.raises(WorkCancelled, match="disconnected"):
        asyncio.run(state.run(_GoneClient(), long_work))
    assert stopped.wait(5) and seen["job"].cancelled
    deadline = time.monotonic() + 5
    while state.pool.admitted and time.monotonic() < deadline:
        time.sleep(0.01)
    assert state.pool.admitted == 0  # the slot is free again


def test_fit_all_stops_between_grasps_once_cancelled(data):
    ws = Workspace.open(data)
    job = Job()
    fitted = []

    def progress(label: str, done: int, total: int) -> None:
        fitted.append(label)
        job.cancel()  # the client left during the first grasp
        job.check()

    library_before = ws.library
    with pytest.raises(WorkCancelled):
        ws.fit_all(ModelSpec(n_clusters=4), progress=progress)
    assert fitted == [GRASPS[0]]  # no further grasp was fitted
    assert ws.library is library_before  # nothing half-done was kept


# ----------------------------------------------------------------------------- work budget
def test_a_fit_over_the_work_budget_is_400_naming_the_parameters(data):
    client = TestClient(create_app(data))
    big = {"c": 30, "n_steps": 200, "method": "gk", "max_iter": 1000}
    for path, body in (("/api/fit/all", big), ("/api/fit", {**big, "label": "cylinder"})):
        r = client.post(path, json=body)
        assert r.status_code == 400, r.text
        message = r.json()["error"]
        assert "limit of 20,000,000" in message
        assert "n_steps 200" in message and "c 30" in message and "max_iter 1000" in message
    assert client.post("/api/fit/all", json={"c": 4}).status_code == 200


def test_a_fit_all_over_the_time_limit_stops_between_grasps(data):
    app = create_app(data, fit_timeout=0.0)  # every grasp takes longer than that
    client = TestClient(app)
    r = client.post("/api/fit/all", json={"c": 4}, headers={"studio-session": "slow"})
    assert r.status_code == 400, r.text
    message = r.json()["error"]
    assert "with 1 of 3 grasps fitted" in message and "time limit of 0 s" in message
    assert "--fit-timeout" in message
    models = client.get("/api/models", headers={"studio-session": "slow"}).json()
    assert models["grasps"] == []  # the library is unchanged


def test_the_work_budget_is_configurable(data):
    client = TestClient(create_app(data, max_work=1000))
    r = client.post("/api/fit", json={"label": "cylinder", "c": 4})
    assert r.status_code == 400 and "limit of 1,000" in r.json()["error"]


# ----------------------------------------------------------------------------- cache
def test_the_derived_array_cache_is_bounded_by_bytes_least_recently_used_first(data):
    one = np.zeros(1000)  # 8000 bytes
    cache = ByteLRU(max_bytes=20_000)
    for key in "abc":
        cache.get_or_make(key, lambda: one.copy())
    assert cache.keys() == ["b", "c"] and cache.nbytes == 16_000
    cache.get_or_make("b", lambda: pytest.fail("b is cached"))  # now the most recent
    cache.get_or_make("d", lambda: one.copy())
    assert cache.keys() == ["b", "d"]
    assert cache.get_or_make("huge", lambda: np.zeros(10_000)).size == 10_000  # not kept
    assert "huge" not in cache and cache.nbytes <= 20_000
    with pytest.raises(ValueError, match="> 0 bytes"):
        ByteLRU(0)

    store = DatasetStore(data, warm=False, cache_bytes=200_000)
    rec = store.ids()[0]
    for n_steps in range(33, 120):
        store.normalised(rec, n_steps)
    assert 0 < store.cache.nbytes <= 200_000
    first = store.normalised(rec, 119)
    assert store.normalised(rec, 119) is first  # cached
    store.delete(rec)
    assert not [k for k in store.cache.keys() if k[1] == rec]


# ----------------------------------------------------------------------------- sessions
def test_evicted_session_libraries_are_kept_on_disk_and_come_back(data, tmp_path):
    lib = fitted_library(data)
    keep = tmp_path / "kept"
    libs = SessionLibraries(max_sessions=2, spill_dir=keep)
    libs.set("first", lib)
    libs.set("second", lib)
    libs.get("third")  # a new session: "first" leaves memory
    assert libs.in_memory() == ["second", "third"]
    assert (keep / "first.json").is_file()
    assert not (keep / "third.json").exists()  # an empty library needs no file
    back = libs.get("first")
    assert back.labels == ["cylinder"] and back.spec == lib.spec
    np.testing.assert_allclose(back["cylinder"].centers_, lib["cylinder"].centers_)
    assert not (keep / "first.json").exists()  # memory holds it again


def test_the_kept_libraries_use_bounded_disk(data, tmp_path):
    lib = fitted_library(data)
    size = len(json.dumps(lib.to_dict()))
    keep = tmp_path / "kept"
    libs = SessionLibraries(max_sessions=1, spill_dir=keep, max_spill_bytes=int(2.5 * size))
    for k in range(5):
        libs.set(f"s{k}", lib)
        time.sleep(0.01)  # distinct modification times
    kept = sorted(p.stem for p in keep.glob("*.json"))
    assert kept == ["s2", "s3"]  # the oldest were removed past the bound
    assert sum(p.stat().st_size for p in keep.glob("*.json")) <= 2.5 * size


def test_the_65th_session_does_not_lose_the_first_ones_library(data):
    client = TestClient(create_app(data))
    first = {"studio-session": "first"}
    assert (
        client.post(
            "/api/fit", json={"label": "cylinder", "c": 4, "add_to_library": True}, headers=first
        ).status_code
        == 200
    )
    for k in range(70):
        client.get("/api/models", headers={"studio-session": f"other-{k}"})
    assert [g["label"] for g in client.get("/api/models", headers=first).json()["grasps"]] == [
        "cylinder"
    ]


def test_session_answers_hold_no_absolute_paths(data, tmp_path):
    sessions = tmp_path / "saved"
    client = TestClient(create_app(data, sessions_dir=sessions))
    saved = client.post("/api/sessions", json={"name": "trial"})
    assert saved.status_code == 200, saved.text
    assert saved.json()["path"] == "trial.studio.json"
    answers = [
        saved.text,
        client.get("/api/sessions").text,
        client.get("/api/sessions/trial").text,
        client.post("/api/sessions/trial/load").text,
    ]
    for text in answers:
        assert str(tmp_path) not in text and str(tmp_path.resolve()) not in text, text
    listed = client.get("/api/sessions").json()
    assert listed["folder"] == "saved" and listed["sessions"][0]["dataset"] == "data"


def test_only_the_saving_session_overwrites_a_saved_session(data, tmp_path):
    sessions = tmp_path / "saved"
    client = TestClient(create_app(data, sessions_dir=sessions))
    owner, other = {"studio-session": "owner-1"}, {"studio-session": "other-2"}
    assert client.post("/api/sessions", json={"name": "mine"}, headers=owner).status_code == 200
    path = sessions / "mine.studio.json"
    before = path.read_bytes()
    assert "owner-1" not in before.decode()  # only a hash of the id is stored
    r = client.post("/api/sessions", json={"name": "mine", "overwrite": True}, headers=other)
    assert r.status_code == 409, r.text
    assert "another browser session" in r.json()["error"]
    assert path.read_bytes() == before
    again = client.post(
        "/api/sessions",
        json={"name": "mine", "overwrite": True, "parameters": {"c": 5}},
        headers=owner,
    )
    assert again.status_code == 200 and again.json()["parameters"] == {"c": 5}


# ----------------------------------------------------------------------------- BLAS threads
def test_fits_run_with_one_blas_thread_and_restore_the_default(data, monkeypatch):
    import scipy.linalg  # noqa: F401 - both BLAS libraries loaded before "before"
    from threadpoolctl import threadpool_info

    from studio.primitives.primitive import GraspPrimitive

    def blas_threads() -> list[int]:
        return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]

    before = blas_threads()
    seen: list[list[int]] = []
    original = GraspPrimitive.fit_arrays

    def spy(self, *args, **kwargs):
        seen.append(blas_threads())
        return original(self, *args, **kwargs)

    monkeypatch.setattr(GraspPrimitive, "fit_arrays", spy)
    ws = Workspace.open(data)
    ws.explore(ModelSpec(n_clusters=4), "cylinder")
    ws.fit_all(ModelSpec(n_clusters=4))
    assert seen and all(threads and set(threads) == {1} for threads in seen), seen
    assert blas_threads() == before


def test_the_blas_cap_is_configurable_and_checked(monkeypatch):
    from studio.threads import blas_threads

    monkeypatch.setenv("STUDIO_BLAS_THREADS", "0")
    assert blas_threads() == 0
    monkeypatch.setenv("STUDIO_BLAS_THREADS", "many")
    with pytest.raises(ParameterError, match="STUDIO_BLAS_THREADS"):
        blas_threads()


# ----------------------------------------------------------------------------- OpenAPI
def test_the_openapi_spec_lists_the_error_statuses_of_every_operation(data):
    spec = TestClient(create_app(data)).get("/openapi.json").json()
    pooled = {"/api/fit", "/api/fit/all", "/api/classify", "/api/replay", "/api/models/import"}
    for path, operations in spec["paths"].items():
        for method, op in operations.items():
            codes = set(op["responses"])
            where = f"{method.upper()} {path}"
            assert codes - {"200", "201"}, f"{where} lists no error status"
            if op.get("parameters") or op.get("requestBody"):
                assert "422" in codes, where
            if op.get("requestBody"):
                assert "413" in codes, where
            if path in pooled:
                assert "503" in codes, where
            for code in codes - {"200", "201"}:
                schema = op["responses"][code]["content"]["application/json"]["schema"]
                models = {"ErrorBody"} | ({"HTTPValidationError"} if code == "422" else set())
                assert schema["$ref"].rsplit("/", 1)[-1] in models, where


# ----------------------------------------------------------------------------- keep-alive
def test_a_500_leaves_the_keep_alive_connection_usable(data):
    import uvicorn

    from studio.server.serve_cmd import header_timeout_protocol

    def broken_route(app, _state) -> None:
        @app.get("/broken", include_in_schema=False)
        def broken() -> dict:
            raise RuntimeError("a bug")

    app = create_app(data, extensions=[broken_route])
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    config = uvicorn.Config(
        app, host="127.0.0.1", port=port, log_level="critical", http=header_timeout_protocol(10)
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 20
        while not server.started and time.monotonic() < deadline:
            time.sleep(0.05)
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        conn.request("GET", "/broken")
        first = conn.getresponse()
        assert first.status == 500 and "this is a bug" in json.loads(first.read())["error"]
        sock = conn.sock
        conn.request("GET", "/api/recordings")
        second = conn.getresponse()
        assert second.status == 200 and json.loads(second.read())["labels"] == sorted(GRASPS)
        assert conn.sock is sock  # the same connection, not a new one
        conn.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)
