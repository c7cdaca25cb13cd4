"""Recordings in MCAP: one recording per file.

Layout of a file written by :func:`write_recording`:

- ``/hand/joint_states`` (``foxglove.JointStates``, JSON): joint angles [rad] per sample,
  with the exact sample time in ``sample_time`` [s];
- ``/tf`` (``foxglove.FrameTransforms``, JSON): each fingertip frame in the hand base frame
  ``hand_base``, at most 30 Hz (positions rounded to 10 um and quaternions to 1e-6, display
  only: they are recomputed from the joint angles, never read back);
- ``/glove/raw`` (``studio.GloveSamples``, JSON): raw glove channels, if the recording has them;
- metadata ``studio.recording`` (label, subject, demo_index, glove, source, hand_scale,
  joint_names, sensor_names, measured_joints as JSON strings), ``studio.calibration`` and
  ``studio.extra``. A file without ``measured_joints`` (written before it was stored) loads
  with every joint measured.

Message log times are nanoseconds since the first sample. Reading back gives identical
arrays and metadata (JSON floats round-trip exactly).
"""

from __future__ import annotations

import io
import json
import os
import struct
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path

import lz4.frame  # type: ignore[import-untyped]
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from studio.atomic import atomic_write
from studio.errors import FormatError, RecordingError, StudioError
from studio.recordings.limits import ReadLimits, current_limits
from studio.recordings.mcap_schemas import (
    FORMAT_VERSION,
    TOPIC_FRAMES,
    TOPIC_GLOVE,
    TOPIC_JOINTS,
    schema_bytes,
)
from studio.recordings.recording import Recording

MCAP_MAGIC = b"\x89MCAP0\r\n"
BASE_FRAME = "hand_base"

FramesFn = Callable[[Recording], tuple[np.ndarray, np.ndarray]]


def default_tip_frames(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Fingertip positions (5, n, 3) [m] and orientations (5, n, 4) xyzw of a recording."""
    from studio.hand.kinematics import HandKinematics
    from studio.hand.quaternions import xyzw_from_wxyz

    frames = HandKinematics(scale=rec.hand_scale).tip_frames(rec.joint_angles())
    return frames.positions, xyzw_from_wxyz(frames.wxyz)


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _frame_stride(rec: Recording, max_rate_hz: float) -> int:
    """Write every k-th fingertip frame so that frames come at most at ``max_rate_hz``."""
    return max(1, int(np.ceil(rec.sample_rate / max_rate_hz - 1e-9)))


def _write(stream, rec: Recording, frames_fn: FramesFn | None, frames_rate_hz: float) -> None:
    from studio import __version__
    from studio.hand.joints import FINGERS

    writer = Writer(stream, compression=CompressionType.ZSTD)
    writer.start(profile="", library=f"grasp-studio/{__version__}")
    ids = {}
    for topic, schema in (
        (TOPIC_JOINTS, "foxglove.JointStates"),
        (TOPIC_FRAMES, "foxglove.FrameTransforms"),
        (TOPIC_GLOVE, "studio.GloveSamples"),
    ):
        if topic == TOPIC_GLOVE and rec.raw is None:
            continue
        if topic == TOPIC_FRAMES and frames_fn is None:
            continue
        sid = writer.register_schema(name=schema, encoding="jsonschema", data=schema_bytes(schema))
        ids[topic] = writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)

    log_ns = np.round((rec.t - rec.t[0]) * 1e9).astype(np.int64)
    frames = frames_fn(rec) if frames_fn is not None else None
    if frames is not None:
        pos = np.round(frames[0], 5).tolist()
        quat = np.round(frames[1], 6).tolist()
    stride = _frame_stride(rec, frames_rate_hz)
    t_list, q_list = rec.t.tolist(), rec.q.tolist()
    raw_list = rec.raw.tolist() if rec.raw is not None else None
    for k in range(rec.n_samples):  # one message per sample: the file format needs it
        ns = int(log_ns[k])
        stamp = _stamp(ns)
        joints = [
            {"name": n, "position": v} for n, v in zip(rec.joint_names, q_list[k], strict=True)
        ]
        msg = {"timestamp": stamp, "joints": joints, "sample_time": t_list[k]}
        writer.add_message(ids[TOPIC_JOINTS], ns, json.dumps(msg).encode(), ns, k)
        if raw_list is not None:
            g = {"timestamp": stamp, "sample_time": t_list[k], "values": raw_list[k]}
            writer.add_message(ids[TOPIC_GLOVE], ns, json.dumps(g).encode(), ns, k)
        if frames is not None and k % stride == 0:
            tfs = [
                {
                    "timestamp": stamp,
                    "parent_frame_id": BASE_FRAME,
                    "child_frame_id": f"{finger}_tip",
                    "translation": dict(zip("xyz", pos[f][k], strict=True)),
                    "rotation": dict(zip("xyzw", quat[f][k], strict=True)),
                }
                for f, finger in enumerate(FINGERS)
            ]
            writer.add_message(
                ids[TOPIC_FRAMES], ns, json.dumps({"transforms": tfs}).encode(), ns, k
            )
    meta = {k: json.dumps(v) for k, v in rec.metadata().items()}
    meta["joint_names"] = json.dumps(list(rec.joint_names))
    meta["sensor_names"] = json.dumps(None if rec.sensor_names is None else list(rec.sensor_names))
    measured = rec.measured_joints
    meta["measured_joints"] = json.dumps(None if measured is None else list(measured))
    meta["format_version"] = FORMAT_VERSION
    writer.add_metadata("studio.recording", meta)
    writer.add_metadata("studio.calibration", {"json": json.dumps(rec.calibration, sort_keys=True)})
    writer.add_metadata("studio.extra", {"json": json.dumps(rec.extra, sort_keys=True)})
    writer.finish()


def write_recording(
    path: str | Path,
    rec: Recording,
    frames_fn: FramesFn | None = default_tip_frames,
    frames_rate_hz: float = 30.0,
) -> Path:
    """Write one recording atomically (temporary file in the same folder, then rename).

    Args:
        path: destination ``.mcap`` file.
        rec: the recording.
        frames_fn: computes fingertip frames for Foxglove; None writes no ``/tf`` channel.
        frames_rate_hz: highest rate of the display-only fingertip frames [Hz] (every k-th
            sample is written; joint states and raw samples are always all written).
    """
    return atomic_write(path, lambda stream: _write(stream, rec, frames_fn, frames_rate_hz))


def read_recording(path: str | Path, limits: ReadLimits | None = None) -> Recording:
    """Read a recording written by :func:`write_recording`.

    Args:
        path: the ``.mcap`` file.
        limits: what the file may decompress to and how many samples it may hold
            (default: :func:`~studio.recordings.limits.current_limits`); each chunk's
            declared size is checked before it is decompressed, and decompression stops
            at the declared size.

    Raises:
        LimitError: a chunk or the file decompresses past the limit, or holds too many
            samples (checked before the memory is spent).
        FormatError: the file is missing, empty, truncated, not MCAP, or lacks the
            studio's channels/metadata (the message names the file and what is missing).
    """
    path = Path(path)
    limits = limits or current_limits()
    try:
        with open(path, "rb") as stream:
            head = stream.read(len(MCAP_MAGIC))
            if not head:
                raise FormatError(f"{path}: empty file")
            if head != MCAP_MAGIC:
                raise FormatError(f"{path}: not an MCAP file (bad magic bytes)")
            stream.seek(0)
            return _read(stream, path, limits, os.fstat(stream.fileno()).st_size)
    except StudioError as exc:
        if str(path) not in str(exc):  # every message names the file
            exc.args = (f"{path}: {exc}",)
        raise
    except FileNotFoundError:
        raise FormatError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise FormatError(f"{path}: is a folder, not an MCAP file") from None
    except RecursionError:
        raise FormatError(f"{path}: JSON in the MCAP file is nested too deeply") from None
    except (EndOfFile, RecordLengthLimitExceeded, struct.error):
        raise FormatError(
            f"{path}: unreadable or truncated MCAP file (a record runs past the end of the file)"
        ) from None
    except Exception as exc:  # the mcap library raises many kinds on corrupt input
        raise FormatError(
            f"{path}: unreadable or truncated MCAP file ({type(exc).__name__}: {exc})"
        ) from None


def _decompress(chunk: Chunk, where: str) -> bytes:
    """A chunk's records, decompressed to at most its declared ``uncompressed_size`` [bytes]
    (a chunk that expands further is refused, so memory stays within what was checked),
    its checksum verified."""
    size = chunk.uncompressed_size
    if chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "zstd":
        reader = zstandard.ZstdDecompressor().stream_reader(
            io.BytesIO(chunk.data), read_across_frames=True
        )
        data = reader.read(size + 1)
    elif chunk.compression == "lz4":
        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
    else:
        raise FormatError(f"{where}: unknown chunk compression {chunk.compression[:40]!r}")
    if len(data) != size:
        raise FormatError(
            f"{where}: a chunk declares {size} bytes uncompressed but holds "
            f"{'more' if len(data) > size else len(data)}"
        )
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise FormatError(f"{where}: a chunk's checksum does not match its data (corrupt file)")
    return data


def _chunk_records(data: bytes) -> Iterator[object]:
    """The Schema, Channel and Message records inside a decompressed chunk (the only kinds
    a chunk may hold: anything else, e.g. the zero bytes of a bomb, is refused at once
    rather than skipped record by record)."""
    stream, end = ReadDataStream(io.BytesIO(data)), len(data)
    while stream.count < end:
        opcode, length = stream.read1(), stream.read8()
        if length > end - stream.count:
            raise FormatError(f"a record in a chunk claims {length} bytes, past the chunk's end")
        if opcode == Opcode.CHANNEL:
            yield Channel.read(stream)
        elif opcode == Opcode.MESSAGE:
            yield Message.read(stream, length)
        elif opcode == Opcode.SCHEMA:
            yield Schema.read(stream)
        else:
            raise FormatError(
                f"a chunk holds a record of kind {opcode:#04x} at byte {stream.count - 9}; "
                "a chunk holds only schemas, channels and messages"
            )


def _records(stream, where: str, limits: ReadLimits, file_size: int) -> Iterator[object]:
    """Every record of the file in order, chunks decompressed within ``limits``."""
    used = 0
    reader = StreamReader(stream, emit_chunks=True, validate_crcs=True, record_size_limit=file_size)
    for record in reader.records:
        if not isinstance(record, Chunk):
            yield record
            continue
        limits.check_bytes(where, used + record.uncompressed_size, "its chunks decompress to")
        data = _decompress(record, where)
        used += len(data)
        yield from _chunk_records(data)


def _read(stream, path: Path, limits: ReadLimits, file_size: int) -> Recording:
    where = str(path)
    topics: dict[int, str] = {}
    meta: dict[str, dict[str, str]] = {}
    t: list = []
    q: list = []
    raw: list = []
    joint_names: tuple[str, ...] | None = None
    n_messages = 0
    for record in _records(stream, where, limits, file_size):
        if isinstance(record, Channel):
            topics[record.id] = record.topic
        elif isinstance(record, Metadata):
            meta[record.name] = record.metadata
        elif isinstance(record, Message):
            n_messages += 1  # joints, glove and frames: at most 3 per sample
            limits.check_samples(where, (n_messages + 2) // 3)
            topic = topics.get(record.channel_id)
            if topic == TOPIC_JOINTS:
                limits.check_samples(where, len(t) + 1)
                time_s, names, positions = _joint_sample(record.data, len(t))
                if joint_names is None:
                    joint_names = names
                if names != joint_names:
                    raise FormatError(
                        f"{path}: sample {len(t)} names joints {names[:24]}, expected "
                        f"{joint_names[:24]}"
                    )
                t.append(time_s)
                q.append(positions)
            elif topic == TOPIC_GLOVE:
                limits.check_samples(where, len(raw) + 1)
                raw.append(_glove_sample(record.data, len(raw)))
    try:
        return _recording(path, meta, t, q, raw, joint_names)
    except StudioError:
        raise
    except _MALFORMED as exc:
        raise FormatError(
            f"{path}: the 'studio.recording' metadata is malformed ({_describe(exc)})"
        ) from None


_MALFORMED = (KeyError, TypeError, ValueError, AttributeError, IndexError)
"""What parsing a message or metadata entry of the wrong shape raises."""


def _describe(exc: Exception) -> str:
    """A parsing error in words: a missing key is named as such."""
    if isinstance(exc, KeyError):
        return f"no {exc.args[0]!r} entry"
    return f"{type(exc).__name__}: {exc}"


def _joint_sample(data: bytes, k: int) -> tuple[float, tuple[str, ...], list[float]]:
    """Sample time [s], joint names and positions [rad] of joint-state message ``k``."""
    try:
        body = json.loads(data)
        joints = body["joints"]
        names = tuple(str(j["name"]) for j in joints)
        return float(body["sample_time"]), names, [float(j["position"]) for j in joints]
    except RecursionError:
        raise FormatError(f"joint-state message {k}: JSON nested too deeply") from None
    except _MALFORMED as exc:
        raise FormatError(f"joint-state message {k} is malformed ({_describe(exc)})") from None


def _glove_sample(data: bytes, k: int) -> list[float]:
    """The raw channel values of glove message ``k``."""
    try:
        return [float(v) for v in json.loads(data)["values"]]
    except RecursionError:
        raise FormatError(f"glove message {k}: JSON nested too deeply") from None
    except _MALFORMED as exc:
        raise FormatError(f"glove message {k} is malformed ({_describe(exc)})") from None


def _recording(
    path: Path, meta: dict, t: list, q: list, raw: list, sampled: tuple[str, ...] | None
) -> Recording:
    """The Recording from the messages and metadata read (validated on construction)."""
    if "studio.recording" not in meta:
        raise FormatError(
            f"{path}: MCAP file has no 'studio.recording' metadata (not written by the studio?)"
        )
    info = {k: json.loads(v) for k, v in meta["studio.recording"].items() if k != "format_version"}
    joint_names = tuple(info.pop("joint_names"))
    sensor_names = info.pop("sensor_names")
    measured = info.pop("measured_joints", None)  # absent in older files: all measured
    if measured is not None and not (
        isinstance(measured, list) and all(isinstance(n, str) for n in measured)
    ):
        raise FormatError(
            f"{path}: the 'studio.recording' metadata's measured_joints must be a list of "
            "joint names or null"
        )
    if not t:
        raise FormatError(f"{path}: no joint states on {TOPIC_JOINTS}")
    if sampled != joint_names:
        raise FormatError(
            f"{path}: the joint states name {len(sampled or ())} joints "
            f"{(sampled or ())[:24]}, the metadata {len(joint_names)} {joint_names[:24]}"
        )
    if sensor_names is not None and len(raw) != len(t):
        raise FormatError(f"{path}: {len(raw)} raw glove samples for {len(t)} joint samples")
    if sensor_names is not None and any(len(r) != len(sensor_names) for r in raw):
        raise FormatError(
            f"{path}: every raw glove sample must hold {len(sensor_names)} values, one per "
            "sensor of the metadata"
        )
    calibration = json.loads(meta.get("studio.calibration", {}).get("json", "{}"))
    extra = json.loads(meta.get("studio.extra", {}).get("json", "{}"))
    try:
        return Recording(
            t=np.array(t, dtype=float),
            q=np.array(q, dtype=float).reshape(len(t), len(joint_names)),
            joint_names=joint_names,
            raw=np.array(raw, dtype=float) if sensor_names is not None else None,
            sensor_names=None if sensor_names is None else tuple(sensor_names),
            calibration=calibration,
            extra=extra,
            measured_joints=None if measured is None else tuple(measured),
            **info,
        )
    except RecordingError as exc:
        raise RecordingError(f"{path}: {exc}") from None
