"""The Recording value: one demonstration of one grasp.

A recording holds sample times, joint angles in the hand model's joint order, optionally
the raw glove channels they came from, and metadata. It is validated on construction and
immutable afterwards (arrays are copied and made read-only).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from studio.errors import RecordingError
from studio.hand.joints import JOINT_NAMES


def _as_float_array(name: str, value: Any, ndim: int, where: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)  # a copy, never a view of the caller's data
    except (TypeError, ValueError) as exc:
        raise RecordingError(f"{where}{name}: not numeric ({exc})") from None
    if arr.ndim != ndim:
        raise RecordingError(f"{where}{name}: expected {ndim}-D array, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.argwhere(bad)[0]
        kind = "NaN" if np.isnan(arr[tuple(idx)]) else "inf"
        pos = f"row {idx[0]}" + (f", column {idx[1]}" if ndim == 2 else "")
        raise RecordingError(
            f"{where}{name}: {int(bad.sum())} non-finite value(s); first is {kind} at {pos}"
        )
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Recording:
    """One grasp demonstration.

    Attributes:
        t: sample times [s], shape (n,), strictly increasing (need not start at 0).
        q: joint angles [rad], shape (n, n_joints), columns named by ``joint_names``.
        joint_names: the hand model's joint names (default: all of them, in model order).
        raw: raw glove channels as recorded, shape (n, n_sensors), or None.
        sensor_names: names of the raw channels, length n_sensors (None when raw is None).
        label: grasp label (e.g. ``"cylinder"``).
        subject: operator / subject identifier.
        demo_index: index of this demonstration among the subject's demonstrations.
        glove: glove model (e.g. ``"cyberglove18"``), or ``""`` when unknown.
        source: file the recording was imported from.
        hand_scale: hand size relative to the model's adult male hand (1.0 = model size).
        calibration: JSON-able description of the calibration that produced ``q``.
        extra: further JSON-able metadata.
        measured_joints: the joints of ``joint_names`` a glove sensor measured (directly, or
            derived by a coupling rule from a measured sensor), in ``joint_names`` order;
            None means all of them (hand-built recordings, files written before it was
            stored). Joints outside it were filled with a default (0 rad) by the import.
    """

    t: np.ndarray
    q: np.ndarray
    joint_names: tuple[str, ...] = JOINT_NAMES
    raw: np.ndarray | None = None
    sensor_names: tuple[str, ...] | None = None
    label: str = ""
    subject: str = ""
    demo_index: int = 0
    glove: str = ""
    source: str = ""
    hand_scale: float = 1.0
    calibration: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    measured_joints: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else ""
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        t = _as_float_array("t", self.t, 1, where)
        q = _as_float_array("q", self.q, 2, where)
        if t.size < 2:
            raise RecordingError(f"{where}a recording needs at least 2 samples, got {t.size}")
        steps = np.diff(t)
        if (steps <= 0).any():
            k = int(np.argmax(steps <= 0)) + 1
            raise RecordingError(
                f"{where}time is not strictly increasing at sample {k} "
                f"(t[{k - 1}]={float(t[k - 1])!r}, t[{k}]={float(t[k])!r})"
            )
        names = tuple(str(n) for n in self.joint_names)
        unknown = [n for n in names if n not in JOINT_NAMES]
        if unknown:
            raise RecordingError(
                f"{where}unknown joint name(s) {unknown}; valid joints: {', '.join(JOINT_NAMES)}"
            )
        if len(set(names)) != len(names):
            raise RecordingError(f"{where}duplicate joint names in {names}")
        if q.shape != (t.size, len(names)):
            raise RecordingError(
                f"{where}q has shape {q.shape}, expected ({t.size}, {len(names)}) "
                f"for {t.size} samples and {len(names)} joints"
            )
        set_("t", t)
        set_("q", q)
        set_("joint_names", names)
        if self.measured_joints is not None:
            measured = {str(n) for n in self.measured_joints}
            stray = sorted(measured - set(names))
            if stray:
                raise RecordingError(
                    f"{where}measured joint(s) {stray} are not among the recording's joints; "
                    f"valid: {', '.join(names)}"
                )
            set_("measured_joints", tuple(n for n in names if n in measured))
        if self.raw is not None:
            raw = _as_float_array("raw", self.raw, 2, where)
            if raw.shape[0] != t.size:
                raise RecordingError(
                    f"{where}raw has {raw.shape[0]} rows but there are {t.size} samples"
                )
            sensors = tuple(str(s) for s in (self.sensor_names or ()))
            if len(sensors) != raw.shape[1]:
                raise RecordingError(
                    f"{where}raw has {raw.shape[1]} channels but {len(sensors)} sensor names"
                )
            set_("raw", raw)
            set_("sensor_names", sensors)
        elif self.sensor_names:
            raise RecordingError(f"{where}sensor_names given without raw samples")
        else:
            set_("sensor_names", None)
        scale = float(self.hand_scale)
        if not (math.isfinite(scale) and 0.3 <= scale <= 3.0):
            raise RecordingError(f"{where}hand_scale must be within [0.3, 3.0], got {scale}")
        set_("hand_scale", scale)
        set_("label", str(self.label))
        set_("subject", str(self.subject))
        set_("demo_index", int(self.demo_index))
        set_("glove", str(self.glove))
        set_("source", str(self.source))
        for key in ("calibration", "extra"):
            value = dict(getattr(self, key))
            try:
                json.dumps(value, allow_nan=False)
            except (TypeError, ValueError) as exc:
                raise RecordingError(f"{where}{key} must be JSON-serialisable: {exc}") from None
            set_(key, value)

    # ------------------------------------------------------------------ derived values
    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Duration [s] from the first to the last sample."""
        return float(self.t[-1] - self.t[0])

    @property
    def sample_rate(self) -> float:
        """Median sample rate [Hz]."""
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def measured(self) -> tuple[str, ...]:
        """The joints a sensor measured (``measured_joints``; all of them when None)."""
        return self.joint_names if self.measured_joints is None else self.measured_joints

    def joint_angles(self, names: tuple[str, ...] | list[str] = JOINT_NAMES) -> np.ndarray:
        """Joint angles [rad], shape (n, len(names)), in the order asked for.

        Joints the recording does not carry are an error (the importers always fill every
        joint of the model, so this only happens for hand-built recordings).
        """
        index = {n: i for i, n in enumerate(self.joint_names)}
        missing = [n for n in names if n not in index]
        if missing:
            raise RecordingError(f"recording has no joint(s) {missing}")
        return self.q[:, [index[n] for n in names]]

    def replace(self, **changes: Any) -> Recording:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def metadata(self) -> dict[str, Any]:
        """The scalar metadata as a JSON-able dict."""
        return {
            "label": self.label,
            "subject": self.subject,
            "demo_index": self.demo_index,
            "glove": self.glove,
            "source": self.source,
            "hand_scale": self.hand_scale,
        }

    @functools.cached_property
    def content_hash(self) -> str:
        """SHA-256 (hex) of the recording's motion: sample times relative to the first,
        the joint names and the joint angles. Metadata (label, subject, file name) is left
        out, so a renamed or relabelled copy of the same data has the same hash."""
        digest = hashlib.sha256()
        digest.update(np.ascontiguousarray(self.t - self.t[0], dtype="<f8").tobytes())
        digest.update("\0".join(self.joint_names).encode())
        digest.update(np.ascontiguousarray(self.q, dtype="<f8").tobytes())
        return digest.hexdigest()

    def same_as(self, other: Recording) -> bool:
        """True when arrays and metadata are identical (bit for bit)."""

        def arr_eq(a, b):
            if a is None or b is None:
                return a is None and b is None
            return a.shape == b.shape and bool(np.array_equal(a, b))

        return (
            arr_eq(self.t, other.t)
            and arr_eq(self.q, other.q)
            and arr_eq(self.raw, other.raw)
            and self.joint_names == other.joint_names
            and self.measured == other.measured
            and self.sensor_names == other.sensor_names
            and self.metadata() == other.metadata()
            and self.calibration == other.calibration
            and self.extra == other.extra
        )
