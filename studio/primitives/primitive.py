"""A grasp primitive: TS models of one grasp type learned from several demonstrations."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from studio.errors import NotFittedError, ParameterError, choices
from studio.fuzzy import TimeClusterModel, fit_jointly
from studio.hand.joints import FINGER_JOINTS, FINGERS, JOINT_INDEX
from studio.primitives.normalise import DEFAULT_STEPS, normalised_demo, step_times
from studio.recordings.recording import Recording

COMBINE_MODES = ("pooled", "mean", "nearest")
"""How demonstrations make one model (method.md section 5):

- ``pooled``: one TS model fitted to all demonstrations at once; V is its centre matrix.
- ``mean``: one TS model per demonstration; V is the mean of their time-sorted centres.
- ``nearest``: one TS model per demonstration, all kept; a grasp is as far from the
  primitive as from its nearest demonstration.
In every mode the trajectory model used for replay and plots is the pooled fit.
"""

FINGER_JOINT_COLUMNS = np.array([[JOINT_INDEX[j] for j in FINGER_JOINTS[f]] for f in FINGERS])
"""(5, 4): each finger's joint columns, for the joint-angle product spaces (t, q1..q4)."""


class GraspPrimitive:
    """The learned model of one grasp type.

    Args:
        label: grasp label.
        model_params: TimeClusterModel hyperparameters (n_clusters, m, m_proj, method, ...).
        combine: one of COMBINE_MODES.
        n_steps: time steps each demonstration is normalised to (33 in the paper).

    Learned attributes:
        fingertip_model_: TimeClusterModel of the five fingertips, t in 1..N -> (5, ., 3) [m].
        joint_model_: TimeClusterModel of each finger's joint angles -> (5, ., 4) [rad].
        centers_: the cluster-centre matrix V, shape (5, c, 3) [m] (eq. 10).
        demo_centers_: each demonstration's own V, shape (D, 5, c, 3) [m].
        n_demos_: number of demonstrations D.
        duration_: mean duration of the demonstrations [s] (normalised time 1..N spans it;
            1.0 when fitted from arrays without durations).
    """

    def __init__(
        self,
        label: str,
        model_params: dict[str, Any] | None = None,
        combine: str = "pooled",
        n_steps: int = DEFAULT_STEPS,
    ) -> None:
        self.label = label
        self.model_params = dict(model_params or {})
        self.combine = combine
        self.n_steps = n_steps

    # ------------------------------------------------------------------ fitting
    def _check(self) -> None:
        if self.combine not in COMBINE_MODES:
            raise ParameterError(
                f"unknown combine mode {self.combine!r}; valid: {choices(COMBINE_MODES)}"
            )

    def fit_arrays(
        self, tips: np.ndarray, q: np.ndarray, durations=None, lazy_joints: bool = False
    ) -> GraspPrimitive:
        """Fit from normalised demonstrations.

        Args:
            tips: fingertips [m], shape (D, 5, N, 3).
            q: joint angles [rad], shape (D, N, 20).
            durations: each demonstration's duration [s], shape (D,), or None (1 s).
            lazy_joints: fit the joint-angle model on first use (``joint_model_``,
                ``joint_angles``) instead of now: a live refit that only draws fingertips
                skips it. The models are the same either way.
        """
        self._check()
        tips = np.asarray(tips, dtype=float)
        q = np.asarray(q, dtype=float)
        if tips.ndim != 4 or tips.shape[1:] != (5, self.n_steps, 3):
            raise ParameterError(
                f"fingertips must have shape (D, 5, {self.n_steps}, 3), got {tips.shape}"
            )
        n_demos = tips.shape[0]
        t = step_times(self.n_steps)
        t_pooled = np.tile(t, n_demos)
        pooled_tips = tips.transpose(1, 0, 2, 3).reshape(5, n_demos * self.n_steps, 3)
        finger_q = q[:, :, FINGER_JOINT_COLUMNS]  # (D, N, 5, 4)
        pooled_q = finger_q.transpose(2, 0, 1, 3).reshape(5, n_demos * self.n_steps, 4)
        if lazy_joints:
            self.fingertip_model_ = TimeClusterModel(**self.model_params).fit(t_pooled, pooled_tips)
            self._joint_problem = (t_pooled, pooled_q)
            self._joint_model = None
        else:  # fingertip and joint-angle problems in one batched clustering (same times, params)
            self.fingertip_model_, self._joint_model = fit_jointly(
                [TimeClusterModel(**self.model_params), TimeClusterModel(**self.model_params)],
                t_pooled,
                [pooled_tips, pooled_q],
            )
            self._joint_problem = None
        self._centers = None
        if self.combine == "pooled":
            self._demo_centers = self.fingertip_model_.output_centers_[None]
            self._per_demo_problem = None
        else:  # fitted on first use: a live refit of the plots does not need them
            self._demo_centers = None
            self._per_demo_problem = (t, np.array(tips, dtype=float))
        self.n_demos_ = n_demos
        self.duration_ = 1.0 if durations is None else float(np.mean(durations))
        return self

    def fit(self, demos: Sequence[Recording], kinematics_for_scale) -> GraspPrimitive:
        """Fit from recordings (normalised to ``n_steps`` and put through the hand model)."""
        if not demos:
            raise ParameterError(f"grasp {self.label!r}: no demonstrations to fit")
        pairs = [normalised_demo(r, kinematics_for_scale, self.n_steps) for r in demos]
        return self.fit_arrays(
            np.stack([p[0] for p in pairs]),
            np.stack([p[1] for p in pairs]),
            [r.duration for r in demos],
        )

    # ------------------------------------------------------------------ lazily fitted parts
    def _lazy(self, value_key: str, problem_key: str, fit, name: str):
        """The attribute ``value_key``, first fitted from ``problem_key``'s arguments when
        ``fit_arrays`` left it for later (AttributeError when never fitted)."""
        problem = self.__dict__.get(problem_key)
        if problem is not None:
            setattr(self, value_key, fit(*problem))
            setattr(self, problem_key, None)
        value = self.__dict__.get(value_key)
        if value is None:
            raise AttributeError(f"grasp primitive {self.label!r} is not fitted ({name})")
        return value

    @property
    def joint_model_(self) -> TimeClusterModel:
        """TimeClusterModel of each finger's joint angles, t in 1..N -> (5, ., 4) [rad]."""
        return self._lazy("_joint_model", "_joint_problem", self._fit_joints, "joint_model_")

    def _fit_joints(self, t_pooled: np.ndarray, pooled_q: np.ndarray) -> TimeClusterModel:
        return TimeClusterModel(**self.model_params).fit(t_pooled, pooled_q)

    @joint_model_.setter
    def joint_model_(self, value: TimeClusterModel) -> None:
        self._joint_model = value
        self._joint_problem = None

    @property
    def joints_fitted(self) -> bool:
        """Whether the joint-angle model exists yet (see ``lazy_joints``)."""
        return self.__dict__.get("_joint_model") is not None

    # ------------------------------------------------------------------ centre matrices
    @property
    def demo_centers_(self) -> np.ndarray:
        """Each demonstration's own V, (D, 5, c, 3) [m].

        For ``combine`` mean or nearest, every demonstration is clustered in its own product
        spaces (one vectorised fit) the first time this or ``centers_`` is read, not in
        ``fit``: a live refit that only draws the model stays fast. Deterministic either way.
        """
        return self._lazy("_demo_centers", "_per_demo_problem", self._fit_demos, "demo_centers_")

    def _fit_demos(self, t: np.ndarray, tips: np.ndarray) -> np.ndarray:
        per_demo = TimeClusterModel(**self.model_params).fit(t, tips.reshape(-1, self.n_steps, 3))
        return per_demo.output_centers_.reshape(tips.shape[0], 5, -1, 3)

    @demo_centers_.setter
    def demo_centers_(self, value: np.ndarray) -> None:
        self._demo_centers = np.asarray(value, dtype=float)
        self._per_demo_problem = None

    @property
    def centers_(self) -> np.ndarray:
        """The cluster-centre matrix V of the grasp, (5, c, 3) [m] (eq. 10; see ``combine``)."""
        value = self.__dict__.get("_centers")
        if value is None:
            if "fingertip_model_" not in self.__dict__:
                raise AttributeError(f"grasp primitive {self.label!r} is not fitted (centers_)")
            value = (
                self.fingertip_model_.output_centers_
                if self.combine == "pooled"
                else self.demo_centers_.mean(axis=0)
            )
            self._centers = value
        return value

    @centers_.setter
    def centers_(self, value: np.ndarray) -> None:
        self._centers = np.asarray(value, dtype=float)

    # ------------------------------------------------------------------ using it
    def _fitted(self) -> None:
        if not hasattr(self, "fingertip_model_"):
            raise NotFittedError(f"grasp primitive {self.label!r} is not fitted; call fit() first")

    def fingertips(self, t: np.ndarray) -> np.ndarray:
        """Model fingertips [m], shape (5, len(t), 3), at normalised times t (1..N)."""
        self._fitted()
        return self.fingertip_model_.predict(np.asarray(t, dtype=float))

    def joint_angles(self, t: np.ndarray) -> np.ndarray:
        """Model joint angles [rad], shape (len(t), 20), at normalised times t (1..N)."""
        self._fitted()
        per_finger = self.joint_model_.predict(np.asarray(t, dtype=float))  # (5, n, 4)
        q = np.zeros((per_finger.shape[1], FINGER_JOINT_COLUMNS.size))
        q[:, FINGER_JOINT_COLUMNS.ravel()] = per_finger.transpose(1, 0, 2).reshape(
            per_finger.shape[1], -1
        )
        return q

    def summary(self, joints: bool = True) -> dict[str, Any]:
        """Time centres and modelling error per finger (JSON-able); ``joints=False`` leaves
        out the joint-angle errors (and does not fit a lazy joint model)."""
        self._fitted()
        m = self.fingertip_model_
        out = {
            "label": self.label,
            "demonstrations": self.n_demos_,
            "time_centers": np.round(m.time_centers_, 4).tolist(),
            "fingertip_rms_mm": dict(
                zip(FINGERS, (np.asarray(m.modelling_error_) * 1e3).round(4).tolist(), strict=True)
            ),
            "converged": bool(np.all(m.converged_)),
        }
        if joints:
            errors = np.degrees(np.asarray(self.joint_model_.modelling_error_)).round(4)
            out["joint_rms_deg"] = dict(zip(FINGERS, errors.tolist(), strict=True))
        return out

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        self._fitted()
        return {
            "label": self.label,
            "combine": self.combine,
            "n_steps": self.n_steps,
            "n_demos": self.n_demos_,
            "duration": self.duration_,
            "fingertip_model": self.fingertip_model_.to_dict(),
            "joint_model": self.joint_model_.to_dict(),
            "centers": self.centers_.tolist(),
            "demo_centers": self.demo_centers_.tolist(),
        }

    @classmethod
    def from_dict(cls, doc: dict[str, Any], model_params: dict[str, Any]) -> GraspPrimitive:
        prim = cls(doc["label"], model_params, doc["combine"], int(doc["n_steps"]))
        prim.fingertip_model_ = TimeClusterModel.from_dict(doc["fingertip_model"])
        prim.joint_model_ = TimeClusterModel.from_dict(doc["joint_model"])
        prim.centers_ = np.array(doc["centers"], dtype=float)
        prim.demo_centers_ = np.array(doc["demo_centers"], dtype=float)
        prim.n_demos_ = int(doc["n_demos"])
        prim.duration_ = float(doc["duration"])
        return prim
