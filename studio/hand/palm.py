"""The palm's surface: the convex hull of the spec's palm pads (ellipsoids), as a mesh.

One function, :func:`palm_mesh`, gives the triangles every engine uses: the MJCF writes
them inline (MuJoCo collides with the convex hull of a mesh, which is this mesh itself, so
simulation and display agree exactly), the URDF points to ``palm.obj`` written from them,
and the viewer draws them.

Determinism: each pad is sampled at the vertices of a twice-subdivided icosahedron, built
with +, -, *, / and sqrt only (all correctly rounded in IEEE 754, so identical on every
platform), the points are rounded to :data:`GRID` and Qhull takes their hull; faces are
wound counter-clockwise seen from outside and listed in a canonical order.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from studio.errors import HandModelError
from studio.hand.spec import HandSpec

GRID = 1e-5
"""Vertex coordinates are rounded to this [m] (10 um) before the hull is taken."""
SUBDIVISIONS = 2
"""Icosahedron subdivisions per pad: 162 sample directions."""


@dataclass(frozen=True)
class PalmMesh:
    """A closed convex triangle mesh in the hand base frame.

    Attributes:
        vertices: positions [m], shape (v, 3).
        faces: vertex indices of each triangle, counter-clockwise seen from outside, (f, 3).
    """

    vertices: np.ndarray
    faces: np.ndarray

    def normals(self) -> np.ndarray:
        """Outward unit normals of the faces, shape (f, 3)."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        n = np.cross(b - a, c - a)
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def surface_points(self, spacing: float = 0.006) -> np.ndarray:
        """Points on the surface about ``spacing`` apart [m], shape (m, 3).

        Every face is sampled on a barycentric grid finer than ``spacing / 2``, then one
        point is kept per cube of side ``spacing`` (the first in a fixed order), so the
        samples cover large flat faces and small curved ones alike.
        """
        step = 0.5 * float(spacing)
        points = []
        for tri in self.vertices[self.faces].astype(float):
            n = max(
                1, int(np.ceil(np.linalg.norm(tri - np.roll(tri, 1, axis=0), axis=1).max() / step))
            )
            i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
            keep = (i + j) <= n
            a, b = i[keep][:, None] / n, j[keep][:, None] / n
            points.append(tri[0] + a * (tri[1] - tri[0]) + b * (tri[2] - tri[0]))
        dense = np.vstack(points)
        _, first = np.unique(np.floor(dense / spacing), axis=0, return_index=True)
        return dense[np.sort(first)]


@lru_cache(maxsize=4)
def _unit_directions(subdivisions: int) -> np.ndarray:
    """Vertices of a subdivided icosahedron on the unit sphere, shape (n, 3)."""
    phi = (1.0 + np.sqrt(5.0)) / 2.0
    verts = [
        (-1, phi, 0), (1, phi, 0), (-1, -phi, 0), (1, -phi, 0),
        (0, -1, phi), (0, 1, phi), (0, -1, -phi), (0, 1, -phi),
        (phi, 0, -1), (phi, 0, 1), (-phi, 0, -1), (-phi, 0, 1),
    ]  # fmt: skip
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
        (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
        (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]  # fmt: skip
    points = [np.array(v, dtype=float) for v in verts]
    points = [p / np.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) for p in points]
    for _ in range(subdivisions):
        index: dict[tuple[int, int], int] = {}
        new_faces = []
        for a, b, c in faces:
            mids = [_midpoint(points, index, i, j) for i, j in ((a, b), (b, c), (c, a))]
            ab, bc, ca = mids
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    return np.array(points)


def _midpoint(points: list, index: dict, i: int, j: int) -> int:
    """Index of the unit vector halfway between points i and j (appended once)."""
    key = (min(i, j), max(i, j))
    if key not in index:
        m = (points[i] + points[j]) / 2.0
        points.append(m / np.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]))
        index[key] = len(points) - 1
    return index[key]


def _hull(points: np.ndarray) -> PalmMesh:
    from scipy.spatial import ConvexHull  # type: ignore[import-untyped]

    hull = ConvexHull(points)
    used = np.unique(hull.simplices)
    remap = np.full(len(points), -1)
    remap[used] = np.arange(len(used))
    vertices = points[used]
    faces = remap[hull.simplices]
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    outward = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) > 0.0
    faces = np.where(outward[:, None], faces, faces[:, [0, 2, 1]])
    # canonical order: each face starts at its smallest index, faces sorted
    shift = np.argmin(faces, axis=1)
    faces = np.stack([np.roll(f, -s) for f, s in zip(faces, shift, strict=True)])
    faces = faces[np.lexsort(faces.T[::-1])]
    return PalmMesh(vertices, faces)


def palm_mesh(spec: HandSpec) -> PalmMesh:
    """The palm of ``spec`` as a convex mesh (module docstring), in the hand base frame [m].

    Raises:
        HandModelError: the pads span no volume (e.g. all on one plane).
    """
    return _cached_mesh(spec.palm)


@lru_cache(maxsize=16)
def _cached_mesh(pads) -> PalmMesh:
    directions = _unit_directions(SUBDIVISIONS)
    points = np.vstack([np.asarray(p.center) + directions * np.asarray(p.radii) for p in pads])
    points = np.round(points / GRID) * GRID
    points = np.unique(points, axis=0)
    try:
        mesh = _hull(points)
    except Exception as err:  # Qhull refuses flat or degenerate input
        raise HandModelError(f"the palm pads span no volume: {err}") from None
    mesh.vertices.setflags(write=False)
    mesh.faces.setflags(write=False)
    return mesh


def obj_text(mesh: PalmMesh, name: str = "palm") -> str:
    """The mesh as Wavefront OBJ text (1-based faces; coordinates in metres)."""
    lines = [f"# {name}: generated by studio.hand.palm; do not edit by hand", f"o {name}"]
    lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    return "\n".join(lines) + "\n"
