"""Check a MATLAB .mat file against :class:`~studio.recordings.limits.ReadLimits` before
``scipy.io.loadmat`` spends the memory.

Two checks, both cheap next to loading:

1. Each variable's header (name, shape, class, read before its data): the longest
   dimension (its samples) and the declared bytes, of each and of all together.
2. For MATLAB 5-7.2 files, every compressed element is inflated in 1 MiB pieces and
   counted, never kept, stopping as soon as the total passes the limit. This bounds what
   cell arrays hold (a header gives only the cell grid's shape) and files whose headers
   lie. (``scipy.io.whosmat`` inflates whole variables to list them, so it is used only
   for MATLAB 4 files, which are never compressed.)
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from pathlib import Path
from typing import BinaryIO

import scipy.io

from studio.errors import FormatError
from studio.recordings.limits import ReadLimits

_CLASS_BYTES = {
    "double": 8,
    "single": 4,
    "int8": 1,
    "uint8": 1,
    "int16": 2,
    "uint16": 2,
    "int32": 4,
    "uint32": 4,
    "int64": 8,
    "uint64": 8,
    "logical": 1,
    "char": 2,
}
"""Bytes per element of each MATLAB class (cells, structs: 8, a pointer's worth)."""
MI_MATRIX = 14
MI_COMPRESSED = 15
HEADER_BYTES = 128
PIECE = 1 << 20


def variable_headers(path: Path) -> list[tuple[str, tuple[int, ...], str]]:
    """``(name, shape, class)`` of every variable, read from the headers only.

    Raises:
        FormatError: not a readable .mat file, or a v7.3 (HDF5) file.
    """
    try:
        return [(n, tuple(int(d) for d in s), c) for n, s, c in scipy.io.whosmat(str(path))]
    except NotImplementedError:
        raise FormatError(
            f"{path}: MATLAB v7.3 (HDF5) files are not supported; re-save with save(..., '-v7')"
        ) from None
    except Exception as exc:  # scipy raises ValueError, MatReadError, TypeError, OSError...
        raise FormatError(f"{path}: not a readable MATLAB .mat file ({exc})") from None


def check_mat(path: str | Path, limits: ReadLimits) -> None:
    """Refuse a .mat file whose variables would take more than ``limits`` to load.

    MATLAB 5-7.2 files are read element by element: each variable's header (class, shape,
    name) is checked before its data, and compressed data is inflated in 1 MiB pieces that
    are counted and dropped, stopping at the limit. Other files (MATLAB 4) are checked
    from ``scipy.io.whosmat``.

    Raises:
        LimitError: a variable has more samples (its longest dimension) than
            ``limits.max_samples``, or the variables declare or inflate to more than
            ``limits.max_uncompressed_bytes``; the message names the variable.
        FormatError: the file is not readable as a .mat file.
    """
    path = Path(path)
    with open(path, "rb") as fh:
        header = fh.read(HEADER_BYTES)
        if len(header) == HEADER_BYTES and header[126:128] in (b"IM", b"MI"):
            _check_v5(fh, "<" if header[126:128] == b"IM" else ">", path, limits)
            return
    total = 0
    for name, shape, cls in variable_headers(path):
        total += _check_variable(path, name, shape, _CLASS_BYTES.get(cls, 8), limits)
    limits.check_bytes(str(path), total, "its variables declare")


def _check_variable(
    path: Path, name: str, shape: tuple[int, ...], item: int, limits: ReadLimits
) -> int:
    """The declared size [bytes] of one variable, after checking it against ``limits``."""
    where = f"{path}: variable {name[:40]!r} {shape}"
    limits.check_samples(where, max(shape, default=0))
    size = math.prod(shape) * item
    limits.check_bytes(where, size, "declares")
    return size


_ITEM_BYTES = {1: 8, 2: 8, 3: 8, 4: 2, 5: 8, 6: 8, 7: 4, 8: 1, 9: 1, 10: 2, 11: 2}
_ITEM_BYTES.update({12: 4, 13: 4, 14: 8, 15: 8})
"""Bytes per element by MATLAB array class number (cell, struct, object: a pointer)."""


def _parse_matrix_header(body: bytes, order: str) -> tuple[str, tuple[int, ...], int] | None:
    """(name, shape, bytes per element) from the start of a miMATRIX element's body, or
    None when ``body`` is too short or not laid out as MATLAB writes it."""
    fields = []
    pos = 0
    for _ in range(3):  # array flags, dimensions, name
        if len(body) < pos + 8:
            return None
        first, second = struct.unpack(order + "II", body[pos : pos + 8])
        if first >> 16:  # small element: size in the upper half, data in the tag
            fields.append(body[pos + 4 : pos + 4 + (first >> 16)])
            pos += 8
            continue
        if len(body) < pos + 8 + second:
            return None
        fields.append(body[pos + 8 : pos + 8 + second])
        pos += 8 + second + (-second % 8)
    flags, dims, name = fields
    if len(flags) < 4 or len(dims) < 8 or len(dims) % 4:
        return None
    mclass = struct.unpack(order + "I", flags[:4])[0] & 0xFF
    shape = struct.unpack(order + f"{len(dims) // 4}i", dims)
    if min(shape) < 0:
        return None
    return name.decode("latin1"), tuple(shape), _ITEM_BYTES.get(mclass, 8)


def _check_v5(fh: BinaryIO, order: str, path: Path, limits: ReadLimits) -> None:
    """Walk the top-level elements of a MATLAB 5 file: headers checked, data counted."""
    declared = inflated = 0
    while len(tag := fh.read(8)) == 8:
        mdtype, nbytes = struct.unpack(order + "II", tag)
        if mdtype >> 16:  # a small element: the data sits in the tag
            continue
        if mdtype == MI_COMPRESSED:
            declared, inflated = _check_compressed(
                fh, nbytes, order, path, limits, declared, inflated
            )
            continue
        if mdtype == MI_MATRIX:
            parsed = _parse_matrix_header(fh.read(min(nbytes, 4096)), order)
            fh.seek(-min(nbytes, 4096), 1)
            if parsed is not None:
                declared += _check_variable(path, *parsed, limits)
                limits.check_bytes(str(path), declared, "its variables declare")
        fh.seek(nbytes + (-nbytes % 8), 1)


def _check_compressed(
    fh: BinaryIO,
    nbytes: int,
    order: str,
    path: Path,
    limits: ReadLimits,
    declared: int,
    inflated: int,
) -> tuple[int, int]:
    """Check one compressed variable: its header first, then what it inflates to.

    Returns:
        The running totals (declared bytes, inflated bytes) with this variable added.
    """
    inflate = zlib.decompressobj()
    left, head, checked = nbytes, b"", False
    while left > 0 and not inflate.eof:
        data = fh.read(min(left, PIECE))
        if not data:
            break  # truncated: loadmat says so
        left -= len(data)
        while data and not inflate.eof:
            try:
                out = inflate.decompress(data, PIECE)
            except zlib.error:
                fh.seek(left, 1)
                return declared, inflated  # corrupt: loadmat says so
            data = inflate.unconsumed_tail
            inflated += len(out)
            limits.check_bytes(str(path), inflated, "its compressed variables inflate to more than")
            if not checked:
                head += out[: 4096 - len(head)]
                parsed = _parse_matrix_header(head[8:], order) if len(head) >= 8 else None
                if parsed is not None or len(head) >= 4096:
                    checked = True
                    if parsed is not None:
                        declared += _check_variable(path, *parsed, limits)
                        limits.check_bytes(str(path), declared, "its variables declare")
    fh.seek(left, 1)
    return declared, inflated


def variable_names(path: str | Path) -> list[str]:
    """The names of a .mat file's variables, read from their headers only (a compressed
    variable is inflated just far enough to read its name).

    Raises:
        FormatError: not a readable .mat file, or a v7.3 (HDF5) file.
    """
    path = Path(path)
    with open(path, "rb") as fh:
        header = fh.read(HEADER_BYTES)
        if len(header) < HEADER_BYTES or header[126:128] not in (b"IM", b"MI"):
            return [name for name, _shape, _cls in variable_headers(path)]
        if header[124:126] in (b"\x00\x02", b"\x02\x00"):
            variable_headers(path)  # raises the v7.3 (HDF5) error
        order = "<" if header[126:128] == b"IM" else ">"
        size = os.fstat(fh.fileno()).st_size
        names = []
        while len(tag := fh.read(8)) == 8:
            mdtype, nbytes = struct.unpack(order + "II", tag)
            if mdtype >> 16:
                continue
            start = fh.tell()
            body = fh.read(min(nbytes, 4096))
            if mdtype == MI_COMPRESSED:
                try:
                    body = zlib.decompressobj().decompress(body, 4096)[8:]
                except zlib.error:
                    raise FormatError(f"{path}: a compressed variable is corrupt") from None
            parsed = (
                _parse_matrix_header(body, order) if mdtype in (MI_MATRIX, MI_COMPRESSED) else None
            )
            if parsed is None:
                raise FormatError(f"{path}: not a readable MATLAB .mat file (bad variable header)")
            names.append(parsed[0])
            if start + nbytes > size:
                raise FormatError(
                    f"{path}: truncated .mat file: variable {parsed[0][:40]!r} needs "
                    f"{nbytes} bytes, the file ends {size - start} bytes after its start"
                )
            fh.seek(start + nbytes + (0 if mdtype == MI_COMPRESSED else -nbytes % 8))
    return names
