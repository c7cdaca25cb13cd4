"""Declared limits on what reading one file may cost, checked before the memory is spent.

A compressed file (an MCAP chunk, a compressed .mat variable) says how large it becomes;
readers compare that with :class:`ReadLimits` *before* decompressing, and decompress with a
bound so that a file that lies about its size is cut off at the limit. The server ties the
limits to its upload limit (:meth:`ReadLimits.for_upload`); the command line takes
``--max-uncompressed-mb`` and ``--max-samples`` (:mod:`studio.cli.limits`).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass

from studio.errors import LimitError, ParameterError

MIB = 2**20
DEFAULT_UPLOAD_BYTES = 20 * MIB
"""The server's default upload limit [bytes] (``studio serve --max-upload-mb 20``)."""
UNCOMPRESSED_FACTOR = 16
"""Uncompressed bytes allowed per byte of the upload limit. The studio's own MCAP files
expand about 6.5x; 16x leaves room and still refuses a bomb (a 32 KB file that claims 1 GiB)."""
DEFAULT_MAX_UNCOMPRESSED = UNCOMPRESSED_FACTOR * DEFAULT_UPLOAD_BYTES
"""320 MiB: what one file may decompress to [bytes] by default."""
DEFAULT_MAX_SAMPLES = 2_000_000
"""Samples (rows) one file may hold by default: 5.5 h at 100 Hz."""
CLI_HINT = "; raise it with --max-uncompressed-mb / --max-samples (studio import, info, classify)"


@dataclass(frozen=True)
class ReadLimits:
    """What reading one file may cost.

    Attributes:
        max_uncompressed_bytes: total size [bytes] the file's compressed parts may expand
            to (all MCAP chunks, all .mat variables together).
        max_samples: samples (time steps, rows) one file may hold.
        hint: appended to every refusal: how to raise the limit where the reader runs.
    """

    max_uncompressed_bytes: int = DEFAULT_MAX_UNCOMPRESSED
    max_samples: int = DEFAULT_MAX_SAMPLES
    hint: str = CLI_HINT

    def __post_init__(self) -> None:
        if not (isinstance(self.max_uncompressed_bytes, int) and self.max_uncompressed_bytes > 0):
            raise ParameterError(
                f"the uncompressed-size limit must be a positive number of bytes, "
                f"got {self.max_uncompressed_bytes!r}"
            )
        if not (isinstance(self.max_samples, int) and self.max_samples > 0):
            raise ParameterError(
                f"the samples limit must be a positive whole number, got {self.max_samples!r}"
            )

    @classmethod
    def for_upload(cls, upload_limit_bytes: int) -> ReadLimits:
        """The server's limits: uncompressed at most :data:`UNCOMPRESSED_FACTOR` x the upload
        limit [bytes], samples :data:`DEFAULT_MAX_SAMPLES`."""
        return cls(
            max_uncompressed_bytes=UNCOMPRESSED_FACTOR * max(int(upload_limit_bytes), 1),
            hint=f"; the server allows {UNCOMPRESSED_FACTOR} x its upload limit "
            "(studio serve --max-upload-mb)",
        )

    def check_bytes(self, where: str, size: int, what: str = "decompresses to") -> None:
        """LimitError when ``size`` [bytes] is over the uncompressed limit."""
        if size > self.max_uncompressed_bytes:
            raise LimitError(
                f"{where}: {what} {_mib(size)}, over the limit of "
                f"{_mib(self.max_uncompressed_bytes)} uncompressed{self.hint}"
            )

    def check_samples(self, where: str, n: int) -> None:
        """LimitError when ``n`` samples are over the samples limit."""
        if n > self.max_samples:
            raise LimitError(
                f"{where}: {n} samples, over the limit of {self.max_samples} samples per "
                f"file{self.hint}"
            )


DEFAULT_LIMITS = ReadLimits()
_CURRENT: ContextVar[ReadLimits] = ContextVar("studio_read_limits", default=DEFAULT_LIMITS)


def current_limits() -> ReadLimits:
    """The limits a reader called without ``limits`` applies: those of the enclosing
    :func:`use_limits` block (the command line's options), else :data:`DEFAULT_LIMITS`."""
    return _CURRENT.get()


@contextmanager
def use_limits(limits: ReadLimits) -> Iterator[ReadLimits]:
    """Apply ``limits`` to every read in the block that is not given its own."""
    token = _CURRENT.set(limits)
    try:
        yield limits
    finally:
        _CURRENT.reset(token)


def _mib(n: int) -> str:
    return f"{n} bytes ({n / MIB:.1f} MiB)"
