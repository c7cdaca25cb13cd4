"""Who may talk to the server: trusted host names, same-origin writes, an access token.

- **Host** (DNS rebinding): every request and WebSocket must name one of the allowed hosts
  in its ``Host`` header (the loopback names by default: ``localhost``, ``127.0.0.1``,
  ``[::1]``; ``studio serve --allowed-host NAME`` adds more). A page on another site whose
  name was made to resolve to this machine sends its own name and is refused (400).
- **Origin** (cross-site requests): a state-changing request (POST, PUT, PATCH, DELETE, a
  multipart form included) and every WebSocket that carries an ``Origin`` (browsers always
  send one for these) must come from an allowed host; ``Sec-Fetch-Site: cross-site`` is
  refused too (403). Programs that send no ``Origin`` (curl, scripts) are not browsers
  acting for another site and pass.
- **Token**: when the server listens beyond this machine (``--host`` not a loopback
  address) a token is required: ``Authorization: Bearer TOKEN``, ``?token=TOKEN`` (the page
  URL printed at start; the page then keeps it in a same-site cookie) or the cookie (401).
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import secrets
from collections.abc import Iterable
from dataclasses import dataclass, field
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "::1")
TOKEN_COOKIE = "studio-token"
UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


def is_loopback(host: str) -> bool:
    """Whether a listening address or host name stays on this machine."""
    host = host.strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def new_token() -> str:
    return secrets.token_urlsafe(24)


def host_name(value: str) -> str:
    """The host part of a ``Host`` header or URL netloc, lower case, without port/brackets."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


@dataclass(frozen=True)
class AccessPolicy:
    """What the middleware lets through.

    Attributes:
        allowed_hosts: host names (no ports) a request may address.
        token: the access token, or None when none is required.
    """

    allowed_hosts: frozenset[str] = field(default_factory=lambda: frozenset(LOOPBACK_HOSTS))
    token: str | None = None

    @classmethod
    def for_listening(
        cls, host: str, extra_hosts: Iterable[str] = (), token: str | None = None
    ) -> AccessPolicy:
        """The policy of a server listening on ``host``: loopback names, the listening
        address itself (unless a wildcard), ``extra_hosts``; a token unless loopback."""
        hosts = set(LOOPBACK_HOSTS) | {host_name(h) for h in extra_hosts if h.strip()}
        if host not in ("0.0.0.0", "::", ""):
            hosts.add(host_name(host))
        if not is_loopback(host) and token is None:
            token = new_token()
        return cls(frozenset(hosts), token)

    def host_allowed(self, host_header: str | None) -> bool:
        return host_header is not None and host_name(host_header) in self.allowed_hosts

    def origin_allowed(self, origin: str) -> bool:
        parts = urlsplit(origin)
        return parts.scheme in ("http", "https") and host_name(parts.netloc) in self.allowed_hosts

    def token_ok(self, headers: dict[str, str], query: str) -> bool:
        if self.token is None:
            return True
        offered = []
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            offered.append(auth[7:].strip())
        offered += parse_qs(query).get("token", [])
        cookie = SimpleCookie()
        try:
            cookie.load(headers.get("cookie", ""))
        except Exception:  # noqa: BLE001 - a malformed cookie header offers no token
            pass
        if TOKEN_COOKIE in cookie:
            offered.append(cookie[TOKEN_COOKIE].value)
        return any(hmac.compare_digest(o.encode(), self.token.encode()) for o in offered)

    def websocket_refusal(self, headers: dict[str, str], path: str) -> str | None:
        """Why a WebSocket with these headers (lower-case names) and request path must be
        refused, or None: the 3D viewer's port applies the same rules as the page's."""
        raw = [(k.encode("latin-1"), v.encode("latin-1")) for k, v in headers.items()]
        query = path.partition("?")[2].encode("latin-1")
        refused = self.refusal({"type": "websocket", "headers": raw, "query_string": query})
        return None if refused is None else refused[1]

    def refusal(self, scope: dict[str, Any]) -> tuple[int, str] | None:
        """(status, message) when the request must be refused, else None."""
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host")
        if not self.host_allowed(host):
            return 400, (
                f"host {str(host)[:80]!r} is not one this server answers to; allowed: "
                f"{', '.join(sorted(self.allowed_hosts))} (studio serve --allowed-host NAME "
                "adds one)"
            )
        writes = scope["type"] == "websocket" or scope.get("method", "GET") in UNSAFE_METHODS
        if writes:
            origin = headers.get("origin")
            if origin is not None and not self.origin_allowed(origin):
                return 403, f"cross-site request refused (Origin {origin[:80]!r})"
            if headers.get("sec-fetch-site") == "cross-site":
                return 403, "cross-site request refused (Sec-Fetch-Site: cross-site)"
        if not self.token_ok(headers, scope.get("query_string", b"").decode("latin-1")):
            return 401, "this server needs its access token (the URL printed at start-up)"
        return None


class AccessMiddleware:
    """ASGI middleware applying an :class:`AccessPolicy` to HTTP requests and WebSockets."""

    def __init__(self, app: Any, policy: AccessPolicy) -> None:
        self.app = app
        self.policy = policy

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        refused = self.policy.refusal(scope)
        if refused is None:
            if scope["type"] == "http" and self.policy.token is not None:
                send = self._keep_token(scope, send)
            await self.app(scope, receive, send)
            return
        status, message = refused
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": message[:120]})
            return
        body = json.dumps({"error": message}).encode()
        await send(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})

    def _keep_token(self, scope: dict[str, Any], send: Any) -> Any:
        """A page opened with ``?token=`` keeps the token as a same-site cookie."""
        if "token=" not in scope.get("query_string", b"").decode("latin-1"):
            return send
        cookie = (f"{TOKEN_COOKIE}={self.policy.token}; Path=/; HttpOnly; SameSite=Strict").encode()

        async def send_with_cookie(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message["headers"], (b"set-cookie", cookie)]}
            await send(message)

        return send_with_cookie
