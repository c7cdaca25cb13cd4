"""``HandViewer``: a viser server showing one hand per session (browser tab).

Each viser client connects on the websocket path ``/studio/<session>`` (the page's iframe
src, :meth:`HandViewer.url`) and gets its own hand in its own client scene; postures and
objects sent for a session reach every client of that session and no other. A client that
connects later gets the session's newest posture and object at once. The shared server
scene only holds the background, a floor grid and the initial camera; each client's theme,
panel and camera are set when it connects (:mod:`studio.viewer.look`).

Units: q joint angles [rad] (20,) in :data:`studio.hand.joints.JOINT_NAMES` order; lengths
in metres; the scene's world frame is the hand base frame (``+z`` distal, ``+x`` palmar,
``+y`` thumb side, see :mod:`studio.hand.spec`), with ``+z`` drawn up.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from studio.hand.spec import DEFAULT_HAND, HandSpec
from studio.viewer.client_scene import ClientHand
from studio.viewer.errors import ViewerError
from studio.viewer.hand_layout import HandLayout
from studio.viewer.latest import LatestPostures
from studio.viewer.look import configure_client, configure_scene
from studio.viewer.objects import check_label, object_view
from studio.viewer.sessions import (
    PATH_PREFIX,
    SessionView,
    check_posture,
    check_session,
    session_from_path,
)
from studio.viewer.viser_access import connection_path

log = logging.getLogger("studio.viewer")

MAX_SESSIONS = 256
"""Sessions remembered; beyond it the least recently used one without clients is dropped."""


class HandViewer:
    """A viser server with a hand per session.

    Args:
        host: interface viser listens on.
        port: TCP port; 0 or None picks a free one (see :attr:`port` once started). viser
            moves on to the next port when the asked one is taken.
        spec: the hand definition (one URDF for viser, Pinocchio and MuJoCo).
        scale: hand-size factor.
        max_sessions: sessions remembered (see :data:`MAX_SESSIONS`).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int | None = 8080,
        spec: HandSpec = DEFAULT_HAND,
        scale: float = 1.0,
        max_sessions: int = MAX_SESSIONS,
    ) -> None:
        self.host = host
        self._asked_port = int(port or 0)
        self.scale = float(scale)
        self.layout = HandLayout(spec, self.scale)
        self._max_sessions = int(max_sessions)
        self._sessions: OrderedDict[str, SessionView] = OrderedDict()
        self._hands: dict[int, tuple[str | None, ClientHand]] = {}
        self._lock = threading.RLock()
        self._postures = LatestPostures(self._apply)
        self._server: Any = None

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> HandViewer:
        """Start the viser server (and the posture thread); returns self."""
        if self._server is not None:
            return self
        import viser

        server = viser.ViserServer(host=self.host, port=self._asked_port, verbose=False)
        configure_scene(server, self.layout)

        async def connected(client: Any) -> None:
            self._connect(client)

        async def disconnected(client: Any) -> None:
            self._disconnect(client.client_id)

        server.on_client_connect(connected)
        server.on_client_disconnect(disconnected)
        self._server = server
        self._postures.start()
        return self

    def stop(self) -> None:
        """Stop the posture thread and the viser server (idempotent)."""
        self._postures.stop()
        server, self._server = self._server, None
        if server is not None:
            server.stop()
        with self._lock:
            self._hands.clear()
            for view in self._sessions.values():
                view.clients.clear()

    def __enter__(self) -> HandViewer:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        return self._server is not None

    @property
    def port(self) -> int:
        """The port viser listens on (ViewerError before :meth:`start`)."""
        return int(self._running_server().get_port())

    def url(self, host: str, session: str) -> str:
        """The viser client URL for a page loaded from ``host``: it connects on
        ``/studio/<session>``. ``host`` is a hostname (``[...]`` for IPv6)."""
        check_session(session)
        base = f"{host}:{self.port}"
        return f"http://{base}/?websocket=ws://{base}{PATH_PREFIX}{session}"

    def _running_server(self) -> Any:
        if self._server is None:
            raise ViewerError("the 3D viewer is not running (HandViewer.start() first)")
        return self._server

    # ------------------------------------------------------------------ sessions
    def _session(self, session: str) -> SessionView:
        """The session's view, created when new; evicts idle sessions beyond the cap."""
        with self._lock:
            view = self._sessions.get(session)
            if view is None:
                view = self._sessions[session] = SessionView(check_session(session))
            self._sessions.move_to_end(session)
            if len(self._sessions) > self._max_sessions:
                for name in [n for n, v in self._sessions.items() if not v.clients]:
                    if len(self._sessions) <= self._max_sessions:
                        break
                    if name != session:
                        del self._sessions[name]
            return view

    def _connect(self, client: Any) -> None:
        """A viser client arrived: bind it to the session its path names, build its hand."""
        path = connection_path(self._server, client.client_id)
        if path is None:  # gone before its first camera message was handled
            return
        configure_client(client, self.layout)
        session = session_from_path(path)
        if session is None:
            log.warning("viser client %s: no session in path %r", client.client_id, path)
            with self._lock:
                self._hands[client.client_id] = (None, ClientHand(client, self.layout))
            return
        view = self._session(session)
        hand = ClientHand(client, self.layout)
        with view.lock:
            with self._lock:
                self._hands[client.client_id] = (session, hand)
            view.clients.add(client.client_id)
            if view.frames:
                hand.set_orientations(self.layout.joint_wxyz(view.q))
            hand.show_object(view.object_view)

    def _disconnect(self, client_id: int) -> None:
        with self._lock:
            session, _hand = self._hands.pop(client_id, (None, None))
            view = self._sessions.get(session) if session is not None else None
        if view is not None:
            with view.lock:
                view.clients.discard(client_id)

    def _hands_of(self, view: SessionView) -> list[ClientHand]:
        with self._lock:
            return [self._hands[c][1] for c in view.clients if c in self._hands]

    # ------------------------------------------------------------------ postures
    def _apply(self, session: str, q: np.ndarray, t: float | None) -> int:
        """Show a validated posture on the session's clients: one batched orientation
        computation, then one update per joint frame per client inside ``atomic()``."""
        view = self._session(session)
        wxyz = self.layout.joint_wxyz(q)
        with view.lock:
            hands = self._hands_of(view)
            for hand in hands:
                hand.set_orientations(wxyz)
            view.q, view.t = q, t
            view.frames += 1
            return len(hands)

    def set_posture(self, session: str, q: Any, t: float | None = None) -> int:
        """Show posture ``q`` [rad] (20,) on every client of ``session`` now.

        Returns:
            The number of viser clients updated.

        Raises:
            ParameterError: a bad session id, or q not 20 finite numbers.
        """
        values, t = check_posture(q, t)
        view = self._session(check_session(session))
        with view.lock:
            view.received += 1
        return self._apply(session, values, t)

    def offer_posture(self, session: str, q: Any, t: float | None = None) -> None:
        """Queue posture ``q`` for ``session`` without waiting, newest wins: a posture
        still pending for that session is replaced (never applied). Validation as
        :meth:`set_posture`."""
        values, t = check_posture(q, t)
        view = self._session(check_session(session))
        with view.lock:
            view.received += 1
        self._postures.offer(session, values, t)

    def flush(self, timeout: float = 2.0) -> bool:
        """Wait until every offered posture was applied or superseded; False on timeout."""
        return self._postures.idle(timeout)

    # ------------------------------------------------------------------ objects
    def show_object(self, session: str, label: str | None) -> bool:
        """Show the object of demo grasp ``label`` where the replay places it (None: none).

        The placement is computed once per grasp (up to ~1.5 s the first time; call from a
        worker thread). A request overtaken by a newer one for the same session while its
        placement was computed is dropped.

        Returns:
            True when shown, False when superseded.

        Raises:
            ParameterError: unknown label or bad session id.
        """
        label = check_label(label)
        view = self._session(check_session(session))
        with view.lock:
            view.object_seq += 1
            seq = view.object_seq
        shown = object_view(label, self.scale) if label is not None else None
        with view.lock:
            if seq != view.object_seq:
                return False
            for hand in self._hands_of(view):
                hand.show_object(shown)
            view.object, view.object_view = label, shown
            return True

    # ------------------------------------------------------------------ state
    def state(self, session: str) -> dict[str, Any]:
        """``{"frames", "t", "q", "clients", "object", "received"}`` of a session
        (a session never seen reads as neutral, 0 frames)."""
        check_session(session)
        with self._lock:
            view = self._sessions.get(session)
        return (view or SessionView(session)).snapshot()

    def clients(self, session: str | None = None) -> int:
        """Viser clients bound to ``session`` (None: all connected clients, bound or not)."""
        with self._lock:
            if session is None:
                return len(self._hands)
            view = self._sessions.get(session)
            return 0 if view is None else len(view.clients)

    def wait_for_clients(self, session: str, count: int, timeout: float = 5.0) -> bool:
        """Poll until ``session`` has ``count`` clients; False on timeout (tests, benchmarks)."""
        deadline = time.monotonic() + timeout
        while self.clients(session) != count:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def client_hand(self, client_id: int) -> ClientHand | None:
        """The hand built for a viser client (None if unknown)."""
        with self._lock:
            entry = self._hands.get(client_id)
        return None if entry is None else entry[1]

    def client_ids(self, session: str) -> list[int]:
        """The viser client ids bound to ``session``."""
        with self._lock:
            view = self._sessions.get(session)
            return [] if view is None else sorted(view.clients)
