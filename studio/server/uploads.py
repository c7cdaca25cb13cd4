"""Size-limited uploads: an ASGI guard on the request body and limited copies to temp files.

Two checks, so that an oversized upload is refused before it is held anywhere:

- :class:`BodyLimitMiddleware` answers 413 at once when ``Content-Length`` is over the limit,
  and counts the bytes of the body while it streams in (chunked uploads, lying headers):
  the moment the count passes the limit the request is cut off and answered 413.
- :func:`copy_upload` copies one uploaded file to disk in chunks and stops with
  :class:`~studio.server.errors.UploadTooLargeError` past the limit.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fastapi import UploadFile

from studio.recordings.dataset import safe_name
from studio.recordings.staging import STAGING_PREFIX
from studio.server.errors import UploadError, UploadTooLargeError

CHUNK = 1 << 20


class _BodyTooLarge(Exception):
    """Raised inside the app's ``receive`` when the body passes the limit."""


def _too_large_response(limit: int) -> tuple[dict, dict]:
    body = json.dumps({"error": str(UploadTooLargeError(limit)), "limit_bytes": limit}).encode()
    start = {
        "type": "http.response.start",
        "status": 413,
        "headers": [
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
        ],
    }
    return start, {"type": "http.response.body", "body": body}


class BodyLimitMiddleware:
    """Pure ASGI middleware: 413 for request bodies over ``limit`` bytes.

    Args:
        app: the wrapped ASGI app.
        limit: the largest body accepted [bytes].
    """

    def __init__(self, app, limit: int) -> None:
        self.app = app
        self.limit = int(limit)

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.limit:
            for message in _too_large_response(self.limit):
                await send(message)
            return
        state = {"count": 0, "exceeded": False, "started": False}

        async def limited_receive():
            message = await receive()
            if message["type"] == "http.request":
                state["count"] += len(message.get("body", b""))
                if state["count"] > self.limit:
                    state["exceeded"] = True
                    raise _BodyTooLarge()
            return message

        async def guarded_send(message):
            if state["exceeded"]:
                return  # whatever the app made of the cut-off body is replaced by the 413
            state["started"] = True
            await send(message)

        try:
            await self.app(scope, limited_receive, guarded_send)
        except Exception:
            if not state["exceeded"]:
                raise
        if state["exceeded"] and not state["started"]:
            for message in _too_large_response(self.limit):
                await send(message)


def upload_name(upload: UploadFile, default: str = "upload") -> str:
    """The sanitised base name of an uploaded file (letters, digits, ``._-``)."""
    raw = (upload.filename or "").replace("\\", "/").rsplit("/", 1)[-1]
    return safe_name(raw, default)


def copy_upload(upload: UploadFile, folder: Path, limit: int, default: str = "upload") -> Path:
    """Copy an uploaded file into ``folder`` under its sanitised name, at most ``limit`` bytes.

    Raises:
        UploadTooLargeError: the file is larger than ``limit``.
        UploadError: the file is empty.
    """
    name = upload_name(upload, default)
    dest = Path(folder) / name
    count = 0
    with open(dest, "wb") as out:
        while chunk := upload.file.read(CHUNK):
            count += len(chunk)
            if count > limit:
                raise UploadTooLargeError(limit, f"uploaded file {name!r}")
            out.write(chunk)
    if count == 0:
        raise UploadError(f"{name}: empty file")
    return dest


@contextmanager
def workspace(parent: Path) -> Iterator[Path]:
    """A hidden temporary folder inside ``parent`` (same file system: renames are atomic).

    ``load_dataset`` reads only ``parent/*.mcap``, so the folder never shows as data; it is
    removed however the block ends, and at start-up after a crash
    (:func:`studio.recordings.staging.clean_leftovers`).
    """
    path = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=parent))
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)
