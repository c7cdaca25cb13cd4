"""Builders of hostile and broken input files for the limit, corpus and crash tests.

Everything is generated here from code: decompression bombs (an MCAP zstd / lz4 chunk, a
compressed .mat variable, a cell array), files that lie about their sizes, deep and huge
sensor maps, NaN and wrong types in .mat files, truncations.
"""

from __future__ import annotations

import io
import json
import struct
from pathlib import Path

import lz4.frame
import numpy as np
import scipy.io
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Chunk

from studio.recordings.mcap_io import MCAP_MAGIC, write_recording
from studio.recordings.recording import Recording

MIB = 2**20
GIB = 2**30


def _zeros_zstd(size: int) -> bytes:
    """``size`` zero bytes, zstd-compressed in 1 MiB pieces (never held whole)."""
    comp = zstandard.ZstdCompressor(level=3).compressobj()
    zero = bytes(MIB)
    parts = [comp.compress(zero) for _ in range(size // MIB)]
    parts.append(comp.flush())
    return b"".join(parts)


def mcap_with_chunk(data: bytes, compression: str, declared: int) -> bytes:
    """An MCAP file of one chunk holding ``data`` and declaring ``declared`` bytes."""
    builder = RecordBuilder()
    Chunk(
        compression=compression,
        data=data,
        message_end_time=0,
        message_start_time=0,
        uncompressed_crc=0,
        uncompressed_size=declared,
    ).write(builder)
    return MCAP_MAGIC + builder.end() + MCAP_MAGIC


_BOMB_CACHE: dict[tuple, bytes] = {}


def zstd_bomb(size: int = GIB, declared: int | None = None) -> bytes:
    """A ~32 KB MCAP whose zstd chunk expands to ``size`` bytes and declares ``declared``
    (default: honestly ``size``)."""
    key = ("zstd", size, declared)
    if key not in _BOMB_CACHE:
        _BOMB_CACHE[key] = mcap_with_chunk(
            _zeros_zstd(size), "zstd", size if declared is None else declared
        )
    return _BOMB_CACHE[key]


def lz4_bomb(size: int = 256 * MIB, declared: int | None = None) -> bytes:
    """An MCAP whose lz4 chunk expands to ``size`` bytes, declaring ``declared``."""
    key = ("lz4", size, declared)
    if key not in _BOMB_CACHE:
        comp = lz4.frame.LZ4FrameCompressor()
        zero = bytes(MIB)
        data = comp.begin() + b"".join(comp.compress(zero) for _ in range(size // MIB))
        data += comp.flush()
        _BOMB_CACHE[key] = mcap_with_chunk(data, "lz4", size if declared is None else declared)
    return _BOMB_CACHE[key]


def mat_bytes(variables: dict, compress: bool = True, fmt: str = "5") -> bytes:
    """A .mat file's bytes (``scipy.io.savemat``)."""
    buf = io.BytesIO()
    scipy.io.savemat(buf, variables, do_compression=compress, format=fmt)
    return buf.getvalue()


def ninapro_vars(n: int = 60, channels: int = 22) -> dict:
    """Variables of a small valid NinaPro file: 2 movements x 1 repetition, rest between."""
    rng = np.random.default_rng(0)
    stim = np.zeros((n, 1))
    rep = np.zeros((n, 1))
    stim[5:25], rep[5:25] = 1, 1
    stim[35:55], rep[35:55] = 2, 1
    return {
        "glove": rng.uniform(50, 200, (n, channels)),
        "restimulus": stim,
        "rerepetition": rep,
        "subject": np.array([[1]]),
        "exercise": np.array([[1]]),
    }


def _ninapro_rest() -> bytes:
    """The elements of NinaPro's label variables, to append after a crafted 'glove'."""
    rest = {k: v for k, v in ninapro_vars().items() if k != "glove"}
    return mat_bytes(rest)[128:]


def mat_with_dims(rows: int, cols: int = 22) -> bytes:
    """An uncompressed v5 NinaPro-like .mat whose 'glove' header claims (rows, cols)
    doubles but holds only a few bytes (a header that lies)."""
    good = mat_bytes({"glove": np.zeros((2, 22))}, compress=False)
    old = struct.pack("<ii", 2, 22)
    assert good.count(old) == 1
    return good.replace(old, struct.pack("<ii", rows, cols)) + _ninapro_rest()


def mat_zlib_bomb(size: int = 512 * MIB, name: str = "x") -> bytes:
    """A v5 .mat whose compressed variable ``name``, a (1, size) uint8 vector of zeros,
    inflates to ``size`` bytes (built in 1 MiB pieces, never held whole); named
    ``"glove"``, NinaPro's label variables follow it."""
    import zlib

    # a miMATRIX element: [tag][array flags][dims][name][data]; rebuild it for `size` zeros
    flags = struct.pack("<IIII", 6, 8, 9, 0)  # miUINT32 x 2: class uint8 (9)
    dims = struct.pack("<IIii", 5, 8, 1, size)  # miINT32 x 2
    label = name.encode()
    name_el = struct.pack("<II", 1, len(label)) + label + bytes(-len(label) % 8)  # miINT8
    data_tag = struct.pack("<II", 2, size)  # miUINT8, size bytes
    body_len = len(flags) + len(dims) + len(name_el) + len(data_tag) + size + (-size % 8)
    comp = zlib.compressobj()
    head = struct.pack("<II", 14, body_len) + flags + dims + name_el + data_tag
    parts = [comp.compress(head)]
    zero = bytes(MIB)
    for _ in range(size // MIB):
        parts.append(comp.compress(zero))
    parts.append(comp.compress(bytes(-size % 8)) + comp.flush())
    payload = b"".join(parts)
    header = mat_bytes({"y": np.zeros(1)}, compress=False)[:128]
    out = header + struct.pack("<II", 15, len(payload)) + payload
    return out + _ninapro_rest() if name == "glove" else out


def deep_json(depth: int) -> bytes:
    """A sensor map nested ``depth`` lists deep inside ``extra``."""
    inner = "[" * depth + "]" * depth
    return (
        '{"name": "deep", "time": {"sample_rate": 100}, "channels": [{"column": 0}], '
        f'"extra": {{"x": {inner}}}}}'
    ).encode()


def wide_map(n_channels: int) -> bytes:
    """A sensor map of ``n_channels`` raw channels (compact JSON)."""
    doc = {
        "name": "wide",
        "time": {"sample_rate": 100},
        "channels": [{"column": i} for i in range(n_channels)],
    }
    return json.dumps(doc, separators=(",", ":")).encode()


def good_mcap(rec: Recording, folder: Path, name: str = "good.mcap") -> bytes:
    """The bytes of ``rec`` written as a studio MCAP file (no fingertip frames)."""
    path = write_recording(folder / name, rec, frames_fn=None)
    return path.read_bytes()


def studio_mcap(
    rec: Recording,
    bodies: list[bytes] | None = None,
    meta: dict[str, str | None] | None = None,
    calibration: str | None = None,
) -> bytes:
    """An MCAP laid out as the studio writes it, with its parts replaced.

    Args:
        rec: the recording whose messages and metadata are the starting point.
        bodies: the ``/hand/joint_states`` message bodies (default: ``rec``'s).
        meta: entries of the ``studio.recording`` metadata to replace (None: remove the
            entry); ``{"": None}`` leaves the whole record out.
        calibration: the ``studio.calibration`` JSON text (default ``"{}"``).
    """
    from mcap.writer import CompressionType, Writer

    from studio.recordings.mcap_schemas import FORMAT_VERSION, TOPIC_JOINTS, schema_bytes

    if bodies is None:
        bodies = [
            json.dumps(
                {
                    "sample_time": float(t),
                    "joints": [
                        {"name": n, "position": float(v)}
                        for n, v in zip(rec.joint_names, q, strict=True)
                    ],
                }
            ).encode()
            for t, q in zip(rec.t, rec.q, strict=True)
        ]
    buf = io.BytesIO()
    writer = Writer(buf, compression=CompressionType.ZSTD)
    writer.start()
    sid = writer.register_schema(
        name="foxglove.JointStates",
        encoding="jsonschema",
        data=schema_bytes("foxglove.JointStates"),
    )
    cid = writer.register_channel(topic=TOPIC_JOINTS, message_encoding="json", schema_id=sid)
    for k, body in enumerate(bodies):
        writer.add_message(cid, k * 1000, body, k * 1000, k)
    fields = {k: json.dumps(v) for k, v in rec.metadata().items()}
    fields["joint_names"] = json.dumps(list(rec.joint_names))
    fields["sensor_names"] = json.dumps(None)
    fields["format_version"] = FORMAT_VERSION
    meta = meta or {}
    if "" not in meta:
        for key, value in meta.items():
            if value is None:
                fields.pop(key, None)
            else:
                fields[key] = value
        writer.add_metadata("studio.recording", fields)
    writer.add_metadata("studio.calibration", {"json": calibration or "{}"})
    writer.finish()
    return buf.getvalue()
