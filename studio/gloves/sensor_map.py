"""Sensor maps: how the columns of a glove file become the hand model's joint angles.

A sensor map is a JSON document (documented in the README, with a full example)::

    {
      "name": "my-glove",
      "time": {"column": "time", "unit": "s"},        # or {"sample_rate": 100.0}
      "channels": [
        {"column": "thumb_rot", "joint": "thumb_rot", "gain": 0.0123, "offset": -0.5,
         "unit": "rad"},
        {"column": 4, "joint": "index_mcp", "gain": 1.0, "offset": 0.0, "unit": "deg"},
        {"column": "palm_arch"}                          # kept as a raw channel only
      ],
      "dip_coupling": 0.6667                             # optional, see studio.gloves.coupling
    }

Columns are addressed by header name or zero-based index. Each channel maps one column to
one joint with a linear calibration ``angle = gain * raw + offset`` in the channel's unit
(``deg`` or ``rad``; stored angles are always radians). Several channels may feed the same
joint: their contributions add up, which expresses gloves that measure the angle *between*
two fingers (the abduction sensors of a CyberGlove). Joints no channel feeds are filled by
the coupling rules (an unmeasured DIP from its PIP) or held at 0 rad, and listed as
``unmeasured``.
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from studio.errors import SensorMapError, choices
from studio.gloves.coupling import DEFAULT_DIP_COUPLING, apply_dip_coupling, coupled_dip_joints
from studio.hand.joints import JOINT_INDEX, JOINT_NAMES, N_JOINTS

UNITS = {"rad": 1.0, "deg": math.pi / 180.0}

MAX_MAP_BYTES = 1 << 20
"""Largest sensor map file [bytes] (1 MiB; the shipped ones are under 10 KB)."""
MAX_CHANNELS = 512
"""Most channels a sensor map may have (gloves have up to about 30)."""
MAX_DEPTH = 16
"""Deepest nesting of JSON objects and lists in a sensor map (the format needs 4)."""
_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')


def json_depth(data: bytes) -> int:
    """The deepest nesting of ``{}`` / ``[]`` in JSON text, strings ignored; vectorised, so
    a 1 MiB document is checked in milliseconds without recursing."""
    codes = np.frombuffer(_JSON_STRING.sub(b'""', data), dtype=np.uint8)
    step = np.isin(codes, (ord("{"), ord("["))).astype(np.int64)
    step -= np.isin(codes, (ord("}"), ord("]")))
    return int(np.cumsum(step).max(initial=0))


def parse_map_json(data: bytes, where: str) -> Any:
    """A sensor map document from JSON bytes that may come from anyone.

    Refuses, each with a message naming ``where`` and the limit: more than
    :data:`MAX_MAP_BYTES`, nesting deeper than :data:`MAX_DEPTH`, NaN or infinities, text
    that is not UTF-8 JSON.

    Raises:
        SensorMapError: one of the above.
    """
    if len(data) > MAX_MAP_BYTES:
        raise SensorMapError(
            f"{where}: {len(data)} bytes, over the limit of {MAX_MAP_BYTES} bytes for a sensor map"
        )
    depth = json_depth(data)
    if depth > MAX_DEPTH:
        raise SensorMapError(
            f"{where}: JSON nested {depth} levels deep, over the limit of {MAX_DEPTH}"
        )

    def refuse(constant: str) -> Any:
        raise SensorMapError(f"{where}: {constant} is not a number a sensor map may hold")

    try:
        return json.loads(data.decode("utf-8"), parse_constant=refuse)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise SensorMapError(f"{where}: not valid JSON ({exc})") from None


@dataclass(frozen=True)
class Channel:
    """One column of a glove file.

    Attributes:
        column: header name (str) or zero-based column index (int).
        joint: joint it feeds, or None for a raw-only channel.
        gain: calibration gain, unit per raw count.
        offset: calibration offset, in ``unit``.
        unit: ``"deg"`` or ``"rad"``.
        name: channel name used for the raw samples (default: the column).
    """

    column: str | int
    joint: str | None = None
    gain: float = 1.0
    offset: float = 0.0
    unit: str = "rad"
    name: str = ""

    @property
    def label(self) -> str:
        return self.name or str(self.column)


@dataclass(frozen=True)
class SensorMap:
    """A validated sensor map (see the module docstring for the JSON form)."""

    name: str
    channels: tuple[Channel, ...]
    time_column: str | int | None = None
    time_unit: str = "s"
    sample_rate: float | None = None
    dip_coupling: float = DEFAULT_DIP_COUPLING
    description: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"sensor map {self.name!r}: "
        if not self.channels:
            raise SensorMapError(where + "has no channels")
        if (self.time_column is None) == (self.sample_rate is None):
            raise SensorMapError(
                where + "give exactly one of a time column ('time': {'column': ...}) "
                "or a sample rate ('time': {'sample_rate': HZ})"
            )
        if self.sample_rate is not None and not (
            math.isfinite(self.sample_rate) and self.sample_rate > 0
        ):
            raise SensorMapError(where + f"sample_rate must be > 0 Hz, got {self.sample_rate}")
        if self.time_unit not in TIME_UNITS:
            raise SensorMapError(
                where + f"unknown time unit {self.time_unit!r}; valid: {choices(TIME_UNITS)}"
            )
        for spec in [self.time_column] + [c.column for c in self.channels]:
            if spec is None or (isinstance(spec, str) and spec):
                continue
            if isinstance(spec, bool) or not isinstance(spec, int) or spec < 0:
                raise SensorMapError(
                    where + f"column {spec!r} must be a header name or a zero-based index >= 0"
                )
        if len(self.channels) > MAX_CHANNELS:
            raise SensorMapError(
                where + f"{len(self.channels)} channels, over the limit of {MAX_CHANNELS}"
            )
        counts = Counter(c.label for c in self.channels)
        dup = sorted(lbl for lbl, n in counts.items() if n > 1)[:10]
        if dup:
            raise SensorMapError(where + f"duplicate channel name(s) {dup}")
        for ch in self.channels:
            if ch.joint is not None and ch.joint not in JOINT_INDEX:
                raise SensorMapError(
                    where + f"channel {ch.label!r} names unknown joint {ch.joint!r}; "
                    f"valid joints: {', '.join(JOINT_NAMES)}"
                )
            if ch.unit not in UNITS:
                raise SensorMapError(
                    where + f"channel {ch.label!r}: unknown unit {ch.unit!r}; "
                    f"valid: {choices(UNITS)}"
                )
            if not (math.isfinite(ch.gain) and math.isfinite(ch.offset)):
                raise SensorMapError(where + f"channel {ch.label!r}: gain/offset not finite")
        if not (0.0 <= self.dip_coupling <= 1.5):
            raise SensorMapError(
                where + f"dip_coupling must be in [0, 1.5], got {self.dip_coupling}"
            )

    # --------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, doc: dict[str, Any], name: str = "") -> SensorMap:
        """Build from the JSON form; errors name the offending entry."""
        if not isinstance(doc, dict):
            raise SensorMapError(
                f"sensor map {name!r}: expected a JSON object, got {type(doc).__name__}"
            )
        name = str(doc.get("name", name))
        known = {"name", "time", "channels", "dip_coupling", "description", "extra"}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise SensorMapError(
                f"sensor map {name!r}: unknown key(s) {unknown}; "
                f"valid keys: {choices(sorted(known))}"
            )
        time = doc.get("time")
        if not isinstance(time, dict):
            raise SensorMapError(
                f"sensor map {name!r}: 'time' must be an object such as "
                "{'column': 'time', 'unit': 's'} or {'sample_rate': 100}"
            )
        raw_channels = doc.get("channels")
        if not isinstance(raw_channels, list):
            raise SensorMapError(f"sensor map {name!r}: 'channels' must be a list")
        if len(raw_channels) > MAX_CHANNELS:
            raise SensorMapError(
                f"sensor map {name!r}: {len(raw_channels)} channels, over the limit of "
                f"{MAX_CHANNELS}"
            )
        channels = []
        ch_keys = {"column", "joint", "gain", "offset", "unit", "name"}
        for i, entry in enumerate(raw_channels):
            if not isinstance(entry, dict) or "column" not in entry:
                raise SensorMapError(f"sensor map {name!r}: channel #{i} needs a 'column'")
            bad = sorted(set(entry) - ch_keys)
            if bad:
                raise SensorMapError(
                    f"sensor map {name!r}: channel #{i} has unknown key(s) {bad}; "
                    f"valid keys: {choices(sorted(ch_keys))}"
                )
            col = entry["column"]
            if not isinstance(col, (str, int)) or isinstance(col, bool):
                raise SensorMapError(
                    f"sensor map {name!r}: channel #{i} column must be a name or index"
                )
            try:
                channels.append(
                    Channel(
                        column=col,
                        joint=entry.get("joint"),
                        gain=float(entry.get("gain", 1.0)),
                        offset=float(entry.get("offset", 0.0)),
                        unit=str(entry.get("unit", "rad")),
                        name=str(entry.get("name", "")),
                    )
                )
            except (TypeError, ValueError) as exc:
                raise SensorMapError(f"sensor map {name!r}: channel #{i}: {exc}") from None
        rate = time.get("sample_rate")
        extra = doc.get("extra", {})
        if not isinstance(extra, dict):
            raise SensorMapError(f"sensor map {name!r}: 'extra' must be a JSON object")
        try:
            sample_rate = None if rate is None else float(rate)
            dip_coupling = float(doc.get("dip_coupling", DEFAULT_DIP_COUPLING))
        except (TypeError, ValueError) as exc:
            raise SensorMapError(f"sensor map {name!r}: sample_rate/dip_coupling: {exc}") from None
        return cls(
            name=name,
            channels=tuple(channels),
            time_column=time.get("column"),
            time_unit=str(time.get("unit", "s")),
            sample_rate=sample_rate,
            dip_coupling=dip_coupling,
            description=str(doc.get("description", "")),
            extra=dict(extra),
        )

    @classmethod
    def from_file(cls, path: str | Path) -> SensorMap:
        """Read and validate a map file (at most :data:`MAX_MAP_BYTES`, see
        :func:`parse_map_json`)."""
        path = Path(path)
        where = f"sensor map file {path}"
        try:
            with open(path, "rb") as fh:
                data = fh.read(MAX_MAP_BYTES + 1)
        except FileNotFoundError:
            raise SensorMapError(f"{where} does not exist") from None
        except OSError as exc:
            raise SensorMapError(f"{where}: cannot be read ({exc.strerror or exc})") from None
        if len(data) > MAX_MAP_BYTES:
            raise SensorMapError(
                f"{where}: over the limit of {MAX_MAP_BYTES} bytes for a sensor map"
            )
        try:
            return cls.from_dict(parse_map_json(data, where), name=path.stem)
        except SensorMapError as exc:
            if where not in str(exc):  # name the file, not only the map's own name
                exc.args = (f"{where}: {exc}",)
            raise

    def to_dict(self) -> dict[str, Any]:
        time: dict[str, Any] = (
            {"column": self.time_column, "unit": self.time_unit}
            if self.time_column is not None
            else {"sample_rate": self.sample_rate}
        )
        chans = []
        for c in self.channels:
            d: dict[str, Any] = {"column": c.column}
            if c.name:
                d["name"] = c.name
            if c.joint is not None:
                d.update(joint=c.joint, gain=c.gain, offset=c.offset, unit=c.unit)
            chans.append(d)
        out: dict[str, Any] = {"name": self.name, "time": time, "channels": chans}
        if self.dip_coupling != DEFAULT_DIP_COUPLING:
            out["dip_coupling"] = self.dip_coupling
        if self.description:
            out["description"] = self.description
        if self.extra:
            out["extra"] = self.extra
        return out

    # --------------------------------------------------------------- the linear map
    @property
    def sensor_names(self) -> tuple[str, ...]:
        return tuple(c.label for c in self.channels)

    def measured_joints(self) -> tuple[str, ...]:
        """Joints at least one channel feeds, in model order."""
        fed = {c.joint for c in self.channels if c.joint is not None}
        return tuple(j for j in JOINT_NAMES if j in fed)

    def recorded_joints(self) -> tuple[str, ...]:
        """Joints whose angles come from the glove, in model order: those a channel feeds
        and the DIP joints the coupling derives from a measured PIP (see
        :func:`~studio.gloves.coupling.coupled_dip_joints`). The others are held at 0 rad."""
        derived = {dip for dip, _ in coupled_dip_joints(self.measured_joints())}
        fed = set(self.measured_joints())
        return tuple(j for j in JOINT_NAMES if j in fed or j in derived)

    def unmeasured_joints(self) -> tuple[str, ...]:
        fed = set(self.measured_joints())
        return tuple(j for j in JOINT_NAMES if j not in fed)

    def gain_matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """The map as ``q = raw @ G.T + o``: G shape (N_JOINTS, n_channels) [rad/count],
        o shape (N_JOINTS,) [rad], before the coupling rules."""
        G = np.zeros((N_JOINTS, len(self.channels)))
        o = np.zeros(N_JOINTS)
        for k, c in enumerate(self.channels):
            if c.joint is None:
                continue
            j = JOINT_INDEX[c.joint]
            G[j, k] += c.gain * UNITS[c.unit]
            o[j] += c.offset * UNITS[c.unit]
        return G, o

    def apply(self, raw: np.ndarray) -> np.ndarray:
        """Joint angles [rad], shape (n, N_JOINTS), from raw samples, shape (n, n_channels).

        Unmeasured DIP joints follow their PIP joint (``dip_coupling``); other unmeasured
        joints stay at 0 rad.
        """
        raw = np.asarray(raw, dtype=float)
        if raw.ndim != 2 or raw.shape[1] != len(self.channels):
            raise SensorMapError(
                f"sensor map {self.name!r} has {len(self.channels)} channels; "
                f"raw samples have shape {raw.shape}"
            )
        G, o = self.gain_matrix()
        q = raw @ G.T + o
        return apply_dip_coupling(q, self.measured_joints(), self.dip_coupling)

    def invert(self, q: np.ndarray) -> np.ndarray:
        """Raw samples, shape (n, n_channels), that ``apply`` maps to the measured joints of
        ``q`` (least squares; raw-only channels get 0). Used by the demo generator."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != N_JOINTS:
            raise SensorMapError(f"joint angles must have shape (n, {N_JOINTS}), got {q.shape}")
        G, o = self.gain_matrix()
        rows = [JOINT_INDEX[j] for j in self.measured_joints()]
        raw, *_ = np.linalg.lstsq(G[rows], (q[:, rows] - o[rows]).T, rcond=None)
        return raw.T


TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
