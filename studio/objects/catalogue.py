"""The object catalogue and the grasp-to-object table, loaded from JSON.

The shipped file ``studio/objects/catalogue.json`` holds the paper's 15 grasps (Table 1)
and the objects they are performed on. It has three sections:

* ``"objects"``: name -> ``{"kind": ..., "dimensions": {...}}`` (sizes [m]; the kinds and
  the dimensions each needs are :data:`OBJECT_DIMENSIONS`);
* ``"grasps"``: the grasp-to-object table, grasp label -> entry with ``"object"`` (a name of
  ``"objects"``, or an inline ``{"kind", "dimensions"}``), ``"placement"`` (how the object
  sits in the hand, :class:`PlacementRule`), ``"final_deg"`` (the reference final posture
  the object is placed against: ``[abd, mcp, pip]`` [deg] per long finger, ``[rot, abd,
  mcp, ip]`` for the thumb and ``"dip_ratio"``, DIP = dip_ratio * PIP) and optionally
  ``"number"``, ``"title"``, ``"kind"`` (``"power"``, ``"precision"``, ``"extension"``),
  ``"note"``. An entry may instead say ``"like": "<grasp label>"``: it then takes that
  grasp's posture, placement and kind, and usually only names its own ``"object"``;
* ``"pregrasp"`` (shipped file only): the relaxed open hand and how far the pre-grasp
  posture is shaped from it towards the final posture (:func:`pregrasp_posture_deg`).

Your own objects: write a JSON file with ``"objects"`` and / or ``"grasps"`` sections in
the same layout, e.g.::

    {"objects": {"mug": {"kind": "cylinder", "dimensions": {"radius": 0.04, "length": 0.1}}},
     "grasps": {"mug": {"object": "mug", "like": "big_bottle"}}}

and either pass it to :func:`load_catalogue` (``load_catalogue(extra="my_objects.json")``)
or name it in the environment variable ``STUDIO_OBJECTS`` (several files separated by
``os.pathsep``); :func:`catalogue`, the table the simulation, ``studio replay`` and the
viewer use, reads them once per process. Entries of later files replace earlier ones of
the same name. A recording labelled ``mug`` then replays against the mug, placed as in
``big_bottle``; a grasp with no entry needs ``--object`` (a label of the table).

Posture conventions (those of :mod:`studio.hand.spec`): positive flexion curls a finger
towards the palm; a positive long-finger abduction spreads the finger away from the middle
finger's line (``middle_abd = 0``, the glove's reference finger); ``thumb_rot`` swings the
thumb in front of the palm (opposition) and ``thumb_abd`` lifts it away from the palm plane.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from studio.errors import FormatError, ParameterError, choices
from studio.hand.joints import FINGERS, JOINT_INDEX, N_JOINTS

ENV_VAR = "STUDIO_OBJECTS"
"""Environment variable naming extra catalogue files (``os.pathsep``-separated)."""
SHIPPED_FILE = "catalogue.json"

OBJECT_DIMENSIONS: dict[str, tuple[str, ...]] = {
    "cylinder": ("radius", "length"),
    "bottle": ("radius", "height"),
    "hammer_handle": ("radius", "length"),
    "screwdriver": ("radius", "length"),
    "ball": ("radius",),
    "cube": ("edge",),
    "plane": ("width", "depth", "thickness"),
    "can": ("radius", "height"),
    "pen": ("radius", "length"),
}
"""The object kinds the simulation can build, and the dimensions [m] each needs."""
OBJECT_KINDS: tuple[str, ...] = tuple(OBJECT_DIMENSIONS)
ORIENTATIONS = ("finger_line", "pad_plane_normal", "pad_normal", "pinch", "free")
"""Placement orientation rules (:mod:`studio.sim.placement_rules` documents them)."""
LONG_FINGERS = ("index", "middle", "ring", "pinkie")


class MissingObjectError(ParameterError):
    """A grasp has no entry in the grasp-to-object table and no object was named."""


@dataclass(frozen=True)
class GraspObject:
    """The object a grasp is performed on.

    Attributes:
        kind: ``"cylinder"``, ``"bottle"``, ``"hammer_handle"``, ``"screwdriver"``,
            ``"ball"``, ``"cube"``, ``"plane"``, ``"can"`` or ``"pen"``.
        dimensions: rough sizes [m], e.g. ``{"radius": 0.025, "length": 0.15}``.
    """

    kind: str
    dimensions: dict[str, float] = field(hash=False)


@dataclass(frozen=True)
class PlacementRule:
    """How one grasp's object is placed.

    Attributes:
        contact_fingers: fingers whose final pads should lie on the object's surface.
        palm_contact: whether the palm touches the object (power grasps).
        orientation: ``"finger_line"``, ``"pad_plane_normal"``, ``"pad_normal"``,
            ``"pinch"`` or ``"free"`` (:mod:`studio.sim.placement_rules`).
        axis_hint: direction (base frame) the object's +z should roughly point to, shape
            (3,), or None for the rule's default.
    """

    contact_fingers: tuple[str, ...]
    palm_contact: bool
    orientation: str
    axis_hint: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Grasp:
    """One entry of the grasp-to-object table.

    Attributes:
        label: the grasp label recordings carry (e.g. ``"big_bottle"``).
        number: the paper's number, 1..15 (Table 1); 0 for grasps of your own.
        title: a readable name.
        kind: ``"power"``, ``"precision"`` or ``"extension"`` ('' if not given).
        object: the object grasped.
        final_deg: reference final posture [deg], shape (20,), model joint order.
        pregrasp_deg: reference pre-grasp posture [deg], shape (20,).
        placement: how the object is placed against the final posture.
        object_name: the object's name in the catalogue ('' for an inline object).
    """

    label: str
    number: int
    title: str
    kind: str
    object: GraspObject
    final_deg: tuple[float, ...]
    pregrasp_deg: tuple[float, ...]
    placement: PlacementRule
    object_name: str = ""

    @property
    def final_posture(self) -> np.ndarray:
        """Final grasp posture [rad], shape (20,)."""
        return np.radians(self.final_deg)

    @property
    def pregrasp_posture(self) -> np.ndarray:
        """Pre-grasp posture [rad], shape (20,)."""
        return np.radians(self.pregrasp_deg)


@dataclass(frozen=True)
class Catalogue:
    """Objects by name and the grasp-to-object table by grasp label (both in file order)."""

    objects: Mapping[str, GraspObject]
    grasps: Mapping[str, Grasp]

    @property
    def labels(self) -> tuple[str, ...]:
        """The grasp labels of the table (the valid ``--object`` values)."""
        return tuple(self.grasps)

    def grasp(self, label: str) -> Grasp:
        """The table entry of grasp ``label``; ParameterError listing the labels if none."""
        try:
            return self.grasps[label]
        except (KeyError, TypeError):
            raise ParameterError(
                f"unknown grasp {label!r}; valid grasps: {choices(self.labels)}"
            ) from None

    def object_for(self, grasp: str, object_label: str | None = None) -> Grasp:
        """The table entry whose object (and placement) a replay of ``grasp`` uses.

        Args:
            grasp: the replayed grasp's label.
            object_label: a table label chosen explicitly (``--object``); None: the grasp's own.

        Raises:
            ParameterError: ``object_label`` is not a label of the table.
            MissingObjectError: no ``object_label`` and ``grasp`` has no entry.
        """
        if object_label is not None:
            if object_label not in self.grasps:
                raise ParameterError(
                    f"unknown object {str(object_label)[:80]!r}; objects of the grasps: "
                    f"{choices(self.labels)}"
                )
            return self.grasps[object_label]
        if grasp not in self.grasps:
            raise missing_object(grasp, self.labels)
        return self.grasps[grasp]


def missing_object(grasp: str, labels: Iterable[str]) -> MissingObjectError:
    """The error for a grasp without an object: asks for --object and lists the labels."""
    return MissingObjectError(
        f"grasp {str(grasp)[:80]!r} has no object in the grasp-to-object table; "
        f"give one with --object LABEL (the object of that grasp, placed as in it), "
        f"one of: {choices(labels)}; or add the grasp to a catalogue file named in "
        f"${ENV_VAR}"
    )


# ----------------------------------------------------------------------------- postures
def posture_deg(fingers: Mapping[str, Any], where: str = "posture") -> np.ndarray:
    """Joint angles [deg], shape (20,), from per-finger angles; DIP = dip_ratio * PIP.

    Args:
        fingers: ``{"index": [abd, mcp, pip], ... "pinkie": [...], "thumb": [rot, abd,
            mcp, ip], "dip_ratio": r}`` [deg].
        where: names the posture in error messages.
    """
    try:
        dip_ratio = fingers["dip_ratio"]
        q = np.zeros(N_JOINTS)
        for finger in LONG_FINGERS:
            abd, mcp, pip = fingers[finger]
            values = (abd, mcp, pip, dip_ratio * pip)
            for joint, value in zip(("abd", "mcp", "pip", "dip"), values, strict=True):
                q[JOINT_INDEX[f"{finger}_{joint}"]] = value
        thumb = fingers["thumb"]
        for joint, value in zip(("rot", "abd", "mcp", "ip"), thumb, strict=True):
            q[JOINT_INDEX[f"thumb_{joint}"]] = value
    except (KeyError, TypeError, ValueError) as err:
        raise FormatError(
            f"{where}: needs [abd, mcp, pip] [deg] for {choices(LONG_FINGERS)}, "
            f"[rot, abd, mcp, ip] for 'thumb' and 'dip_ratio' ({type(err).__name__}: {err})"
        ) from None
    if not np.isfinite(q).all():
        raise FormatError(f"{where}: angles must be finite")
    return q


def _shipped_document() -> dict:
    text = resources.files("studio.objects").joinpath(SHIPPED_FILE).read_text(encoding="utf-8")
    return json.loads(text)


@lru_cache(maxsize=1)
def _pregrasp_rule() -> tuple[np.ndarray, np.ndarray]:
    """The open hand [deg] (20,) and the per-joint share shaped towards the final (20,)."""
    doc = _shipped_document()["pregrasp"]
    open_hand = posture_deg(doc["open_hand_deg"], "open hand")
    shaping = doc["shaping"]
    share = np.full(N_JOINTS, shaping["flex"])
    for finger in LONG_FINGERS:
        share[JOINT_INDEX[f"{finger}_abd"]] = shaping["abd"]
    share[JOINT_INDEX["thumb_rot"]] = shaping["thumb_rot"]
    share[JOINT_INDEX["thumb_abd"]] = shaping["thumb_abd"]
    open_hand.setflags(write=False)
    share.setflags(write=False)
    return open_hand, share


def open_hand_deg() -> np.ndarray:
    """The relaxed open hand [deg], shape (20,) (a copy)."""
    return _pregrasp_rule()[0].copy()


def pregrasp_posture_deg(final_deg) -> np.ndarray:
    """Pre-grasp [deg], shape (20,): the open hand, shaped a little towards ``final_deg``."""
    open_hand, share = _pregrasp_rule()
    return open_hand + share * (np.asarray(final_deg, dtype=float) - open_hand)


# ----------------------------------------------------------------------------- loading
def _object(value: Any, where: str) -> GraspObject:
    if not isinstance(value, Mapping) or not isinstance(value.get("dimensions"), Mapping):
        raise FormatError(f"{where}: an object is {{'kind': ..., 'dimensions': {{...}}}}")
    kind = value.get("kind")
    if kind not in OBJECT_DIMENSIONS:
        raise FormatError(
            f"{where}: unknown object kind {kind!r}; valid kinds: {choices(OBJECT_KINDS)}"
        )
    dims = value["dimensions"]
    missing = [d for d in OBJECT_DIMENSIONS[kind] if d not in dims]
    if missing:
        raise FormatError(f"{where}: a {kind} needs dimensions {choices(OBJECT_DIMENSIONS[kind])}")
    try:
        sizes = {str(k): float(v) for k, v in dims.items()}
    except (TypeError, ValueError):
        raise FormatError(f"{where}: dimensions must be numbers [m]") from None
    if not all(np.isfinite(v) and v > 0 for v in sizes.values()):
        raise FormatError(f"{where}: dimensions must be positive [m]; got {sizes}")
    return GraspObject(str(kind), sizes)


def _placement(value: Any, where: str) -> PlacementRule:
    if not isinstance(value, Mapping):
        raise FormatError(f"{where}: 'placement' must be an object")
    fingers = value.get("contact_fingers")
    if (
        not isinstance(fingers, list)
        or not fingers
        or not all(isinstance(f, str) and f in FINGERS for f in fingers)
    ):
        raise FormatError(f"{where}: 'contact_fingers' must list fingers of {choices(FINGERS)}")
    orientation = value.get("orientation")
    if orientation not in ORIENTATIONS:
        raise FormatError(
            f"{where}: unknown orientation {orientation!r}; valid: {choices(ORIENTATIONS)}"
        )
    hint = value.get("axis_hint")
    if hint is not None:
        try:
            hint = tuple(float(v) for v in hint)
        except (TypeError, ValueError):
            hint = ()
        if len(hint) != 3 or not np.isfinite(hint).all():
            raise FormatError(f"{where}: 'axis_hint' must be three numbers (x, y, z)")
    return PlacementRule(tuple(fingers), bool(value.get("palm_contact", False)), orientation, hint)


def _grasp(label: str, value: Any, objects: Mapping[str, GraspObject], grasps, where) -> Grasp:
    where = f"{where}: grasp {label!r}"
    if not isinstance(value, Mapping):
        raise FormatError(f"{where}: an entry must be an object")
    like = value.get("like")
    base = None
    if like is not None:
        base = grasps.get(like)
        if base is None:
            raise FormatError(
                f"{where}: 'like' names unknown grasp {like!r}; known: {choices(grasps)}"
            )
    name = value.get("object", base.object_name if base is not None else None)
    if isinstance(name, str):
        if name not in objects:
            raise FormatError(f"{where}: unknown object {name!r}; objects: {choices(objects)}")
        obj, object_name = objects[name], name
    elif name is None and base is not None:
        obj, object_name = base.object, base.object_name
    else:
        obj, object_name = _object(name, where), ""
    if "final_deg" in value or base is None:
        final = posture_deg(value.get("final_deg") or {}, f"{where}: final_deg")
        final_deg = tuple(float(v) for v in final)
        pregrasp_deg = tuple(float(v) for v in pregrasp_posture_deg(final))
    else:
        final_deg, pregrasp_deg = base.final_deg, base.pregrasp_deg
    if "placement" in value or base is None:
        placement = _placement(value.get("placement"), where)
    else:
        placement = base.placement
    try:
        number = int(value.get("number", 0))
    except (TypeError, ValueError):
        raise FormatError(f"{where}: 'number' must be an integer") from None
    return Grasp(
        label=label,
        number=number,
        title=str(value.get("title", label)),
        kind=str(value.get("kind", base.kind if base is not None else "")),
        object=GraspObject(obj.kind, dict(obj.dimensions)),
        final_deg=final_deg,
        pregrasp_deg=pregrasp_deg,
        placement=placement,
        object_name=object_name,
    )


def _merge(doc: Any, objects: dict, grasps: dict, where: str, shipped: bool = False) -> None:
    if not isinstance(doc, Mapping):
        raise FormatError(f"{where}: a catalogue file is a JSON object")
    sections = {"format", "description", "objects", "grasps"} | ({"pregrasp"} if shipped else set())
    unknown = set(doc) - sections
    if unknown:
        raise FormatError(
            f"{where}: unknown section(s) {choices(sorted(unknown))}; valid: 'objects', 'grasps'"
        )
    for section in ("objects", "grasps"):
        if not isinstance(doc.get(section, {}), Mapping):
            raise FormatError(f"{where}: {section!r} must map names to entries")
    for name, value in doc.get("objects", {}).items():
        objects[str(name)] = _object(value, f"{where}: object {name!r}")
    for label, value in doc.get("grasps", {}).items():
        grasps[str(label)] = _grasp(str(label), value, objects, grasps, where)


def _read(path: str | os.PathLike) -> Any:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise FormatError(f"cannot read catalogue file {str(path)!r}: {err.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise FormatError(f"catalogue file {str(path)!r} is not valid JSON: {err}") from None


def _paths(extra) -> list:
    if extra is None:
        return []
    if isinstance(extra, str | os.PathLike | Mapping):
        return [extra]
    return list(extra)


def load_catalogue(extra=None) -> Catalogue:
    """The shipped catalogue, extended by ``extra``.

    Args:
        extra: a catalogue file (path), a parsed catalogue document (dict), or a list of
            them, applied in order after the shipped file (module docstring). The
            ``STUDIO_OBJECTS`` environment variable is *not* read here (see :func:`catalogue`).

    Raises:
        FormatError: an unreadable or malformed file or entry.
    """
    objects: dict[str, GraspObject] = {}
    grasps: dict[str, Grasp] = {}
    _merge(_shipped_document(), objects, grasps, f"studio/objects/{SHIPPED_FILE}", shipped=True)
    for item in _paths(extra):
        doc = item if isinstance(item, Mapping) else _read(item)
        _merge(doc, objects, grasps, "catalogue" if isinstance(item, Mapping) else str(item))
    return Catalogue(objects=MappingProxyType(objects), grasps=MappingProxyType(grasps))


@lru_cache(maxsize=1)
def shipped_catalogue() -> Catalogue:
    """The shipped catalogue alone (the paper's grasps; what the demo generator uses)."""
    return load_catalogue()


@lru_cache(maxsize=1)
def catalogue() -> Catalogue:
    """The catalogue in use: shipped, plus the files named in ``$STUDIO_OBJECTS``.

    Read once per process; :func:`reload_catalogue` reads the environment again.
    """
    paths = [p for p in os.environ.get(ENV_VAR, "").split(os.pathsep) if p.strip()]
    return load_catalogue(paths) if paths else shipped_catalogue()


def reload_catalogue() -> Catalogue:
    """Forget the cached :func:`catalogue` and read it again (``$STUDIO_OBJECTS`` included)."""
    catalogue.cache_clear()
    return catalogue()


def grasp_labels() -> tuple[str, ...]:
    """The labels of the grasp-to-object table in use."""
    return catalogue().labels


def grasp_by_label(label: str) -> Grasp:
    """The table entry of grasp ``label`` (catalogue in use); ParameterError if none."""
    return catalogue().grasp(label)
