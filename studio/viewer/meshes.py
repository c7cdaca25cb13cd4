"""Triangle meshes the viewer draws for rounded primitives: capsules and spheres.

viser's own icosphere has 1280 triangles at its default subdivision; the hand has 20
rounded parts and the 3D view runs on software WebGL on two cores, so the parts are drawn
as UV capsules of :data:`SEGMENTS` x 2 :data:`CAP_RINGS` bands instead (a sphere is a
capsule of length 0): 256 triangles each, smooth-shaded by viser from shared vertices.
Lengths in metres; the axis is ``+z`` through the origin.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

SEGMENTS = 16
"""Vertices around the axis."""
CAP_RINGS = 4
"""Latitude bands of each hemispherical end (pole excluded)."""


@lru_cache(maxsize=128)
def capsule_mesh(radius: float, length: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed capsule: a cylinder of ``length`` along ``+z`` centred at the origin with a
    hemisphere of ``radius`` on each end (``length = 0``: a sphere).

    Returns:
        Vertices [m] (v, 3) float32 and faces (f, 3) uint32, counter-clockwise from outside.
    """
    half = 0.5 * float(length)
    # latitudes from the bottom pole to the top pole; the equator ring doubles (cylinder)
    cap = np.linspace(-0.5 * np.pi, 0.0, CAP_RINGS + 1)[1:]  # bottom hemisphere rings
    rings = [(np.cos(a), np.sin(a), -half) for a in cap]
    rings += [(np.cos(a), -np.sin(a), half) for a in cap[::-1]]  # top hemisphere, equator up
    theta = 2.0 * np.pi * np.arange(SEGMENTS) / SEGMENTS
    ring_xyz = [
        np.stack(
            [
                radius * c * np.cos(theta),
                radius * c * np.sin(theta),
                offset + radius * s + 0 * theta,
            ],
            axis=-1,
        )
        for c, s, offset in rings
    ]
    bottom, top = np.array([[0.0, 0.0, -half - radius]]), np.array([[0.0, 0.0, half + radius]])
    vertices = np.vstack([bottom, *ring_xyz, top])
    faces = []
    n, k = SEGMENTS, np.arange(SEGMENTS)
    first = 1
    faces.append(np.stack([np.zeros(n, int), first + (k + 1) % n, first + k], axis=-1))
    for r in range(len(rings) - 1):
        a, b = first + r * n, first + (r + 1) * n
        faces.append(np.stack([a + k, a + (k + 1) % n, b + (k + 1) % n], axis=-1))
        faces.append(np.stack([a + k, b + (k + 1) % n, b + k], axis=-1))
    last, pole = first + (len(rings) - 1) * n, len(vertices) - 1
    faces.append(np.stack([last + k, last + (k + 1) % n, np.full(n, pole)], axis=-1))
    out_v, out_f = vertices.astype(np.float32), np.vstack(faces).astype(np.uint32)
    out_v.setflags(write=False)
    out_f.setflags(write=False)
    return out_v, out_f
