"""Where the camera looks at the hand (and its object): a view that fills the frame and in
which neither hides the other.

Without an object, the view is a three-quarter view of the palm (below). With an object
(:func:`frame_scene`), the view direction is chosen among :func:`view_candidates` (around
the hand, from the front of the palm to its back, level to steeply above) as the one in
which the object hides the least of the hand and the hand the least of the object, with a
small preference for the palm view: :func:`occlusion` draws surface samples of both into a
coarse depth buffer (orthographic, :data:`OCCLUSION_CELL` cells) and counts the cells of
each that the other covers. The hand is taken at the grasp's pre-grasp and final postures,
the object where the replay places it; the camera then frames them all.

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
from studio.viewer.objects import ObjectView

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
SAMPLE_SPACING = 0.004
"""Spacing of the surface samples the occlusion test draws [m]."""
OCCLUSION_CELL = 0.005
"""Depth-buffer cell of the occlusion test [m]."""
OBJECT_WEIGHT = 0.5
"""Weight of the object's hidden share against the hand's in the view choice."""
PALM_PREFERENCE = 0.15
"""Cost of turning away from the palm view, per unit of (1 - cos angle)."""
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


_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


def visual_points(visual: Visual) -> np.ndarray:
    """Points (n, 3) in the visual's own frame whose hull encloses it: a mesh's vertices,
    else the corners of the primitive's bounding box."""
    if visual.shape == "mesh" and visual.mesh is not None:
        return np.asarray(visual.mesh.vertices, dtype=float)
    if visual.shape == "box":
        half = 0.5 * np.asarray(visual.size, dtype=float)
    elif visual.shape == "cylinder":
        radius, length = visual.size
        half = np.array([radius, radius, 0.5 * length])
    elif visual.shape == "capsule":
        radius, length = visual.size
        half = np.array([radius, radius, 0.5 * length + radius])
    else:
        half = np.full(3, float(visual.size[0]))
    return _SIGNS * half


def hand_corners(layout: HandLayout, q=None) -> np.ndarray:
    """Bounding points of every part of the hand at posture ``q`` (default: q = 0, the
    flat open hand; :func:`visual_points`), in the hand base frame [m], shape (n, 3)."""
    return hand_points(layout, q)


def hand_points(layout: HandLayout, q, points_of=visual_points) -> np.ndarray:
    """``points_of(visual)`` (n_k, 3) of every part of the hand at posture ``q``, moved into
    the hand base frame [m], stacked (n, 3)."""
    wxyz = layout.joint_wxyz(np.zeros(20) if q is None else q)
    turned = dict(zip(layout.joint_nodes, wxyz, strict=True))
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    out = []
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
            pts = points_of(visual) @ matrix_from_wxyz(visual.wxyz).T
            centre = origin + rotation @ np.asarray(visual.position, dtype=float)
            out.append(centre + pts @ rotation.T)
    return np.concatenate(out)


def surface_samples(visual: Visual, spacing: float = SAMPLE_SPACING) -> np.ndarray:
    """Points on the surface of a visual, about ``spacing`` apart [m], in its frame (n, 3)."""
    if visual.shape == "mesh" and visual.mesh is not None:
        return visual.mesh.surface_points(spacing)
    if visual.shape == "box":
        half = 0.5 * np.asarray(visual.size, dtype=float)
        faces = []
        for axis in range(3):
            a, b = [k for k in range(3) if k != axis]
            u = np.linspace(-half[a], half[a], max(2, int(np.ceil(2 * half[a] / spacing)) + 1))
            v = np.linspace(-half[b], half[b], max(2, int(np.ceil(2 * half[b] / spacing)) + 1))
            uu, vv = np.meshgrid(u, v)
            for sign in (-1.0, 1.0):
                face = np.zeros((uu.size, 3))
                face[:, a], face[:, b], face[:, axis] = uu.ravel(), vv.ravel(), sign * half[axis]
                faces.append(face)
        return np.vstack(faces)
    radius = float(visual.size[0])
    length = float(visual.size[1]) if visual.shape in ("cylinder", "capsule") else 0.0
    around = max(8, int(np.ceil(2 * np.pi * radius / spacing)))
    theta = 2 * np.pi * np.arange(around) / around
    rows = []
    if visual.shape == "cylinder":
        for z in np.linspace(-length / 2, length / 2, max(2, int(np.ceil(length / spacing)) + 1)):
            rows.append(
                np.stack([radius * np.cos(theta), radius * np.sin(theta), np.full(around, z)], -1)
            )
        for r in np.linspace(0.0, radius, max(2, int(np.ceil(radius / spacing)) + 1))[:-1]:
            for z in (-length / 2, length / 2):
                rows.append(
                    np.stack([r * np.cos(theta), r * np.sin(theta), np.full(around, z)], -1)
                )
        return np.vstack(rows)
    # sphere or capsule: latitude rings over each hemisphere, a cylinder between
    lat = np.linspace(-np.pi / 2, np.pi / 2, max(3, int(np.ceil(np.pi * radius / spacing)) + 1))
    for a in lat:
        z = radius * np.sin(a) + (length / 2 if a >= 0 else -length / 2)
        rows.append(
            np.stack(
                [
                    radius * np.cos(a) * np.cos(theta),
                    radius * np.cos(a) * np.sin(theta),
                    np.full(around, z),
                ],
                -1,
            )
        )
    for z in np.linspace(-length / 2, length / 2, max(2, int(np.ceil(length / spacing)) + 1)):
        rows.append(
            np.stack([radius * np.cos(theta), radius * np.sin(theta), np.full(around, z)], -1)
        )
    return np.vstack(rows)


def object_points(view: ObjectView, points_of=visual_points) -> np.ndarray:
    """``points_of`` of every part of a placed object, in the hand base frame [m], (n, 3)."""
    rotation = matrix_from_wxyz(view.wxyz)
    out = []
    for part in view.parts:
        pts = points_of(part) @ matrix_from_wxyz(part.wxyz).T + np.asarray(part.position)
        out.append(np.asarray(view.position) + pts @ rotation.T)
    return np.concatenate(out)


def view_candidates() -> np.ndarray:
    """Unit view directions (hand -> camera), (m, 3): azimuths every 15 deg all round,
    elevations 0-60 deg, never from below."""
    out = [
        view_direction(az, el)
        for el in (0.0, 15.0, 30.0, 45.0, 60.0)
        for az in range(-180, 180, 15)
    ]
    return np.array(out)


def occlusion(hand: np.ndarray, obj: np.ndarray, direction, cell: float = OCCLUSION_CELL):
    """What each hides of the other seen along ``-direction`` (orthographic).

    Args:
        hand: surface samples of the hand [m], (n, 3).
        obj: surface samples of the object [m], (k, 3).
        direction: unit vector towards the camera, (3,).
        cell: depth-buffer cell size [m].

    Returns:
        (share of the hand's cells in which the object is nearer the camera, the same for
        the object behind the hand), each in [0, 1].
    """
    d = np.asarray(direction, dtype=float)
    right = np.cross(-d, UP)
    if np.linalg.norm(right) < 1e-9:
        right = np.array([0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -d)
    both = np.vstack([hand, obj])
    uv = np.floor(np.stack([both @ right, both @ up], axis=-1) / cell).astype(np.int64)
    uv -= uv.min(axis=0)
    width = int(uv[:, 0].max()) + 1
    key = uv[:, 1] * width + uv[:, 0]
    depth = -(both @ d)  # larger: farther from the camera
    size = int(key.max()) + 1
    nearest_hand = np.full(size, np.inf)
    nearest_obj = np.full(size, np.inf)
    np.minimum.at(nearest_hand, key[: len(hand)], depth[: len(hand)])
    np.minimum.at(nearest_obj, key[len(hand) :], depth[len(hand) :])
    has_hand, has_obj = np.isfinite(nearest_hand), np.isfinite(nearest_obj)
    hand_hidden = float(np.count_nonzero(has_hand & (nearest_obj < nearest_hand - cell)))
    obj_hidden = float(np.count_nonzero(has_obj & (nearest_hand < nearest_obj - cell)))
    hand_cells = float(max(1, int(np.count_nonzero(has_hand))))
    obj_cells = float(max(1, int(np.count_nonzero(has_obj))))
    return hand_hidden / hand_cells, obj_hidden / obj_cells


def best_direction(hand: np.ndarray, obj: np.ndarray) -> np.ndarray:
    """The candidate view in which hand and object hide each other least (module
    docstring): cost = hidden share of the hand + :data:`OBJECT_WEIGHT` x hidden share of
    the object + :data:`PALM_PREFERENCE` x (1 - cos(angle to the palm view))."""
    palm_view = view_direction()
    best, best_cost = palm_view, np.inf
    for d in view_candidates():
        hand_hidden, obj_hidden = occlusion(hand, obj, d)
        cost = hand_hidden + OBJECT_WEIGHT * obj_hidden + PALM_PREFERENCE * (1 - d @ palm_view)
        if cost < best_cost - 1e-12:
            best, best_cost = d, cost
    return best


def frame_scene(
    layout: HandLayout,
    aspect: float,
    view: ObjectView | None,
    postures=(),
    bottom_margin: float = 0.0,
    direction=None,
) -> CameraPose:
    """The camera for the hand with its object ``view`` (None: :func:`frame_hand`).

    Args:
        layout: the hand.
        aspect: width / height of the view.
        view: the placed object.
        postures: joint angles [rad] (20,) of the hand to keep in view (and to judge what
            hides what in); default the open hand.
        bottom_margin: see :func:`frame_points`.
        direction: the view direction (default :func:`best_direction` of these postures).
    """
    if view is None:
        return frame_hand(layout, aspect, bottom_margin=bottom_margin)
    postures = list(postures) or [np.zeros(20)]
    if direction is None:
        hand = np.concatenate([hand_points(layout, q, surface_samples) for q in postures[-1:]])
        direction = best_direction(hand, object_points(view, surface_samples))
    corners = np.concatenate([hand_points(layout, q) for q in postures] + [object_points(view)])
    return frame_points(corners, aspect, direction=direction, bottom_margin=bottom_margin)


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
