"""Where the camera looks at the hand: a three-quarter view of the palm that fills the view.

The hand's extent is computed from the layout itself (every primitive's box corners at a
few postures from open to closed, composed down the scene tree), so a scaled hand is framed
the same way and stays in view while a grasp plays. The view direction is fixed in the hand
base frame (``+z`` distal, ``+x`` palmar, ``+y`` thumb side): from in front of the palm,
turned :data:`AZIMUTH_DEG` towards the thumb and raised :data:`ELEVATION_DEG`, fingers up
(``+z``). The camera distance is the smallest one at which every corner lies within
:data:`FILL` of the half-width and half-height of the view.

Lengths in metres, angles in radians unless the name says degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from studio.viewer.hand_layout import ROOT_NODE, HandLayout, Visual

AZIMUTH_DEG = 35.0
"""View direction, from the palm normal (``+x``) towards the thumb (``+y``)."""
ELEVATION_DEG = 18.0
"""View direction above the palm plane's horizontal (camera a bit above the hand)."""
FOV_DEG = 35.0
"""Vertical field of view (narrow: little perspective distortion on a small view)."""
FILL = 0.9
"""Fraction of the view's half-width / half-height the hand may use (the rest is margin)."""
UP = (0.0, 0.0, 1.0)
"""Camera up direction: the fingers (``+z``) point up on screen."""
GRASP_SWEEP = (0.0, 0.25, 0.5, 0.75, 1.0)
"""Postures framed together: these fractions of the upper joint limits (0: the open hand;
half-closed fingers reach farthest towards the camera)."""


@dataclass(frozen=True)
class CameraPose:
    """A camera for viser (world = hand base frame).

    Attributes:
        position: camera centre [m], (3,).
        look_at: orbit target [m], (3,).
        up: up direction, (3,).
        fov: vertical field of view [rad].
    """

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float


def matrix_from_wxyz(wxyz) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _half_extents(visual: Visual) -> np.ndarray:
    if visual.shape == "box":
        return 0.5 * np.asarray(visual.size, dtype=float)
    if visual.shape == "cylinder":
        radius, length = visual.size
        return np.array([radius, radius, 0.5 * length])
    return np.full(3, float(visual.size[0]))


_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


def hand_corners(layout: HandLayout, q=None) -> np.ndarray:
    """Box corners of every primitive of the hand at posture ``q`` (default: q = 0, the
    flat open hand), in the hand base frame [m], shape (8 * primitives, 3)."""
    wxyz = layout.joint_wxyz(np.zeros(20) if q is None else q)
    turned = dict(zip(layout.joint_nodes, wxyz, strict=True))
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    corners = []
    for link in layout.links:  # parents come first
        local = matrix_from_wxyz(turned.get(link.node, link.wxyz))
        if link.node == ROOT_NODE:
            rotation, origin = local, np.asarray(link.position, dtype=float)
        else:
            parent_rotation, parent_origin = poses[link.node.rsplit("/", 1)[0]]
            rotation = parent_rotation @ local
            origin = parent_origin + parent_rotation @ np.asarray(link.position, dtype=float)
        poses[link.node] = (rotation, origin)
        for visual in link.visuals:
            box = _SIGNS * _half_extents(visual) @ matrix_from_wxyz(visual.wxyz).T
            centre = origin + rotation @ np.asarray(visual.position, dtype=float)
            corners.append(centre + box @ rotation.T)
    return np.concatenate(corners)


def view_direction(azimuth_deg: float = AZIMUTH_DEG, elevation_deg: float = ELEVATION_DEG):
    """Unit vector from the hand towards the camera, (3,)."""
    azimuth, elevation = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    return np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )


def _fit(o, d, right, up, x_range, y_range) -> tuple[float, tuple[float, float]]:
    """Smallest distance at which offsets ``o`` (n, 3) project within the tangent ranges
    ``x_range``, ``y_range`` (low < 0 < high), and how far (tangents along right, up) the
    projection's centre is from the ranges' centres at that distance."""
    along, x, y = o @ d, o @ right, o @ up
    need = np.maximum(
        np.where(x > 0, x / x_range[1], x / x_range[0]),
        np.where(y > 0, y / y_range[1], y / y_range[0]),
    )
    distance = float(np.max(need + along))
    u, w = x / (distance - along), y / (distance - along)
    return distance, (
        0.5 * float(u.max() + u.min() - x_range[0] - x_range[1]),
        0.5 * float(w.max() + w.min() - y_range[0] - y_range[1]),
    )


def frame_points(
    points: np.ndarray,
    aspect: float,
    fov: float = float(np.deg2rad(FOV_DEG)),
    direction: np.ndarray | None = None,
    fill: float = FILL,
    bottom_margin: float = 0.0,
) -> CameraPose:
    """The camera looking along ``-direction`` that just fits ``points`` (n, 3) in a view of
    width / height ``aspect``, centred on their projection.

    ``bottom_margin`` (fraction of the view height, < 0.5) is kept free at the bottom: the
    points are fitted and centred in the part of the view above it. A point at offset ``o``
    from the target is inside when its lateral offsets ``o . r``, ``o . v`` are within the
    allowed tangents times its depth ``D - o . d``, which gives the smallest distance ``D``
    in closed form; a few passes re-centre the target on the projected extent.
    """
    d = view_direction() if direction is None else np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    right = np.cross(-d, UP)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, -d)
    half = np.tan(0.5 * fov)  # the view spans tangents [-half, half] vertically
    low, high = half * (2.0 * float(bottom_margin) - 1.0), half
    centre, reach = 0.5 * (low + high), 0.5 * fill * (high - low)
    y_range = (centre - reach, centre + reach)
    x_reach = fill * half * max(float(aspect), 1e-3)
    x_range = (-x_reach, x_reach)
    target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    for _ in range(4):
        distance, (shift_u, shift_w) = _fit(points - target, d, right, true_up, x_range, y_range)
        target = target + distance * (shift_u * right + shift_w * true_up)
    distance, _shift = _fit(points - target, d, right, true_up, x_range, y_range)
    position = target + distance * d
    return CameraPose(
        tuple(float(v) for v in position),  # type: ignore[arg-type]
        tuple(float(v) for v in target),  # type: ignore[arg-type]
        UP,
        float(fov),
    )


def frame_hand(layout: HandLayout, aspect: float, bottom_margin: float = 0.0) -> CameraPose:
    """The three-quarter palm view for a view of width / height ``aspect`` that keeps the
    hand in view from open to closed (the :data:`GRASP_SWEEP` postures together;
    ``bottom_margin``: see :func:`frame_points`)."""
    corners = [hand_corners(layout, k * np.asarray(layout.upper)) for k in GRASP_SWEEP]
    return frame_points(np.concatenate(corners), aspect, bottom_margin=bottom_margin)
