"""The object of a grasp of the grasp-to-object table (:mod:`studio.objects`) as viser
primitives, where the replay places it.

Same definition as MuJoCo's: the parts of :func:`studio.sim.objects.object_parts` (MuJoCo
sizes: sphere (r,), cylinder (r, half-length) along ``+z``, box half sizes) in the object
frame, posed by :func:`studio.sim.cached_placement` (object frame origin [m] and
orientation (w, x, y, z) in the hand base frame, computed once per grasp and hand scale;
the first call for a grasp takes up to ~1.5 s, so call it off the event loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from studio.objects.catalogue import catalogue
from studio.viewer.hand_layout import Visual

OBJECT_NODE = "/object"
"""Scene node of the object frame (a sibling of the hand, both in the hand base frame)."""
OBJECT_RGB = (89, 140, 217)
"""The object's colour (MuJoCo's rgba 0.35 0.55 0.85), 0-255."""
OBJECT_OPACITY = 0.85


@dataclass(frozen=True)
class ObjectView:
    """A placed object.

    Attributes:
        label: the grasp (table label) whose object it is.
        kind: the object kind (``"cylinder"``, ``"ball"``, ...).
        position: object frame origin in the hand base frame [m], (3,).
        wxyz: object frame orientation in the hand base frame, (4,).
        parts: the primitives in the object frame (sizes as :class:`Visual`: full extents).
    """

    label: str
    kind: str
    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]
    parts: tuple[Visual, ...]


def check_label(label: object) -> str | None:
    """The label itself if it names a grasp of the table, None for None; else ParameterError."""
    if label is None:
        return None
    return catalogue().object_for("", label if isinstance(label, str) else str(label)).label


def object_view(label: str, hand_scale: float = 1.0) -> ObjectView:
    """The object of grasp ``label`` and its replay placement.

    Args:
        label: a label of the grasp-to-object table (:func:`studio.objects.grasp_labels`).
        hand_scale: the hand-size factor the placement was solved for.

    Raises:
        ParameterError: unknown label (or a placement that cannot be solved).
    """
    from studio.sim.objects import object_parts
    from studio.sim.replay import cached_placement

    grasp = catalogue().grasp(str(check_label(label)))
    placement = cached_placement(grasp.label, float(hand_scale))
    parts = []
    for part in object_parts(grasp.object):
        size = np.asarray(part.size, dtype=float)
        if part.shape == "box":
            dims: tuple[float, ...] = tuple((2.0 * size).tolist())
        elif part.shape == "cylinder":
            dims = (float(size[0]), 2.0 * float(size[1]))
        else:
            dims = (float(size[0]),)
        parts.append(Visual(part.shape, dims, part.center, (1.0, 0.0, 0.0, 0.0), OBJECT_RGB))
    return ObjectView(
        label=grasp.label,
        kind=grasp.object.kind,
        position=tuple(float(v) for v in placement.position),  # type: ignore[arg-type]
        wxyz=tuple(float(v) for v in placement.wxyz),  # type: ignore[arg-type]
        parts=tuple(parts),
    )
