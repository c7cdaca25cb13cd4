"""Damped-least-squares IK on Pinocchio's Jacobians: the reference for the TS solver.

Every correction step recomputes the Jacobians at the current q (one
``pin.computeJointJacobians`` + ``pin.updateFramePlacements`` pass, which also gives the tip
positions x_m) and solves ``dq = J^T (J J^T + lambda^2 I)^-1 u`` per finger. It runs in the
same correction loop (:mod:`studio.ik._loop`) as :class:`~studio.ik.ts.TSInverseKinematics`,
with the same tolerance, step budget, start (or per-frame initial guesses) and joint-limit
clipping, so the two differ only in how dq and f(q) are obtained. It has no batched mode: it
is the reference, solving frame after frame as a per-step-Jacobian IK does.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from studio.errors import NotFittedError
from studio.hand.joints import JOINT_NAMES
from studio.hand.kinematics import HandKinematics

from . import _checks
from ._loop import track
from .result import IKResult


class DLSInverseKinematics:
    """Damped-least-squares IK of all five fingers with Pinocchio Jacobians at every step.

    Hyperparameters (stored untouched; checked by :meth:`fit`):

    Args:
        damping: lambda [m/rad], >= 0; small (1e-3) so the step is nearly Gauss-Newton
            away from singularities and bounded near them.
        eps: per-finger tip tolerance that ends a frame's correction loop [m], > 0.
        max_steps: correction-step budget per frame, >= 1.
        undo_worsening_steps: as in :class:`~studio.ik.ts.TSInverseKinematics`.
        kinematics: the hand; None: the default hand at scale 1.

    Attributes (after :meth:`fit`):
        kinematics_: the hand used.
        lower_, upper_: joint limits [rad], shape (20,).
    """

    def __init__(
        self,
        damping: float = 1e-3,
        eps: float = 1e-4,
        max_steps: int = 20,
        undo_worsening_steps: bool = True,
        kinematics: HandKinematics | None = None,
    ) -> None:
        self.damping = damping
        self.eps = eps
        self.max_steps = max_steps
        self.undo_worsening_steps = undo_worsening_steps
        self.kinematics = kinematics

    def _checked_params(self) -> dict:
        return {
            "damping": _checks.check_real(
                "damping", self.damping, 0.0, unit=" [m/rad]", closed=True
            ),
            "eps": _checks.check_real("eps", self.eps, 0.0, unit=" [m]"),
            "max_steps": _checks.check_int("max_steps", self.max_steps, 1),
            "undo": _checks.check_bool("undo_worsening_steps", self.undo_worsening_steps),
        }

    def fit(self, q_samples=None) -> DLSInverseKinematics:
        """Check the hyperparameters and set up the hand; DLS learns nothing from data.

        Args:
            q_samples: ignored if None; else checked like the TS solver's (n, 20) [rad], so
                both solvers can be fitted by the same code.

        Returns:
            self.
        """
        self._checked_params()
        kinematics = _checks.resolve_kinematics(self.kinematics)
        if q_samples is not None:
            _checks.check_q_samples(q_samples, 1)
        self.kinematics_ = kinematics
        self.lower_, self.upper_ = kinematics.spec.limits()
        return self

    def solve(self, x_targets, q0) -> IKResult:
        """Joint trajectory tracking fingertip targets; same API as the TS solver.

        Args:
            x_targets: fingertip targets [m], shape (5, n, 3).
            q0: start configuration [rad], shape (20,), or one initial guess per frame,
                shape (n, 20) (then every frame's correction loop starts from its own
                guess instead of the previous frame's solution); clipped into the limits.

        Returns:
            :class:`IKResult`.

        Raises:
            NotFittedError: before :meth:`fit`.
            ParameterError: malformed targets or start.
        """
        if not hasattr(self, "kinematics_"):
            raise NotFittedError("this DLSInverseKinematics is not fitted yet; call fit() first")
        params = self._checked_params()
        targets = _checks.check_targets(x_targets)
        start = _checks.check_start(q0, self.lower_, self.upper_, targets.shape[1])
        model = _PinocchioIteration(self.kinematics_, params["damping"])
        return track(
            model,
            targets,
            start,
            gain=1.0,
            eps=params["eps"],
            max_steps=params["max_steps"],
            lower=self.lower_,
            upper=self.upper_,
            undo_worsening_steps=params["undo"],
        )

    def predict(self, x_targets, q0) -> np.ndarray:
        """Only the joint trajectory of :meth:`solve`, shape (n, 20) [rad]."""
        return self.solve(x_targets, q0).q


class _PinocchioIteration:
    """One Pinocchio pass per f(q) (tips and Jacobians); dq by the damped normal equations."""

    def __init__(self, kinematics: HandKinematics, damping: float) -> None:
        model = kinematics.model
        self._model, self._data = model, model.createData()
        joints = [model.joints[model.getJointId(name)] for name in JOINT_NAMES]
        self._q_index = np.array([j.idx_q for j in joints])
        v_index = np.array([j.idx_v for j in joints]).reshape(-1, 4)
        self._frames = kinematics.tip_frame_ids
        n_fingers = len(self._frames)
        self._rows, self._columns = np.arange(n_fingers)[:, None], v_index
        self._full = np.empty((n_fingers, 6, model.nv))
        self._jacobian_t = np.empty((n_fingers, 4, 3))  # J^T per finger
        self._gram = np.empty((n_fingers, 3, 3))
        self._damping_sq = damping**2 * np.eye(3)
        self._q_pin = pin.neutral(model)
        self._q = np.empty(0)

    def bind(self, q: np.ndarray) -> None:
        self._q = q

    def tips(self, out: np.ndarray) -> None:
        model, data = self._model, self._data
        self._q_pin[self._q_index] = self._q
        pin.computeJointJacobians(model, data, self._q_pin)
        pin.updateFramePlacements(model, data)
        for f, frame in enumerate(self._frames):
            self._full[f] = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
            out[f, :, 0] = data.oMf[frame].translation
        # (5, 4, 3): the advanced indices (rows, columns) come first, then the 3 linear rows
        self._jacobian_t[...] = self._full[self._rows, :3, self._columns]

    def step(self, u: np.ndarray, out: np.ndarray) -> None:
        jacobian = np.swapaxes(self._jacobian_t, 1, 2)
        np.matmul(jacobian, self._jacobian_t, out=self._gram)
        self._gram += self._damping_sq
        np.matmul(self._jacobian_t, np.linalg.solve(self._gram, u), out=out)
