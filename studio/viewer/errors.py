"""Errors of the 3D viewer. Bad input (a posture of the wrong shape, an unknown object)
raises :class:`studio.errors.ParameterError`; :class:`ViewerError` is for the viewer itself
(not started, or a viser release whose internals this package can no longer read)."""

from __future__ import annotations

from studio.errors import StudioError


class ViewerError(StudioError, RuntimeError):
    """The viewer cannot do what was asked (not running, or viser changed underneath)."""
