"""A library of grasp primitives, one per grasp label, and its versioned JSON file.

File format (``"format": "grasp-studio.library"``, ``"version": 1``)::

    {
      "format": "grasp-studio.library", "version": 1,
      "params": {"model": {TimeClusterModel hyperparameters}, "combine": "pooled",
                 "n_steps": 33},
      "fingers": ["index", "middle", "ring", "pinkie", "thumb"],
      "grasps": {LABEL: {"label", "combine", "n_steps", "n_demos",
                         "fingertip_model": {TS model}, "joint_model": {TS model},
                         "centers": V (5 x c x 3) [m], "demo_centers": (D x 5 x c x 3) [m]}}
    }

A TS model's dictionary holds its hyperparameters and learned arrays (time centres,
projected widths, A_i, d_i, output centres); loading predicts the same values to 1e-12.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from studio.atomic import atomic_write_text
from studio.errors import FormatError, ParameterError, StudioError, choices
from studio.hand.joints import FINGERS
from studio.primitives.normalise import DEFAULT_STEPS
from studio.primitives.primitive import GraspPrimitive
from studio.recordings.recording import Recording

LIBRARY_FORMAT = "grasp-studio.library"
LIBRARY_VERSION = 1


class KinematicsCache:
    """HandKinematics per hand scale, built once each."""

    def __init__(self) -> None:
        self._by_scale: dict[float, Any] = {}

    def __call__(self, scale: float):
        from studio.hand.kinematics import HandKinematics

        if scale not in self._by_scale:
            self._by_scale[scale] = HandKinematics(scale=scale)
        return self._by_scale[scale]


class GraspLibrary:
    """Grasp primitives by label, all built with the same parameters (and so the same c)."""

    def __init__(
        self,
        model_params: dict[str, Any] | None = None,
        combine: str = "pooled",
        n_steps: int = DEFAULT_STEPS,
    ) -> None:
        self.model_params = dict(model_params or {})
        self.combine = combine
        self.n_steps = n_steps
        self.primitives: dict[str, GraspPrimitive] = {}

    @property
    def labels(self) -> list[str]:
        return list(self.primitives)

    def __getitem__(self, label: str) -> GraspPrimitive:
        if label not in self.primitives:
            raise ParameterError(
                f"no grasp {label!r} in the library; grasps: {choices(self.labels)}"
            )
        return self.primitives[label]

    def fit(
        self,
        recordings: Iterable[Recording],
        kinematics: KinematicsCache | None = None,
        progress: Callable[[str], None] | None = None,
    ) -> GraspLibrary:
        """Fit one primitive per label found in ``recordings`` (labels sorted)."""
        kinematics = kinematics or KinematicsCache()
        by_label: dict[str, list[Recording]] = defaultdict(list)
        for rec in recordings:
            by_label[rec.label].append(rec)
        if not by_label:
            raise ParameterError("no recordings to fit")
        for label in sorted(by_label):
            prim = GraspPrimitive(label, self.model_params, self.combine, self.n_steps)
            self.primitives[label] = prim.fit(by_label[label], kinematics)
            if progress is not None:
                progress(label)
        return self

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        return {
            "format": LIBRARY_FORMAT,
            "version": LIBRARY_VERSION,
            "params": {
                "model": self.model_params,
                "combine": self.combine,
                "n_steps": self.n_steps,
            },
            "fingers": list(FINGERS),
            "grasps": {label: p.to_dict() for label, p in self.primitives.items()},
        }

    @classmethod
    def from_dict(cls, doc: dict[str, Any], source: str = "library") -> GraspLibrary:
        if not isinstance(doc, dict) or doc.get("format") != LIBRARY_FORMAT:
            raise FormatError(
                f'{source}: not a grasp library (expected "format": "{LIBRARY_FORMAT}")'
            )
        if doc.get("version") != LIBRARY_VERSION:
            raise FormatError(
                f"{source}: library version {doc.get('version')!r} is not supported; "
                f"this studio reads version {LIBRARY_VERSION}"
            )
        try:
            params = doc["params"]
            lib = cls(params["model"], params["combine"], int(params["n_steps"]))
            for label, g in doc["grasps"].items():
                lib.primitives[label] = GraspPrimitive.from_dict(g, lib.model_params)
        except StudioError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise FormatError(
                f"{source}: malformed grasp library ({type(exc).__name__}: {exc})"
            ) from None
        return lib

    def save(self, path: str | Path) -> Path:
        """Write the JSON atomically (temporary file, then rename)."""
        return atomic_write_text(path, json.dumps(self.to_dict()))

    @classmethod
    def load(cls, path: str | Path) -> GraspLibrary:
        path = Path(path)
        try:
            doc = json.loads(path.read_text())
        except FileNotFoundError:
            raise FormatError(f"{path}: no such library file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise FormatError(f"{path}: not valid JSON ({exc})") from None
        return cls.from_dict(doc, source=str(path))


def check_usable(lib: GraspLibrary, source: str) -> None:
    """Evaluate every primitive once, so a malformed model fails here and not in a later call."""
    sizes = set()
    from studio.primitives.normalise import step_times

    t = step_times(lib.n_steps)
    for label, prim in lib.primitives.items():
        try:
            tips, q = prim.fingertips(t), prim.joint_angles(t)
            centers = np.asarray(prim.centers_, dtype=float)
        except (ValueError, TypeError, IndexError, KeyError, AttributeError) as exc:
            raise FormatError(
                f"{source}: grasp {label!r} is malformed ({type(exc).__name__}: {exc})"
            ) from None
        if (
            tips.shape != (5, t.size, 3)
            or q.shape != (t.size, 20)
            or centers.ndim != 3
            or centers.shape[0] != 5
        ):
            raise FormatError(f"{source}: grasp {label!r} has arrays of the wrong shape")
        if not (np.isfinite(tips).all() and np.isfinite(centers).all()):
            raise FormatError(f"{source}: grasp {label!r} holds NaN or inf values")
        sizes.add(centers.shape[1])
    if len(sizes) > 1:
        raise FormatError(f"{source}: grasps have different cluster counts {sorted(sizes)}")
