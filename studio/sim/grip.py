"""How a simulated hand holds its object: which links touch, and whether fingers go round it.

A finger *wraps* an elongated object when it reaches past the object's side, away from the
palm: seen along the object's axis, the angle between the direction from the axis to the
palm's nearest point and the direction from the axis to the finger's contact is its
:func:`wrap_angles` value, 0 deg on the palm side, 90 deg at the side (a finger lying *on
top* of the object, pressing on it from above), 180 deg straight opposite the palm. A power
grasp of a cylinder-like object holds it when each long finger reaches beyond the side.

Contacts here are the exact nearest points of MuJoCo's ``mj_geomDistance`` between each
hand geom and each object geom that are within ``tolerance`` of touching, so a finger
pushed a hair off the surface by the contact forces of the last step still counts.
Positions are in the hand base frame [m]; angles in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco  # type: ignore[import-untyped]
import numpy as np

from studio.hand.joints import FINGERS
from studio.sim.objects import AXIAL_KINDS
from studio.sim.scene import Scene

CONTACT_TOLERANCE = 0.001
"""A link counts as touching when it is at most this far from the object [m]."""


@dataclass(frozen=True)
class LinkContact:
    """One hand link touching the object.

    Attributes:
        finger: the finger's name, or ``"palm"``.
        link: the link's place in its finger (0 knuckle, 1-3 phalanges), -1 for the palm.
        distance: signed distance to the object [m] (negative: pressing in).
        point: the nearest point on the object [m], shape (3,).
    """

    finger: str
    link: int
    distance: float
    point: np.ndarray


def link_contacts(scene: Scene, tolerance: float = CONTACT_TOLERANCE) -> list[LinkContact]:
    """Every hand link within ``tolerance`` of the object at the scene's current state."""
    out = []
    fromto = np.zeros(6)
    for geom in scene.hand_geoms:
        best, point = np.inf, None
        for other in scene.object_geoms:
            d = mujoco.mj_geomDistance(
                scene.model, scene.data, int(geom), int(other), tolerance + 0.01, fromto
            )
            if d < best:
                best, point = d, fromto[3:].copy()
        if best <= tolerance and point is not None:
            f = int(scene.finger_of_geom[geom])
            out.append(
                LinkContact(
                    FINGERS[f] if f >= 0 else "palm",
                    int(scene.link_of_geom[geom]),
                    float(best),
                    point,
                )
            )
    return out


def touching_fingers(contacts: list[LinkContact]) -> tuple[str, ...]:
    """The fingers (FINGERS order) with at least one touching link."""
    names = {c.finger for c in contacts}
    return tuple(f for f in FINGERS if f in names)


def contact_angles(
    scene: Scene, contacts: list[LinkContact], position, rotation
) -> dict[str, list[float]]:
    """Per touching finger, the signed angle round the object's axis of each of its touching
    links [deg] in (-180, 180]: 0 towards the palm's nearest point, the sign the sense of
    rotation about the object's +z. Empty for objects that are not cylinder-like.

    Args:
        scene: the scene (its kinematics current).
        contacts: :func:`link_contacts` of that state.
        position: object frame origin [m], shape (3,).
        rotation: object frame axes (columns) in the base frame, shape (3, 3).
    """
    if scene.obj.kind not in AXIAL_KINDS:
        return {}
    axis = np.asarray(rotation, dtype=float)[:, 2]
    origin = np.asarray(position, dtype=float)

    def radial(p: np.ndarray) -> np.ndarray:
        v = p - origin
        v = v - (v @ axis) * axis
        return v / np.linalg.norm(v)

    zero = radial(_palm_point(scene))
    side = np.cross(axis, zero)
    out: dict[str, list[float]] = {}
    for c in contacts:
        if c.finger == "palm":
            continue
        r = radial(c.point)
        out.setdefault(c.finger, []).append(float(np.degrees(np.arctan2(r @ side, r @ zero))))
    return out


def wrap_angles(angles: dict[str, list[float]]) -> dict[str, float]:
    """Per finger, how far round it reaches: the largest ``|angle|`` [deg] (module docstring)."""
    return {f: max(abs(a) for a in values) for f, values in angles.items() if values}


def largest_gap(angles: dict[str, list[float]]) -> float:
    """The widest arc round the axis [deg] free of contacts, the palm (0 deg) counted.

    Under 180 deg the hand encloses the object's cross-section: it cannot leave sideways
    without pushing on a contact. Fingers lying on top of a cylinder (all near +90 deg) with
    the palm at 0 leave a gap of about 270 deg.
    """
    values = np.sort(np.mod([0.0] + [a for v in angles.values() for a in v], 360.0))
    gaps = np.diff(np.append(values, values[0] + 360.0))
    return float(gaps.max())


def _palm_point(scene: Scene) -> np.ndarray:
    """The point of the object nearest to the palm [m], shape (3,)."""
    palm = next(g for g in scene.hand_geoms if scene.finger_of_geom[g] < 0)
    fromto, best, point = np.zeros(6), np.inf, np.zeros(3)
    for other in scene.object_geoms:
        d = mujoco.mj_geomDistance(scene.model, scene.data, int(palm), int(other), 1.0, fromto)
        if d < best:
            best, point = d, fromto[3:].copy()
    return point
