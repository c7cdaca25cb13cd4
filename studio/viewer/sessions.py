"""Viewer sessions: which viser clients show which browser tab's hand, and its newest state.

A session id is the page's ``studio-session`` (the rule of :mod:`studio.session_ids`); a
viser client names it in its websocket path
``/studio/<session>``. A client without a path belongs to :data:`DEFAULT_SESSION`.

Units: ``q`` joint angles [rad], shape (20,) in :data:`studio.hand.joints.JOINT_NAMES`
order; ``t`` the page's playback abscissa (recorded as sent).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from studio.errors import ParameterError
from studio.hand.joints import N_JOINTS
from studio.session_ids import DEFAULT_SESSION, check_session, valid_session

__all__ = ["DEFAULT_SESSION", "check_session", "valid_session"]  # re-exported for the viewer

PATH_PREFIX = "/studio/"
"""Websocket path prefix of a viser client bound to a session: ``/studio/<session>``."""


def session_from_path(path: str | None) -> str | None:
    """The session a viser client asked for through its websocket request path.

    Args:
        path: request path with optional query, e.g. ``"/studio/abc"`` or ``"/"``.

    Returns:
        ``"abc"`` for ``/studio/abc`` (a trailing ``/`` is allowed), :data:`DEFAULT_SESSION`
        for a client without a session path (``/``, ``""``), None for a malformed one
        (``/studio/`` with a bad id, or any other path): such a client stays unbound.
    """
    if path is None:
        return None
    bare = path.split("?", 1)[0].split("#", 1)[0]
    if bare in ("", "/"):
        return DEFAULT_SESSION
    if not bare.startswith(PATH_PREFIX):
        return None
    session = bare[len(PATH_PREFIX) :]
    session = session[:-1] if session.endswith("/") else session
    return session if valid_session(session) else None


def check_posture(q: Any, t: Any = None) -> tuple[np.ndarray, float | None]:
    """Validate a posture message's values.

    Args:
        q: 20 joint angles [rad] (any sequence of numbers).
        t: playback abscissa, a finite number or None.

    Returns:
        ``q`` as a read-only float array (20,), and ``t`` as a float (or None).

    Raises:
        ParameterError: wrong length, non-numeric, NaN or infinite values.
    """
    if isinstance(q, (str, bytes, dict)) or not hasattr(q, "__len__"):
        raise ParameterError(f"q must be a list of {N_JOINTS} joint angles [rad]")
    if len(q) != N_JOINTS:
        raise ParameterError(f"q must have {N_JOINTS} joint angles [rad], got {len(q)}")
    for k, v in enumerate(q):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.number)):
            shown = "null" if v is None else type(v).__name__
            raise ParameterError(f"q[{k}] must be a number [rad], got {shown}")
    try:
        values = np.array(q, dtype=float)
    except (OverflowError, ValueError) as exc:  # e.g. an integer of 400 digits
        raise ParameterError(f"q must hold {N_JOINTS} floating-point numbers [rad]: {exc}") from exc
    if values.shape != (N_JOINTS,):
        raise ParameterError(f"q must be a flat list of {N_JOINTS} numbers, got {values.shape}")
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise ParameterError(f"q holds NaN/inf at index {int(bad[0])} ({bad.size} value(s))")
    if t is not None:
        if isinstance(t, bool) or not isinstance(t, (int, float, np.number)):
            raise ParameterError(f"t must be a number, got {type(t).__name__}")
        try:
            t = float(t)
        except OverflowError as exc:
            raise ParameterError(f"t is too large: {exc}") from exc
        if not np.isfinite(t):
            raise ParameterError(f"t must be finite, got {t}")
    values.setflags(write=False)
    return values, t


@dataclass
class SessionView:
    """What one session's viewer clients show.

    Attributes:
        name: the session id.
        q: newest applied posture [rad], (20,) (neutral until one arrives).
        t: its playback abscissa (None until one arrives).
        frames: postures applied so far.
        received: postures received (applied, or superseded by a newer one first).
        object: label of the demo grasp whose object is shown (None: no object).
        object_view: that object's placed primitives (an ObjectView, or None).
        clients: viser client ids bound to this session.
        object_seq: number of the newest object request (a viewer-wide counter); a slow
            placement overtaken by a newer request is dropped.
        lock: guards ``q``, ``t``, ``frames``, ``object*`` and the session's client scenes;
            held during viser calls. ``clients`` is guarded by the viewer's table lock and
            ``received`` by a lock of its own (:meth:`note_received`), so neither waits on
            viser work.
    """

    name: str
    q: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))
    t: float | None = None
    frames: int = 0
    received: int = 0
    object: str | None = None
    object_view: Any = None
    clients: set[int] = field(default_factory=set)
    object_seq: int = 0
    lock: threading.RLock = field(default_factory=threading.RLock, repr=False)
    _tally: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def note_received(self) -> None:
        """Count one received posture; never waits on :attr:`lock` (event-loop safe)."""
        with self._tally:
            self.received += 1

    def snapshot(self) -> dict[str, Any]:
        """The JSON-ready state: ``frames``, ``t``, ``q`` (list), ``clients`` (count),
        ``object``, ``received``."""
        with self.lock:
            return {
                "frames": self.frames,
                "t": self.t,
                "q": [float(v) for v in self.q],
                "clients": len(self.clients),
                "object": self.object,
                "received": self.received,
            }
