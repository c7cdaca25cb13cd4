"""Forward kinematics and fingertip Jacobians of the hand, on Pinocchio.

The Pinocchio model is built from the generated URDF (:func:`urdf_from_spec`) and is the
single source of the kinematics: the batched numpy path reads its joint placements, joint
axes and tip-frame placements from that model, then evaluates the paper's product of
homogeneous transforms ``P_C0 = T1 T2 T3 T4 P_C4`` for all fingers and all samples at once.
``method="pinocchio"`` loops ``pin.framesForwardKinematics`` per sample, as the reference.

Arrays use the studio's joint order (:data:`studio.hand.joints.JOINT_NAMES`); Pinocchio
orders its joints differently (URDF tree order), so use :meth:`HandKinematics.pinocchio_q`
before calling Pinocchio directly. Positions are in metres in the hand base frame
(:mod:`studio.hand.spec`); finger order is index, middle, ring, pinkie, thumb.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from studio.errors import HandModelError, choices
from studio.hand.generate import urdf_from_spec
from studio.hand.joints import FINGERS, JOINT_NAMES, N_JOINTS, finger_joint_indices
from studio.hand.quaternions import skew, wxyz_from_matrix
from studio.hand.spec import DEFAULT_HAND, HandSpec

METHODS = ("batched", "pinocchio")
_N_FINGERS = len(FINGERS)


class TipFrames(NamedTuple):
    """Fingertip poses in the hand base frame.

    Attributes:
        positions: tip positions [m], shape (5, n, 3) (or (5, 3) for a single q).
        rotations: tip orientations (columns = tip axes in the base frame), (5, n, 3, 3).
        wxyz: the same orientations as unit quaternions, scalar first, w >= 0, (5, n, 4).
            Convert with :func:`studio.hand.quaternions.xyzw_from_wxyz` for scipy/Foxglove.
    """

    positions: np.ndarray
    rotations: np.ndarray
    wxyz: np.ndarray


class _Chain(NamedTuple):
    """Batched FK result; the optional parts are None unless requested."""

    tip_positions: np.ndarray  # (5, n, 3)
    tip_rotations: np.ndarray | None  # (5, n, 3, 3)
    joint_origins: np.ndarray | None  # (5, n, 4, 3)
    joint_axes: np.ndarray | None  # (5, n, 4, 3), unit, base frame


def _se3_matrix(placement: pin.SE3) -> np.ndarray:
    return np.asarray(placement.homogeneous, dtype=float).copy()


class HandKinematics:
    """Fingertip kinematics of a (possibly scaled) hand.

    Args:
        spec: the hand definition.
        scale: hand-size factor; every length of ``spec`` is multiplied by it.

    Attributes:
        spec: the scaled spec actually modelled.
        urdf: the URDF text the Pinocchio model was built from.
        model: the ``pin.Model``.
    """

    def __init__(self, spec: HandSpec = DEFAULT_HAND, scale: float = 1.0) -> None:
        self.spec = spec.scaled(float(scale))
        self.scale = float(scale)
        self.urdf = urdf_from_spec(self.spec)
        self.model = pin.buildModelFromXML(self.urdf)
        self.data = self.model.createData()
        joints = [self.model.joints[self.model.getJointId(name)] for name in JOINT_NAMES]
        self._q_index = np.array([j.idx_q for j in joints])
        self._v_index = np.array([j.idx_v for j in joints])
        self.tip_frame_ids = tuple(self.model.getFrameId(f.tip_name) for f in self.spec.fingers)
        self._read_chains()

    def _read_chains(self) -> None:
        """Joint placements (5, 4, 4, 4), axes (5, 4, 3) and tip placements from Pinocchio."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, pin.neutral(model))
        self._placements = np.empty((_N_FINGERS, 4, 4, 4))
        self._axes = np.empty((_N_FINGERS, 4, 3))
        self._tips = np.empty((_N_FINGERS, 4, 4))
        for f, finger in enumerate(self.spec.fingers):
            parent = 0
            for k, joint in enumerate(finger.joints):
                jid = model.getJointId(joint.name)
                if model.parents[jid] != parent or model.joints[jid].nq != 1:
                    raise HandModelError(f"joint {joint.name!r} is not a 1-dof link of its chain")
                subspace = np.asarray(data.joints[jid].S, dtype=float).reshape(6)
                if np.abs(subspace[:3]).max() > 0.0:
                    raise HandModelError(f"joint {joint.name!r} is not revolute")
                self._placements[f, k] = _se3_matrix(model.jointPlacements[jid])
                self._axes[f, k] = subspace[3:]
                parent = jid
            frame = model.frames[self.tip_frame_ids[f]]
            if frame.parentJoint != parent:
                raise HandModelError(f"frame {finger.tip_name!r} is not on {finger.name}'s tip")
            self._tips[f] = _se3_matrix(frame.placement)
        # T_k(q) = [[P_k (I + sin q K_k + (1 - cos q) K_k^2), t_k], [0, 1]] with P_k, t_k the
        # joint placement and K_k = [axis_k]_x (Rodrigues): keep P_k, P_k K_k, P_k K_k^2,
        # with a trailing sample axis for broadcasting.
        rot = self._placements[..., :3, :3]
        cross = skew(self._axes)
        self._rodrigues = tuple(m[..., None] for m in (rot, rot @ cross, rot @ cross @ cross))
        self._offsets = self._placements[..., :3, 3]

    # ------------------------------------------------------------------ input handling

    @staticmethod
    def _as_q(q) -> tuple[np.ndarray, bool]:
        """Validate q [rad], shape (20,) or (n, 20); return it as (n, 20) and 'was 1-D'."""
        try:
            values = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as err:
            raise HandModelError(
                f"q must be a numeric array [rad]; got {type(q).__name__}"
            ) from err
        single = values.ndim == 1
        if values.shape[-1:] != (N_JOINTS,) or values.ndim not in (1, 2):
            raise HandModelError(
                f"q must have shape ({N_JOINTS},) or (n, {N_JOINTS}) [rad]; got {values.shape}"
            )
        values = values.reshape(-1, N_JOINTS)
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            raise HandModelError(
                f"q of shape {np.shape(q)} has NaN/inf in {int(bad.sum())} sample(s), "
                f"first at row {int(np.argmax(bad))}"
            )
        return values, single

    @staticmethod
    def _check_method(method: str) -> None:
        if method not in METHODS:
            raise HandModelError(f"unknown method {method!r}; valid methods: {choices(METHODS)}")

    def pinocchio_q(self, q) -> np.ndarray:
        """Reorder studio-ordered joint angles into Pinocchio's configuration order.

        Args:
            q: joint angles [rad], shape (20,) or (n, 20), in :data:`JOINT_NAMES` order.

        Returns:
            Configurations for ``self.model``, shape (nq,) or (n, nq).
        """
        values, single = self._as_q(q)
        out = np.zeros((values.shape[0], self.model.nq))
        out[:, self._q_index] = values
        return out[0] if single else out

    # ------------------------------------------------------------------ forward kinematics

    def _batched_chain(
        self, q2d: np.ndarray, rotations: bool = False, joints: bool = False
    ) -> _Chain:
        """P_C0 = T1 T2 T3 T4 P_C4 for all fingers and samples at once (no per-sample loop).

        Rotation blocks are kept as (5, 3, 3, n) arrays (samples last, contiguous) and the
        products of the homogeneous transforms are done block-wise with einsum.
        """
        n = q2d.shape[0]
        angles = q2d.reshape(n, _N_FINGERS, 4).transpose(1, 2, 0)[:, :, None, None]
        base, first, second = self._rodrigues
        local = base + np.sin(angles) * first + (1.0 - np.cos(angles)) * second
        rot = local[:, 0]  # (5, 3, 3, n): rotation of T1
        pos = np.broadcast_to(self._offsets[:, 0, :, None], (_N_FINGERS, 3, n))
        origins = [pos]
        axes = [np.einsum("fijn,fj->fin", rot, self._axes[:, 0])] if joints else []
        for k in (1, 2, 3):
            pos = pos + np.einsum("fijn,fj->fin", rot, self._offsets[:, k])
            rot = np.einsum("fijn,fjkn->fikn", rot, local[:, k])
            if joints:
                origins.append(pos)
                axes.append(np.einsum("fijn,fj->fin", rot, self._axes[:, k]))
        tip_pos = pos + np.einsum("fijn,fj->fin", rot, self._tips[:, :3, 3])
        return _Chain(
            tip_pos.transpose(0, 2, 1),
            np.einsum("fijn,fjk->fnik", rot, self._tips[:, :3, :3]) if rotations else None,
            np.stack(origins, axis=1).transpose(0, 3, 1, 2) if joints else None,
            np.stack(axes, axis=1).transpose(0, 3, 1, 2) if joints else None,
        )

    def _pinocchio_tips(self, q2d: np.ndarray) -> np.ndarray:
        """Tip poses (5, n, 4, 4) by looping pin.framesForwardKinematics over samples."""
        q_pin = self.pinocchio_q(q2d).reshape(-1, self.model.nq)
        tips = np.empty((_N_FINGERS, q2d.shape[0], 4, 4))
        for i, qi in enumerate(q_pin):
            pin.framesForwardKinematics(self.model, self.data, qi)
            for f, fid in enumerate(self.tip_frame_ids):
                tips[f, i] = self.data.oMf[fid].homogeneous
        return tips

    def _tip_poses(
        self, q, method: str, rotations: bool
    ) -> tuple[np.ndarray, np.ndarray | None, bool]:
        """Tip positions (5, n, 3), rotations (5, n, 3, 3) or None, and 'q was 1-D'."""
        self._check_method(method)
        q2d, single = self._as_q(q)
        if method == "pinocchio":
            tips = self._pinocchio_tips(q2d)
            return tips[..., :3, 3], tips[..., :3, :3], single
        chain = self._batched_chain(q2d, rotations=rotations)
        return chain.tip_positions, chain.tip_rotations, single

    def fingertips(self, q, method: str = "batched") -> np.ndarray:
        """Fingertip positions for a whole recording in one call.

        Args:
            q: joint angles [rad], shape (n, 20) (or (20,)), in :data:`JOINT_NAMES` order.
            method: ``"batched"`` (vectorised numpy FK) or ``"pinocchio"`` (reference loop).

        Returns:
            Positions [m] in the hand base frame, shape (5, n, 3) (or (5, 3)).
        """
        positions, _, single = self._tip_poses(q, method, rotations=False)
        return np.ascontiguousarray(positions[:, 0] if single else positions)

    def tip_frames(self, q, method: str = "batched") -> TipFrames:
        """Fingertip positions and orientations (rotation matrices and wxyz quaternions).

        Args:
            q: joint angles [rad], shape (n, 20) (or (20,)).
            method: ``"batched"`` or ``"pinocchio"``.

        Returns:
            A :class:`TipFrames` with shapes (5, n, 3), (5, n, 3, 3), (5, n, 4)
            (the n axis dropped for a 1-D q).
        """
        positions, rotations, single = self._tip_poses(q, method, rotations=True)
        assert rotations is not None
        if single:
            positions, rotations = positions[:, 0], rotations[:, 0]
        positions, rotations = np.ascontiguousarray(positions), np.ascontiguousarray(rotations)
        return TipFrames(positions, rotations, wxyz_from_matrix(rotations))

    # ------------------------------------------------------------------ Jacobians

    def _jacobians(self, q, method: str, fingers: tuple[str, ...]) -> tuple[np.ndarray, bool]:
        """Jacobians (len(fingers), n, 3, 4) of the requested fingers, and 'q was 1-D'."""
        self._check_method(method)
        q2d, single = self._as_q(q)
        rows = [FINGERS.index(f) for f in fingers]
        if method == "batched":
            chain = self._batched_chain(q2d, joints=True)
            assert chain.joint_origins is not None and chain.joint_axes is not None
            arms = chain.tip_positions[rows, :, None] - chain.joint_origins[rows]
            return np.cross(chain.joint_axes[rows], arms).transpose(0, 1, 3, 2), single
        jac = np.empty((len(rows), q2d.shape[0], 3, 4))
        columns = [self._v_index[finger_joint_indices(f)] for f in fingers]
        for i, qi in enumerate(self.pinocchio_q(q2d).reshape(-1, self.model.nq)):
            for r, row in enumerate(rows):
                full = pin.computeFrameJacobian(
                    self.model, self.data, qi, self.tip_frame_ids[row], pin.LOCAL_WORLD_ALIGNED
                )
                jac[r, i] = full[:3, columns[r]]
        return jac, single

    def jacobians(self, q, method: str = "pinocchio") -> np.ndarray:
        """Positional Jacobians of every fingertip w.r.t. its finger's four joints.

        Args:
            q: joint angles [rad], shape (20,) or (n, 20).
            method: ``"pinocchio"`` (``pin.computeFrameJacobian``, LOCAL_WORLD_ALIGNED) or
                ``"batched"`` (axis x lever arm from the batched FK, all samples at once).

        Returns:
            d tip / d q_finger [m / rad] in the base frame, columns in the finger's joint
            order, shape (5, 3, 4) (or (5, n, 3, 4)).
        """
        jac, single = self._jacobians(q, method, FINGERS)
        return jac[:, 0] if single else jac

    def finger_jacobian(self, q, finger: str, method: str = "pinocchio") -> np.ndarray:
        """Positional Jacobian of one fingertip w.r.t. that finger's four joints.

        Args:
            q: joint angles [rad], shape (20,) or (n, 20).
            finger: one of :data:`FINGERS`.
            method: ``"pinocchio"`` or ``"batched"``.

        Returns:
            d tip / d q_finger [m / rad] in the base frame, shape (3, 4) (or (n, 3, 4)).
        """
        if finger not in FINGERS:
            raise HandModelError(f"unknown finger {finger!r}; valid fingers: {choices(FINGERS)}")
        jac, single = self._jacobians(q, method, (finger,))
        return jac[0, 0] if single else jac[0]
