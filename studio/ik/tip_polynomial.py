"""Exact fingertip forward kinematics as a trigonometric polynomial, cheap for one configuration.

Every finger is a chain of four revolute joints, so with Rodrigues' formula each joint's
homogeneous transform is linear in ``(1, sin q_k, cos q_k)``::

    T_k(q_k) = G_k^1 + sin(q_k) G_k^s + cos(q_k) G_k^c

and the tip position ``T_1 T_2 T_3 T_4 p_tip`` is *multilinear* in the four basis vectors
``b_k = (1, sin q_k, cos q_k)``: ``x = C (b_1 kron b_2 kron b_3 kron b_4)`` with a constant
(3 x 81) coefficient matrix C per finger. This is the analytic FK of the paper's
``P_C0 = T1 T2 T3 T4 P_C4`` rearranged, not an approximation (agreement ~1e-16 m).

Why: the IK correction loop evaluates f(q) for a single configuration at every iteration.
The batched numpy FK of :class:`~studio.hand.kinematics.HandKinematics` is built for long
recordings (~40-50 us per call for one configuration, nearly all per-call overhead); this
form needs two trig calls, three outer products and one matmul into preallocated buffers
(~6 us; both measured by ``benchmarks/bench_ik.py``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from studio.errors import HandModelError
from studio.hand.joints import FINGERS, N_JOINTS
from studio.hand.kinematics import HandKinematics
from studio.hand.quaternions import skew

N_FINGERS = len(FINGERS)
N_TERMS = 3**4
"""Products b_1 kron b_2 kron b_3 kron b_4 of the four joints' (1, sin, cos) bases."""


def _joint_basis(placement: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(G^1, G^s, G^c), shape (3, 4, 4), of one revolute joint (placement then rotation)."""
    rotation = placement[:3, :3]
    cross = skew(axis)
    basis = np.zeros((3, 4, 4))
    basis[0] = placement
    basis[0, :3, :3] = rotation @ (np.eye(3) + cross @ cross)
    basis[1, :3, :3] = rotation @ cross
    basis[2, :3, :3] = -rotation @ cross @ cross
    return basis


def tip_coefficients(kinematics: HandKinematics) -> np.ndarray:
    """Coefficients C of every finger, shape (5, 3, 81) [m], read from the Pinocchio model.

    Uses only public parts of ``kinematics`` (its ``model``, ``spec`` and ``tip_frame_ids``).

    Raises:
        HandModelError: a finger is not a serial chain of four revolute joints.
    """
    model = kinematics.model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    coefficients = np.empty((N_FINGERS, 3, 3, 3, 3, 3))
    for f, finger in enumerate(kinematics.spec.fingers):
        bases, parent = [], 0
        for joint in finger.joints:
            jid = model.getJointId(joint.name)
            subspace = np.asarray(data.joints[jid].S, dtype=float).reshape(6)
            if model.parents[jid] != parent or model.joints[jid].nq != 1 or subspace[:3].any():
                raise HandModelError(f"joint {joint.name!r} is not a revolute link of its chain")
            placement = np.asarray(model.jointPlacements[jid].homogeneous, dtype=float)
            bases.append(_joint_basis(placement, subspace[3:]))
            parent = jid
        frame = model.frames[kinematics.tip_frame_ids[f]]
        if frame.parentJoint != parent:
            raise HandModelError(f"frame {finger.tip_name!r} is not on {finger.name}'s tip")
        tip = np.asarray(frame.placement.homogeneous, dtype=float)[:, 3]
        product = np.einsum("aij,bjk,ckl,dlm,m->iabcd", *bases, tip)
        coefficients[f] = product[:3]
    return np.ascontiguousarray(coefficients.reshape(N_FINGERS, 3, N_TERMS))


class TipPolynomial:
    """Fingertip positions x = C kron(b_1..b_4) for one hand; see the module docstring.

    Args:
        kinematics: the hand whose fingertips are modelled.

    Attributes:
        coefficients: C, shape (5, 3, 81) [m].
    """

    def __init__(self, kinematics: HandKinematics) -> None:
        self.coefficients = tip_coefficients(kinematics)
        self._check_against(kinematics)

    def _check_against(self, kinematics: HandKinematics) -> None:
        """Compare with the batched FK at fixed configurations; raise on any disagreement."""
        lower, upper = kinematics.spec.limits()
        fractions = np.linspace(0.0, 1.0, 7)[:, None]
        q = lower + fractions * (upper - lower)
        q[1::2] = q[1::2, ::-1]  # mix the joints' fractions along the chain
        reference = kinematics.fingertips(q)
        chains = q.reshape(len(q), N_FINGERS, 4).transpose(1, 2, 0)
        gap = max(
            np.abs(self.positions(q) - reference).max(),
            np.abs(self.chain_positions(chains) - reference.transpose(0, 2, 1)).max(),
        )
        if not gap < 1e-9:
            raise HandModelError(f"tip polynomial disagrees with the kinematics by {gap:.3g} m")

    def positions(self, q) -> np.ndarray:
        """Fingertip positions for many configurations (vectorised).

        Args:
            q: joint angles [rad], shape (n, 20) or (20,).

        Returns:
            Positions [m] in the hand base frame, shape (5, n, 3) (or (5, 3)).
        """
        q = np.asarray(q, dtype=float)
        single = q.ndim == 1
        q2d = q.reshape(-1, N_JOINTS)
        basis = np.stack([np.ones_like(q2d), np.sin(q2d), np.cos(q2d)], axis=-1)
        basis = basis.reshape(-1, N_FINGERS, 4, 3).transpose(1, 0, 2, 3)  # (5, n, 4, 3)
        terms = basis[:, :, 0]
        for k in (1, 2, 3):
            terms = (terms[..., :, None] * basis[:, :, k, None, :]).reshape(*terms.shape[:2], -1)
        tips = np.einsum("fxk,fnk->fnx", self.coefficients, terms)
        return tips[:, 0] if single else tips

    def chain_positions(self, q_chains) -> np.ndarray:
        """Fingertip positions for many configurations, frames last (the batched IK's layout).

        Args:
            q_chains: joint angles [rad] per finger, shape (5, 4, n) (joint, then frame).

        Returns:
            Positions [m] in the hand base frame, shape (5, 3, n).
        """
        q = np.asarray(q_chains, dtype=float)
        out = np.empty((N_FINGERS, 3, q.shape[-1]))
        self.chain_evaluator(q.shape[-1])(q, out)
        return out

    def evaluator(self) -> SingleTipEvaluator:
        """A single-configuration evaluator with its own preallocated buffers."""
        return SingleTipEvaluator(self.coefficients)

    def chain_evaluator(self, n_frames: int) -> ChainTipEvaluator:
        """An evaluator of n_frames configurations at once (frames last), own buffers."""
        return ChainTipEvaluator(self.coefficients, n_frames)


class SingleTipEvaluator:
    """f(q) for one configuration at a time, written into a caller's (5, 3, 1) array.

    All temporaries are preallocated and all views onto them are made once, so a call is
    six numpy kernels (sin, cos, three outer products, one batched matmul) and no
    allocation. Not thread-safe: every solver run makes its own evaluator.

    Args:
        coefficients: C, shape (5, 3, 81) [m].
    """

    def __init__(self, coefficients: np.ndarray) -> None:
        self._coefficients = np.ascontiguousarray(coefficients)
        basis = np.ones((N_JOINTS, 3))  # rows (1, sin q, cos q); column 0 stays 1
        self._basis, self._sin, self._cos = basis, basis[:, 1], basis[:, 2]
        per_joint = basis.reshape(N_FINGERS, 4, 3)
        self._b1, self._b2 = per_joint[:, 0, :, None], per_joint[:, 1, None, :]
        self._b3, self._b4 = per_joint[:, 2, None, :], per_joint[:, 3, None, :]
        self._t12 = np.empty((N_FINGERS, 3, 3))
        self._t123 = np.empty((N_FINGERS, 9, 3))
        self._t1234 = np.empty((N_FINGERS, 27, 3))
        self._t12_col = self._t12.reshape(N_FINGERS, 9, 1)
        self._t123_col = self._t123.reshape(N_FINGERS, 27, 1)
        self._t1234_col = self._t1234.reshape(N_FINGERS, N_TERMS, 1)

    def __call__(self, q: np.ndarray, out: np.ndarray) -> None:
        """Write the tip positions [m] of q [rad] (shape (20,)) into ``out`` (5, 3, 1)."""
        np.sin(q, out=self._sin)
        np.cos(q, out=self._cos)
        # outer products as (k, 1) @ (1, 3) matmuls: measured faster than broadcasting here
        np.matmul(self._b1, self._b2, out=self._t12)
        np.matmul(self._t12_col, self._b3, out=self._t123)
        np.matmul(self._t123_col, self._b4, out=self._t1234)
        np.matmul(self._coefficients, self._t1234_col, out=out)


class ChainTipEvaluator:
    """f(q) for n configurations at once, frames last: q (5, 4, n) -> tips (5, 3, n).

    Contracts ``x = sum_ab (b_1 kron b_2)_ab [C_ab (b_3 kron b_4)]``: per finger one
    (27 x 9) @ (9 x n) matmul and 9-term products, about half the work of the full 81-term
    product (measured faster than it at n = 33). Two trig calls, two outer products, the
    matmul, one product and one sum, into buffers allocated once for the fixed n. Not
    thread-safe: every solve makes its own.

    Args:
        coefficients: C, shape (5, 3, 81) [m].
        n_frames: n, the number of configurations of every call.
    """

    def __init__(self, coefficients: np.ndarray, n_frames: int) -> None:
        n = int(n_frames)
        # C with rows (x, b_1 b_2 term) and columns (b_3 b_4 term)
        self._proximal_major = np.ascontiguousarray(coefficients).reshape(N_FINGERS, 27, 9)
        basis = np.ones((N_FINGERS, 4, 3, n))  # (1, sin q, cos q) per joint and frame
        self._sin, self._cos = basis[:, :, 1], basis[:, :, 2]
        self._b1, self._b2 = basis[:, 0, :, None, :], basis[:, 1, None, :, :]
        self._b3, self._b4 = basis[:, 2, :, None, :], basis[:, 3, None, :, :]
        self._distal = np.empty((N_FINGERS, 3, 3, n))
        self._proximal = np.empty((N_FINGERS, 3, 3, n))
        self._partial = np.empty((N_FINGERS, 27, n))
        self._distal_rows = self._distal.reshape(N_FINGERS, 9, n)
        self._proximal_rows = self._proximal.reshape(N_FINGERS, 1, 9, n)
        self._partial_rows = self._partial.reshape(N_FINGERS, 3, 9, n)

    def __call__(self, q: np.ndarray, out: np.ndarray) -> None:
        """Write the tips [m] of q [rad] (shape (5, 4, n)) into ``out`` (5, 3, n)."""
        np.sin(q, out=self._sin)
        np.cos(q, out=self._cos)
        np.multiply(self._b3, self._b4, out=self._distal)
        np.matmul(self._proximal_major, self._distal_rows, out=self._partial)
        np.multiply(self._b1, self._b2, out=self._proximal)
        np.multiply(self._partial_rows, self._proximal_rows, out=self._partial_rows)
        np.add.reduce(self._partial_rows, axis=2, out=out)
