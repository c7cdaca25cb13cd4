"""One exception root for the whole package.

Every error the studio raises on purpose derives from :class:`StudioError`, so a caller
(the command line, the server) can catch exactly the errors that carry a message meant
for a user. Messages say what was wrong and, where there is a fixed set, list the valid
choices.
"""

from __future__ import annotations

from collections.abc import Iterable


class StudioError(Exception):
    """Root of every error raised on purpose by the studio."""


class RecordingError(StudioError, ValueError):
    """A recording's arrays or metadata are invalid (shape, NaN, time order)."""


class FormatError(StudioError, ValueError):
    """A file cannot be read: unreadable, truncated, empty, or not the expected layout."""


class SensorMapError(StudioError, ValueError):
    """A sensor map or glove calibration names unknown joints or columns, or is malformed."""


class HandModelError(StudioError, ValueError):
    """The hand specification or a kinematics request is invalid."""


class ParameterError(StudioError, ValueError):
    """A model or algorithm parameter is out of range."""


class NotFittedError(StudioError, RuntimeError):
    """A model was used before ``fit`` was called."""


SHOWN_CHOICES = 10
"""How many valid names an error lists at most."""
_HOW_TO_LIST = {
    "recording": "; GET /api/recordings or 'studio info' lists them",
    "session": "; GET /api/sessions lists them",
}


class NotFoundError(StudioError, LookupError):
    """An unknown recording id, grasp label or session name; ``valid`` lists the known ones.

    Args:
        kind: what was looked up (``"recording"``, ``"grasp"``).
        key: the id or label asked for.
        valid: the ids or labels that exist (the first few are kept in ``valid`` and
            shown, with how to list them all).
    """

    def __init__(self, kind: str, key: str, valid: Iterable[str]) -> None:
        self.kind = kind
        self.key = key
        known = sorted(valid)
        self.valid = known[:SHOWN_CHOICES]
        shown = choices(self.valid) or "none"
        if len(known) > SHOWN_CHOICES:
            shown += f" ... ({len(known)} in all{_HOW_TO_LIST.get(kind, '')})"
        super().__init__(f"unknown {kind} {str(key)[:80]!r}; valid: {shown}")


def choices(values: Iterable[object]) -> str:
    """Format valid choices for an error message: ``'a', 'b', 'c'``."""
    return ", ".join(repr(v) for v in values)


class LimitError(FormatError):
    """A file or document is larger than a declared limit (uncompressed bytes, samples,
    map size, channels, nesting depth); the message names the limit and how to raise it."""
