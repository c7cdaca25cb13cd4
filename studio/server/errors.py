"""Errors of the server layer, mapped to HTTP statuses by :mod:`studio.server.app`.

They derive from :class:`studio.errors.StudioError`, so their messages are meant for the
user, like every other error of the studio.
"""

from __future__ import annotations

from studio.errors import NotFoundError as NotFoundError
from studio.errors import StudioError


class UploadTooLargeError(StudioError):
    """A request body or uploaded file exceeds the configured limit (HTTP 413)."""

    def __init__(self, limit: int, what: str = "request body") -> None:
        self.limit = limit
        super().__init__(
            f"{what} exceeds the upload limit of {limit} bytes ({limit / 2**20:.1f} MiB)"
        )


class UploadError(StudioError, ValueError):
    """An upload is unusable as a whole (no file, unsupported format, nothing imported)."""
