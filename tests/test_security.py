"""Who may talk to the server: trusted hosts (DNS rebinding), same-origin writes (cross-site
forms and WebSockets), the access token; on the ASGI app and on a real `studio serve`."""

from __future__ import annotations

import http.client
import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from studio.server import create_app
from studio.server.security import AccessPolicy, host_name, is_loopback

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "sessions" / "demo"
ORIGIN = "http://127.0.0.1:8000"
EVIL = "http://evil.example"


@pytest.fixture
def data(tmp_path) -> Path:
    folder = tmp_path / "data"
    folder.mkdir()
    for path in sorted(DEMO.glob("cylinder__op1__0[01].mcap")):
        shutil.copy(path, folder / path.name)
    return folder


def client_for(data: Path, policy: AccessPolicy) -> TestClient:
    from studio.server.routes_viewer import viewer_extension

    app = create_app(data, access=policy, extensions=[viewer_extension(enabled=False)])
    return TestClient(app, base_url=ORIGIN)


def test_host_names_and_loopback():
    assert host_name("LocalHost:8000") == "localhost" and host_name("[::1]:80") == "::1"
    assert host_name("evil.example") == "evil.example"
    assert all(is_loopback(h) for h in ("127.0.0.1", "127.5.0.1", "::1", "localhost"))
    assert not any(is_loopback(h) for h in ("0.0.0.0", "192.168.1.4", "studio.lab"))
    assert AccessPolicy.for_listening("127.0.0.1").token is None
    wide = AccessPolicy.for_listening("0.0.0.0", ["lab-pc"])
    assert wide.token and "lab-pc" in wide.allowed_hosts and "0.0.0.0" not in wide.allowed_hosts


def test_dns_rebinding_is_refused(data):
    client = client_for(data, AccessPolicy.for_listening("127.0.0.1"))
    assert client.get("/api/sessions").status_code == 200
    for host in ("evil.example:8000", "evil.example", "127.0.0.1.evil.example"):
        r = client.get("/api/sessions", headers={"host": host})
        assert r.status_code == 400 and "is not one this server answers to" in r.json()["error"]
        assert "folder" not in r.text
    r = client.delete("/api/recordings/cylinder__op1__00", headers={"host": "evil.example"})
    assert r.status_code == 400 and (data / "cylinder__op1__00.mcap").exists()


def test_cross_site_writes_are_refused_and_same_origin_ones_pass(data):
    client = client_for(data, AccessPolicy.for_listening("127.0.0.1"))
    before = sorted(p.name for p in data.iterdir())
    mcap = (DEMO / "hammer__op1__00.mcap").read_bytes()
    evil = {"origin": EVIL}
    cases = [
        ("post", "/api/recordings", {"files": {"file": ("x.mcap", mcap)}}),
        ("post", "/api/models/import", {"files": {"file": ("lib.json", "{}")}}),
        ("post", "/api/sessions/some/load", {}),
        ("post", "/api/fit/all", {"json": {"c": 4}}),
        ("delete", "/api/recordings/cylinder__op1__00", {}),
    ]
    for method, url, kwargs in cases:
        r = getattr(client, method)(url, headers=evil, **kwargs)
        assert r.status_code == 403, (url, r.text)
        assert "cross-site request refused" in r.json()["error"]
    r = client.post("/api/fit/all", json={"c": 4}, headers={"sec-fetch-site": "cross-site"})
    assert r.status_code == 403
    assert sorted(p.name for p in data.iterdir()) == before
    assert client.get("/api/recordings", headers=evil).status_code == 200  # reads: CORS guards
    same = client.post("/api/fit/all", json={"c": 4}, headers={"origin": ORIGIN})
    assert same.status_code == 200, same.text
    plain = client.post("/api/recordings", files={"file": ("h.mcap", mcap)})  # no Origin: curl
    assert plain.status_code == 201, plain.text


def test_websockets_need_an_allowed_host_and_origin(data):
    client = client_for(data, AccessPolicy.for_listening("127.0.0.1"))
    url = "/api/viewer/ws?session=abc"
    own = {"host": "127.0.0.1:8000", "origin": ORIGIN}  # (the test client's own Host is fixed)
    with client.websocket_connect(url, headers=own) as ws:
        assert "viewer is disabled" in ws.receive_text()  # let through to the route
    for headers, why in (
        ({**own, "origin": EVIL}, "cross-site request refused"),
        ({"host": "evil.example", "origin": EVIL}, "is not one this server answers to"),
    ):
        with pytest.raises(WebSocketDisconnect) as refused:
            with client.websocket_connect(url, headers=headers) as ws:
                ws.receive_text()
        assert refused.value.code == 1008 and why in refused.value.reason


def test_a_token_is_required_beyond_loopback(data):
    policy = AccessPolicy(frozenset({"127.0.0.1"}), token="s3cret-token")
    client = client_for(data, policy)
    r = client.get("/api/recordings")
    assert r.status_code == 401 and "access token" in r.json()["error"]
    assert (
        client.get("/api/recordings", headers={"authorization": "Bearer wrong"}).status_code == 401
    )
    ok = client.get("/api/recordings", headers={"authorization": "Bearer s3cret-token"})
    assert ok.status_code == 200
    page = client.get("/?token=s3cret-token")
    assert page.status_code == 200 and "studio-token=s3cret-token" in page.headers["set-cookie"]
    assert "SameSite=Strict" in page.headers["set-cookie"]
    assert client.get("/api/recordings").status_code == 200  # the cookie the page keeps


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_real_server_refuses_rebinding_and_cross_site_forms(data):
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "studio", "serve", "--data", str(data), "--port", str(port),
         "--no-viewer"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
                conn.request("GET", "/api/config")
                if conn.getresponse().status == 200:
                    break
            except OSError:
                pass
            assert proc.poll() is None, proc.stdout.read()
            assert time.monotonic() < deadline, "studio serve did not start"
            time.sleep(0.2)

        def request(method, url, headers, body=None):
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
            conn.request(method, url, body=body, headers=headers)
            resp = conn.getresponse()
            return resp.status, json.loads(resp.read() or b"{}")

        status, body = request("GET", "/api/sessions", {"Host": f"evil.example:{port}"})
        assert status == 400 and "evil.example" in body["error"]
        form = (
            b'--b\r\nContent-Disposition: form-data; name="file"; filename="x.csv"\r\n\r\n'
            b"time,a\r\n0,1\r\n--b--\r\n"
        )
        status, body = request(
            "POST",
            "/api/recordings",
            {"Origin": EVIL, "Content-Type": "multipart/form-data; boundary=b"},
            form,
        )
        assert status == 403
        status, _ = request("DELETE", "/api/recordings/cylinder__op1__00", {"Origin": EVIL})
        assert status == 403 and (data / "cylinder__op1__00.mcap").exists()
        status, _ = request("GET", "/api/recordings", {"Host": f"localhost:{port}"})
        assert status == 200
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_no_request_makes_the_server_read_a_path(data, tmp_path):
    secret = tmp_path / "secret.json"
    secret.write_text(json.dumps({"name": "x", "channels": [], "private_key": 1}))
    client = client_for(data, AccessPolicy.for_listening("127.0.0.1"))
    csv = "time,a\n0,1\n0.1,2\n"
    for url in ("/api/recordings", "/api/classify"):
        for value in (str(secret), "/etc/passwd", "/dev/zero", "../../secret.json"):
            r = client.post(
                url, files={"file": ("a.csv", csv)}, data={"sensor_map": value, "label": "x"}
            )
            assert r.status_code == 400, (url, value, r.text)
            msg = r.json()["error"]
            assert "unknown sensor map" in msg and "cyberglove18" in msg
            assert "private_key" not in msg and "not valid JSON" not in msg


def test_hostile_libraries_and_names_are_refused(tmp_path):
    from studio.errors import FormatError, ParameterError
    from studio.primitives.library import GraspLibrary, parse_json
    from studio.saved_sessions import check_name
    from studio.session_ids import valid_session
    from studio.spec import ModelSpec
    from studio.workspace import Workspace

    with pytest.raises(FormatError, match="nested too deeply"):
        parse_json("[" * 100_000 + "]" * 100_000, "deep.json")
    with pytest.raises(FormatError, match="NaN is not a number"):
        parse_json('{"duration": NaN}', "nan.json")
    recs = [r for k, r in sorted(__import__("studio").load_dataset(DEMO).recordings.items())
            if k.startswith("cylinder__op1")]  # fmt: skip
    doc = Workspace.of_recordings(recs).fit_all(ModelSpec(n_clusters=4)).to_dict()
    evil = json.loads(json.dumps(doc))
    evil["grasps"]["cylinder"]["fingertip_model"]["params"]["n_clusters"] = 10**9
    with pytest.raises(FormatError, match="fitted with"):
        GraspLibrary.from_dict(evil)
    bad_spec = {**doc, "spec": {**doc["spec"], "method": "evil"}}
    with pytest.raises(FormatError, match="valid choices: 'fce', 'gk', 'fcm'"):
        GraspLibrary.from_dict(bad_spec)
    broken = json.loads(json.dumps(doc))
    broken["grasps"]["cylinder"]["duration"] = -1.0
    with pytest.raises(FormatError, match="duration"):
        GraspLibrary.from_dict(broken)
    for name in ("abc\n", "a/b", "..", "x" * 65, "CON", "nul.json", "com1"):
        with pytest.raises(ParameterError):
            check_name(name)
    assert not valid_session("abc\n") and valid_session("abc")


def test_the_viewer_port_shows_a_hand_only_to_the_pages_origin(tmp_path):
    sys.path.insert(0, str(Path(__file__).parent))
    from viewer_probe import connect_probe

    from studio.server.routes_viewer import viewer_extension

    app = create_app(
        tmp_path,
        access=AccessPolicy.for_listening("127.0.0.1"),
        extensions=[viewer_extension(port=0)],
    )
    viewer = app.state.studio.viewer
    try:
        evil = connect_probe(viewer.port, "tab1", origin=EVIL)
        try:
            deadline = time.monotonic() + 10
            while viewer.refused < 1:
                assert time.monotonic() < deadline, "the cross-site viewer client was let in"
                time.sleep(0.05)
            assert viewer.clients("tab1") == 0
        finally:
            evil.close()
        own = connect_probe(viewer.port, "tab1", origin=f"http://127.0.0.1:{viewer.port}")
        try:
            assert viewer.wait_for_clients("tab1", 1), "the page's own viewer was refused"
            assert viewer.refused == 1
        finally:
            own.close()
    finally:
        viewer.stop()
