"""Session ids: one rule for the REST API (``studio-session`` header or cookie) and the 3D
viewer (``/studio/<session>`` websocket paths).

A session id is 1-64 letters, digits, ``_`` or ``-``; requests that name none share
:data:`DEFAULT_SESSION`.
"""

from __future__ import annotations

import re

from studio.errors import ParameterError

DEFAULT_SESSION = "shared"
"""The session of requests and viewer clients that name none (the shared library)."""
SESSION_RE = re.compile(r"[A-Za-z0-9_-]{1,64}")


def valid_session(session: object) -> bool:
    """True for a well-formed session id (1-64 letters, digits, ``_`` or ``-``)."""
    return isinstance(session, str) and SESSION_RE.fullmatch(session) is not None


def check_session(session: object, what: str = "session") -> str:
    """The session id itself, or ParameterError naming the rule (``what`` names the field)."""
    if not valid_session(session):
        shown = repr(session)[:80]
        raise ParameterError(f"{what} must be 1-64 letters, digits, '_' or '-', got {shown}")
    return str(session)
