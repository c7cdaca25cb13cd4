"""The read-limit options shared by ``studio import``, ``info`` and ``classify``.

``--max-uncompressed-mb`` and ``--max-samples`` raise (or lower) the limits of
:class:`~studio.recordings.limits.ReadLimits`; ``studio.cli.main`` applies them to every
read of the command (:func:`~studio.recordings.limits.use_limits`).
"""

from __future__ import annotations

import argparse

from studio.errors import ParameterError
from studio.recordings.limits import DEFAULT_MAX_SAMPLES, DEFAULT_MAX_UNCOMPRESSED, MIB, ReadLimits


def add_limit_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--max-uncompressed-mb`` [MiB] and ``--max-samples`` to a command's parser."""
    parser.add_argument(
        "--max-uncompressed-mb",
        type=float,
        default=None,
        metavar="MB",
        help="largest size one file may decompress to [MiB] (default "
        f"{DEFAULT_MAX_UNCOMPRESSED // MIB}); checked before decompressing",
    )
    parser.add_argument(
        "--max-samples",
        type=int,
        default=None,
        metavar="N",
        help=f"most samples one file may hold (default {DEFAULT_MAX_SAMPLES})",
    )


def limits_from_args(args: argparse.Namespace) -> ReadLimits | None:
    """The limits the options ask for, or None when the command has no such options.

    Raises:
        ParameterError: a limit that is not positive.
    """
    mb = getattr(args, "max_uncompressed_mb", None)
    samples = getattr(args, "max_samples", None)
    if not hasattr(args, "max_samples"):
        return None
    if mb is not None and not mb > 0:
        raise ParameterError(f"--max-uncompressed-mb must be > 0, got {mb}")
    if samples is not None and samples <= 0:
        raise ParameterError(f"--max-samples must be > 0, got {samples}")
    return ReadLimits(
        max_uncompressed_bytes=DEFAULT_MAX_UNCOMPRESSED if mb is None else int(mb * MIB),
        max_samples=DEFAULT_MAX_SAMPLES if samples is None else samples,
    )
