"""The viser 3D hand: URDF-driven poses vs Pinocchio, session binding over real websockets,
the FastAPI viewer routes and socket, and ``studio serve`` options. viser runs on port 0."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy.spatial.transform import Rotation
from starlette.websockets import WebSocketDisconnect

from studio.errors import ParameterError
from studio.hand.joints import FINGERS, JOINT_NAMES
from studio.hand.kinematics import HandKinematics
from studio.hand.quaternions import xyzw_from_wxyz
from studio.hand.spec import DEFAULT_HAND
from studio.server import create_app
from studio.server.routes_viewer import viewer_extension
from studio.viewer import DEFAULT_SESSION, HandLayout, HandViewer, ViewerError
from studio.viewer.framing import FILL, GRASP_SWEEP, CameraPose, frame_hand, hand_corners
from studio.viewer.latest import LatestPostures
from studio.viewer.look import BOTTOM_MARGIN, FLOOR_Z, PAGE_ASPECT, PANEL_LABEL, page_camera
from studio.viewer.probe import connect_probe, decode_window
from studio.viewer.sessions import check_posture, session_from_path
from studio.viewer.viser_access import connection_path

RNG = np.random.default_rng(7)


def random_posture(rng=RNG) -> np.ndarray:
    lower, upper = DEFAULT_HAND.limits()
    return rng.uniform(lower, upper)


@pytest.fixture(scope="module")
def viewer():
    before = set(threading.enumerate())
    hand_viewer = HandViewer(host="127.0.0.1", port=0).start()
    yield hand_viewer
    hand_viewer.stop()
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        left = [t for t in set(threading.enumerate()) - before if t.is_alive()]
        if not left:
            break
        time.sleep(0.05)
    assert not left, f"threads left running after HandViewer.stop(): {[t.name for t in left]}"


@pytest.fixture(scope="module")
def app(viewer, tmp_path_factory):
    return create_app(tmp_path_factory.mktemp("empty"), extensions=[viewer_extension(viewer)])


def drain(ws, quiet: float = 0.4, limit: float = 6.0) -> list[dict]:
    """Every viser message received until the socket stays quiet for ``quiet`` seconds."""
    out: list[dict] = []
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        try:
            frame = ws.recv(timeout=quiet)
        except TimeoutError:
            break
        if isinstance(frame, bytes):
            out += decode_window(frame)
    return out


def node_poses(messages: list[dict]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Latest (wxyz, position) of every node, replaying what viser sent in order."""
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for m in messages:
        name = m.get("name")
        if m["type"] == "FrameMessage":
            poses[name] = (np.array([1.0, 0, 0, 0]), np.zeros(3))
        elif m["type"] == "SetOrientationMessage" and name in poses:
            poses[name] = (np.array(m["wxyz"]), poses[name][1])
        elif m["type"] == "SetPositionMessage" and name in poses:
            poses[name] = (poses[name][0], np.array(m["position"]))
    return poses


def world_position(poses, node: str) -> np.ndarray:
    """Compose parent-to-child transforms along the node path (viser's scene tree)."""
    parts = node.strip("/").split("/")
    rotation, position = np.eye(3), np.zeros(3)
    for k in range(1, len(parts) + 1):
        wxyz, offset = poses["/" + "/".join(parts[:k])]
        position = position + rotation @ offset
        rotation = rotation @ Rotation.from_quat(xyzw_from_wxyz(wxyz)).as_matrix()
    return position


def client_of(viewer: HandViewer, session: str) -> int:
    assert viewer.wait_for_clients(session, 1), f"no viser client bound to {session!r}"
    return viewer.client_ids(session)[0]


# ----------------------------------------------------------------------------- hand


def test_layout_is_the_urdf_tree():
    layout = HandLayout()
    assert len(layout.joint_links) == len(JOINT_NAMES) == 20
    assert [link.joint for link in layout.joint_links] == list(JOINT_NAMES)
    assert layout.links[0].node == "/hand" and layout.links[0].link == "palm"
    tips = {link.link: link.node for link in layout.links}
    assert (
        tips["index_tip"]
        == "/hand/index_knuckle/index_proximal/index_middle/index_distal/index_tip"
    )
    shapes = {v.shape for link in layout.links for v in link.visuals}
    assert shapes == {"box", "cylinder", "sphere"}
    q = np.stack([random_posture() for _ in range(4)])
    batch = layout.joint_wxyz(q)
    assert batch.shape == (4, 20, 4)
    np.testing.assert_allclose(batch[2], layout.joint_wxyz(q[2]))
    np.testing.assert_allclose(np.linalg.norm(batch, axis=-1), 1.0)


def test_sent_transforms_put_fingertips_where_pinocchio_does(viewer):
    q = random_posture()
    ws = connect_probe(viewer.port, "fk")
    try:
        client_of(viewer, "fk")
        drain(ws)  # the hand's creation
        viewer.set_posture("fk", q, 0.5)
        messages = drain(ws)
    finally:
        ws.close()
    assert sum(m["type"] == "SetOrientationMessage" for m in messages) == 20
    # replay everything this client was sent: creation (q = 0) and then the posture
    ws = connect_probe(viewer.port, "fk")  # a late client gets the newest posture at once
    try:
        poses = node_poses(drain(ws))
    finally:
        ws.close()
    nodes = {link.link: link.node for link in viewer.layout.links}
    expected = HandKinematics().fingertips(q, method="pinocchio")  # (5, 3)
    sent = np.array([world_position(poses, nodes[f"{f}_tip"]) for f in FINGERS])
    np.testing.assert_allclose(sent, expected, atol=1e-9)
    neutral = HandKinematics().fingertips(np.zeros(20), method="pinocchio")
    assert np.abs(sent - neutral).max() > 0.01  # the posture did move the hand


# ----------------------------------------------------------------------------- look


def view_tangents(pose: CameraPose, points: np.ndarray, aspect: float):
    """Where points project: (right, up) tangents over the view's half width / height."""
    position, target = np.array(pose.position), np.array(pose.look_at)
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, pose.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    offsets = points - position
    depth = offsets @ forward
    assert depth.min() > 0, "part of the hand is behind the camera"
    half = np.tan(0.5 * pose.fov)
    return offsets @ right / depth / (half * aspect), offsets @ up / depth / half


def test_hand_corners_enclose_the_fingertips():
    layout, rng = HandLayout(), np.random.default_rng(5)
    for q in (np.zeros(20), random_posture(rng), random_posture(rng)):
        corners = hand_corners(layout, q)
        tips = HandKinematics().fingertips(q, method="pinocchio")  # (5, 3)
        gaps = np.linalg.norm(corners[None, :, :] - tips[:, None, :], axis=-1).min(axis=1)
        assert gaps.max() < 0.02  # each tip is on its distal phalanx's end sphere
        inside = (tips >= corners.min(axis=0) - 1e-9) & (tips <= corners.max(axis=0) + 1e-9)
        assert inside.all()


@pytest.mark.parametrize("aspect", [PAGE_ASPECT, 0.5, 2.5])
@pytest.mark.parametrize("margin", [0.0, BOTTOM_MARGIN])
def test_camera_frames_the_whole_hand(aspect, margin):
    layout = HandLayout()
    assert 0.18 < np.ptp(hand_corners(layout)[:, 2]) < 0.22  # the open hand: ~0.2 m tall
    sweep = np.concatenate([hand_corners(layout, k * layout.upper) for k in GRASP_SWEEP])
    pose = frame_hand(layout, aspect, bottom_margin=margin)
    u, w = view_tangents(pose, sweep, aspect)
    low = 2 * margin - 1  # the part of the view above the margin: [low, 1]
    assert np.abs(u).max() <= FILL + 1e-6
    assert w.min() >= low + (1 - FILL) * (1 - low) / 2 - 1e-6 and w.max() <= 1.0
    # tight (fills the view along one axis) and centred (in the part above the margin)
    assert max(np.ptp(u) / 2, np.ptp(w) / (1 - low)) == pytest.approx(FILL, abs=1e-3)
    assert abs(u.max() + u.min()) < 1e-3 and abs(w.max() + w.min() - (low + 1)) < 1e-3
    # a three-quarter view of the palm: in front (+x), thumb side (+y), above, fingers up
    view = np.array(pose.position) - np.array(pose.look_at)
    assert view[0] > view[1] > 0 and view[2] > 0 and pose.up == (0.0, 0.0, 1.0)
    for q in (0.6 * layout.upper, random_posture(np.random.default_rng(3))):  # also in view
        u, w = view_tangents(pose, hand_corners(layout, q), aspect)
        assert np.abs(u).max() < 1 and np.abs(w).max() < 1


def test_connecting_client_gets_theme_panel_and_camera(viewer):
    ws = connect_probe(viewer.port, "look", image_size=(300, 600))  # a tall, narrow canvas
    try:
        client_of(viewer, "look")
        messages = drain(ws)
    finally:
        ws.close()
    by_type: dict[str, list[dict]] = {}
    for m in messages:
        by_type.setdefault(m["type"], []).append(m)
    (theme,) = by_type["ThemeConfigurationMessage"]
    assert theme["show_logo"] is False and theme["show_share_button"] is False
    assert theme["dark_mode"] is False
    # own (hidden) GUI: viser shows it instead of its server controls; panel minimised
    assert [m["props"]["visible"] for m in by_type["GuiHtmlMessage"]] == [False]
    assert by_type["SetGuiPanelLabelMessage"][-1]["label"] == PANEL_LABEL
    collapsed = by_type["GuiSetPanelCollapsedMessage"][-1]
    assert collapsed["uuid"] == "viser-control-panel" and collapsed["collapsed"] is True
    assert {"uuid": "webgl-software-rendering", "type": "RemoveNotificationMessage"} in messages
    assert by_type["BackgroundImageMessage"] and by_type["EnvironmentMapMessage"]
    (grid,) = [m for m in by_type["GridMessage"] if m["name"] == "/floor"]
    assert grid["props"]["width"] <= 0.4

    def sent(kind: str, key: str, initial: bool) -> np.ndarray:
        return np.array([m[key] for m in by_type[kind] if m["initial"] is initial][-1])

    initial = page_camera(viewer.layout, PAGE_ASPECT)  # also viser's "Reset View"
    np.testing.assert_allclose(sent("SetCameraPositionMessage", "position", True), initial.position)
    np.testing.assert_allclose(sent("SetCameraLookAtMessage", "look_at", True), initial.look_at)
    np.testing.assert_allclose(sent("SetCameraUpDirectionMessage", "position", True), (0, 0, 1))
    assert sent("SetCameraFovMessage", "fov", True) == pytest.approx(initial.fov)
    own = page_camera(viewer.layout, 0.5)  # framed for this client's own aspect ratio
    np.testing.assert_allclose(sent("SetCameraPositionMessage", "position", False), own.position)
    np.testing.assert_allclose(sent("SetCameraLookAtMessage", "look_at", False), own.look_at)
    assert np.linalg.norm(np.subtract(own.position, own.look_at)) > np.linalg.norm(
        np.subtract(initial.position, initial.look_at)
    )  # a narrow view needs the camera farther away
    assert FLOOR_Z < hand_corners(viewer.layout)[:, 2].min()


# ----------------------------------------------------------------------------- sessions


def test_session_from_path():
    assert session_from_path("/studio/abc") == "abc"
    assert session_from_path("/studio/abc/") == "abc"
    assert session_from_path("/studio/a_B-9?x=1") == "a_B-9"
    assert session_from_path("/") == DEFAULT_SESSION == "shared"
    assert session_from_path("") == DEFAULT_SESSION
    assert session_from_path("/studio/") is None
    assert session_from_path("/studio/bad!id") is None
    assert session_from_path("/studio/" + "x" * 65) is None
    assert session_from_path("/elsewhere") is None
    from studio.server.state import DEFAULT_SESSION as SERVER_DEFAULT

    assert DEFAULT_SESSION == SERVER_DEFAULT


def test_viser_private_path_lookup_on_a_real_connection(viewer):
    """Fails if viser stops keeping the websocket request where viser_access reads it."""
    ws = connect_probe(viewer.port, "abc")
    try:
        cid = client_of(viewer, "abc")
        assert connection_path(viewer._server, cid) == "/studio/abc"
        assert viewer.state("abc")["clients"] == 1
    finally:
        ws.close()
    assert viewer.wait_for_clients("abc", 0), "a disconnect must unbind the client"
    assert connection_path(viewer._server, cid) is None


def test_viser_private_path_lookup_says_what_changed():
    class NotViser:
        pass

    with pytest.raises(ViewerError, match="_live_connections.*viser_access"):
        connection_path(NotViser(), 0)


def test_clients_without_a_session_path(viewer):
    shared = viewer.clients(DEFAULT_SESSION)
    total = viewer.clients()
    plain = connect_probe(viewer.port, None)
    bad = connect_probe(viewer.port, "bad!id")
    try:
        assert viewer.wait_for_clients(DEFAULT_SESSION, shared + 1)
        deadline = time.monotonic() + 5
        while viewer.clients() < total + 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert viewer.clients() == total + 2  # the bad one has a hand but no session
    finally:
        plain.close()
        bad.close()
    assert viewer.wait_for_clients(DEFAULT_SESSION, shared)


def test_two_sessions_are_independent(viewer):
    one, two = connect_probe(viewer.port, "tab1"), connect_probe(viewer.port, "tab2")
    try:
        cid1, cid2 = client_of(viewer, "tab1"), client_of(viewer, "tab2")
        drain(two)
        q = random_posture()
        assert viewer.set_posture("tab1", q, 1.25) == 1
        state1, state2 = viewer.state("tab1"), viewer.state("tab2")
        assert state1["frames"] == 1 and state1["t"] == 1.25
        np.testing.assert_allclose(state1["q"], q)
        assert state2["frames"] == 0 and state2["q"] == [0.0] * 20 and state2["t"] is None
        hand1, hand2 = viewer.client_hand(cid1), viewer.client_hand(cid2)
        np.testing.assert_allclose(
            [f.wxyz for f in hand1.joint_frames], viewer.layout.joint_wxyz(q)
        )
        np.testing.assert_allclose(
            [f.wxyz for f in hand2.joint_frames], viewer.layout.joint_wxyz(np.zeros(20))
        )
        assert not [m for m in drain(two) if m["type"] == "SetOrientationMessage"]
    finally:
        one.close()
        two.close()


def test_late_client_gets_newest_posture_and_object(viewer):
    postures = [random_posture() for _ in range(3)]
    for k, q in enumerate(postures):
        viewer.set_posture("late", q, float(k))
    assert viewer.show_object("late", "big_ball") is True
    ws = connect_probe(viewer.port, "late")
    try:
        client_of(viewer, "late")
        messages = drain(ws)
    finally:
        ws.close()
    poses = node_poses(messages)
    got = np.array([poses[node][0] for node in viewer.layout.joint_nodes])
    np.testing.assert_allclose(got, viewer.layout.joint_wxyz(postures[-1]), atol=1e-12)
    assert [m for m in messages if m["type"] == "IcosphereMessage" and m["name"] == "/object/part0"]
    assert viewer.state("late")["object"] == "big_ball"
    assert viewer.show_object("late", None) is True
    assert viewer.state("late")["object"] is None


def test_posture_validation():
    with pytest.raises(ParameterError, match="20 joint angles.*got 3"):
        check_posture([0.0, 1.0, 2.0])
    with pytest.raises(ParameterError, match="NaN/inf at index 4"):
        check_posture([0.0] * 4 + [float("nan")] + [0.0] * 15)
    with pytest.raises(ParameterError, match=r"q\[2\] must be a number.*null"):
        check_posture([0.0, 0.0, None] + [0.0] * 17)
    with pytest.raises(ParameterError, match="list of 20"):
        check_posture("0" * 20)
    with pytest.raises(ParameterError, match="t must be finite"):
        check_posture([0.0] * 20, float("inf"))
    q, t = check_posture(list(range(20)), 3)
    assert q.dtype == float and t == 3.0 and not q.flags.writeable


def test_newest_posture_wins():
    applied: list[float] = []
    gate = threading.Event()

    def slow_apply(_session, _q, t):
        gate.wait(2.0)
        applied.append(t)

    latest = LatestPostures(slow_apply)
    latest.start()
    try:
        latest.offer("s", np.zeros(20), -1.0)  # taken at once; its apply waits on the gate
        time.sleep(0.05)
        for k in range(50):
            latest.offer("s", np.zeros(20), float(k))
        gate.set()
        assert latest.idle(3.0)
    finally:
        latest.stop()
    assert applied == [-1.0, 49.0]
    assert latest.superseded == 49


# ----------------------------------------------------------------------------- web routes


def test_viewer_url_uses_the_page_host(app, viewer):
    client = TestClient(app)
    got = client.get(
        "/api/viewer", headers={"studio-session": "pageA", "host": "lab.example.org:8000"}
    ).json()
    port = viewer.port
    assert got == {
        "enabled": True,
        "url": f"http://lab.example.org:{port}/?websocket=ws://lab.example.org:{port}/studio/pageA",
        "clients": 0,
    }
    v6 = client.get("/api/viewer", headers={"studio-session": "b", "host": "[::1]:8000"}).json()
    assert v6["url"].startswith(f"http://[::1]:{port}/?websocket=ws://[::1]:{port}/studio/b")
    shared = client.get("/api/viewer").json()
    assert shared["url"].endswith(f"/studio/{DEFAULT_SESSION}")
    assert client.get("/api/viewer", headers={"studio-session": "no way"}).status_code == 400


def test_socket_applies_postures_and_objects(app, viewer):
    client = TestClient(app)
    q = random_posture()
    probe = connect_probe(viewer.port, "sockA")
    try:
        client_of(viewer, "sockA")
        with client.websocket_connect("/api/viewer/ws?session=sockA") as ws:
            ws.send_text(json.dumps({"q": (q * 0.5).tolist(), "t": 0.1}))
            ws.send_text(json.dumps({"q": q.tolist(), "t": 0.2}))
            ws.send_text(json.dumps({"object": "small_ball"}))
            deadline = time.monotonic() + 10
            state = {}
            while time.monotonic() < deadline:
                state = client.get("/api/viewer/state", headers={"studio-session": "sockA"}).json()
                if state["object"] == "small_ball" and state["t"] == 0.2:
                    break
                time.sleep(0.02)
        assert state["session"] == "sockA" and state["clients"] == 1
        assert state["received"] == 2 and 1 <= state["frames"] <= 2
        np.testing.assert_allclose(state["q"], q)
        other = client.get("/api/viewer/state", headers={"studio-session": "sockB"}).json()
        assert other["frames"] == 0 and other["object"] is None
    finally:
        probe.close()


@pytest.mark.parametrize(
    ("message", "needle"),
    [
        ("not json", "not JSON"),
        ("[1, 2]", "neither 'q' nor 'object'"),
        ('{"speed": 2}', "neither 'q' nor 'object'"),
        ('{"q": [0.1, 0.2], "t": 0}', "20 joint angles"),
        ('{"q": [NaN' + ", 0" * 19 + '], "t": 0}', "NaN"),
        ('{"q": [null' + ", 0" * 19 + '], "t": 0}', "q[0] must be a number"),
        ('{"q": [0' + ", 0" * 19 + '], "t": "soon"}', "t must be a number"),
        ('{"object": "teapot"}', "unknown object 'teapot'"),
        ('{"object": 5}', "unknown object '5'"),
        ('{"q": [1' + "0" * 400 + ", 0" * 19 + "]}", "floating-point"),
        ('{"q": [0' + ", 0" * 19 + '], "t": 1' + "0" * 400 + "}", "t is too large"),
    ],
)
def test_socket_answers_bad_messages_and_stays_open(app, message, needle):
    client = TestClient(app)
    with client.websocket_connect("/api/viewer/ws?session=errs") as ws:
        ws.send_text(message)
        reply = ws.receive_json()
        assert needle in reply["error"], reply
        ws.send_bytes(b"\x00\x01")
        assert "not binary" in ws.receive_json()["error"]
        before = client.get("/api/viewer/state", headers={"studio-session": "errs"}).json()
        ws.send_text(json.dumps({"q": [0.01] * 20, "t": 9.0}))  # still served
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            now = client.get("/api/viewer/state", headers={"studio-session": "errs"}).json()
            if now["received"] > before["received"] and now["t"] == 9.0:
                break
            time.sleep(0.02)
        assert now["t"] == 9.0


def test_socket_rejects_a_bad_session(app):
    with TestClient(app).websocket_connect("/api/viewer/ws?session=no%20way") as ws:
        assert "session must be" in ws.receive_json()["error"]
        with pytest.raises(WebSocketDisconnect) as closed:
            ws.receive_json()
    assert closed.value.code == 1008 and "session must be" in closed.value.reason


def test_app_without_viewer(tmp_path):
    app = create_app(tmp_path, extensions=[viewer_extension(enabled=False)])
    client = TestClient(app)
    assert client.get("/api/viewer").json() == {"enabled": False, "url": None, "clients": 0}
    assert client.get("/api/viewer/state").status_code == 503
    with client.websocket_connect("/api/viewer/ws?session=x") as ws:
        assert "disabled" in ws.receive_json()["error"]
        with pytest.raises(WebSocketDisconnect) as closed:
            ws.receive_json()
    assert closed.value.code == 1013 and "--no-viewer" in closed.value.reason


def test_app_shutdown_stops_the_viewer(tmp_path):
    own = HandViewer(port=0)
    app = create_app(tmp_path, extensions=[viewer_extension(own)])
    assert own.running and app.state.studio.viewer is own
    with TestClient(app) as client:
        assert client.get("/api/viewer").json()["enabled"] is True
    assert not own.running
    own.stop()  # idempotent


# ----------------------------------------------------------------------------- serve


def test_serve_help_lists_viewer_options(capsys):
    from studio.cli.main import main

    with pytest.raises(SystemExit) as done:
        main(["serve", "--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert "--viser-port" in out and "--no-viewer" in out


def test_extensions_from_args(tmp_path):
    from studio.cli.main import build_parser
    from studio.server.serve_cmd import extensions_from

    args = build_parser().parse_args(["serve", "--viser-port", "0"])
    assert args.viser_port == 0 and args.no_viewer is False
    before = threading.active_count()
    (extension,) = extensions_from(args)  # nothing starts until create_app runs it
    assert threading.active_count() == before
    app = create_app(tmp_path, extensions=[extension])
    try:
        viewer = app.state.studio.viewer
        assert viewer.running and viewer.port > 0
    finally:
        viewer.stop()
    off = build_parser().parse_args(["serve", "--no-viewer"])
    app = create_app(tmp_path, extensions=extensions_from(off))
    assert app.state.studio.viewer is None
    assert TestClient(app).get("/api/viewer").json()["enabled"] is False
