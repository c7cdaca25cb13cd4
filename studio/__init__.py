"""Grasp Studio: learn grasp primitives from data-glove demonstrations.

Time-clustering Takagi-Sugeno models (Palm & Iliev) of fingertip and joint-angle
trajectories, grasp recognition by cluster-centre norms, and replay on a simulated hand.

The public API is ``__all__`` below; a script needs nothing else::

    import studio

    ws = studio.Workspace.open("sessions/demo")
    ws.fit_all(studio.ModelSpec(n_clusters=10))
    print(ws.classify(["hammer__op2__01"])[0].best)

Heavy modules (Pinocchio, MuJoCo) load on first use of the name that needs them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

from studio.errors import StudioError as StudioError
from studio.spec import ModelSpec as ModelSpec

_LAZY = {
    "Workspace": "studio.workspace",
    "FitResult": "studio.workspace",
    "Classification": "studio.workspace",
    "Recording": "studio.recordings.recording",
    "load_dataset": "studio.recordings.dataset",
    "read_recording": "studio.recordings.mcap_io",
    "write_recording": "studio.recordings.mcap_io",
    "GraspLibrary": "studio.primitives.library",
    "GraspPrimitive": "studio.primitives.primitive",
    "TimeClusterModel": "studio.fuzzy",
    "HandKinematics": "studio.hand.kinematics",
    "FINGERS": "studio.hand.joints",
    "JOINT_NAMES": "studio.hand.joints",
    "classify": "studio.recognition.classify",
    "Ranking": "studio.recognition.classify",
    "EvaluationReport": "studio.recognition.evaluate",
    "GraspReplay": "studio.sim.grasp_replay",
}

__all__ = ["ModelSpec", "StudioError", "__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    """Load the public names lazily (``import studio`` stays quick)."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'studio' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from studio.fuzzy import TimeClusterModel as TimeClusterModel
    from studio.hand.joints import FINGERS as FINGERS
    from studio.hand.joints import JOINT_NAMES as JOINT_NAMES
    from studio.hand.kinematics import HandKinematics as HandKinematics
    from studio.primitives.library import GraspLibrary as GraspLibrary
    from studio.primitives.primitive import GraspPrimitive as GraspPrimitive
    from studio.recognition.classify import Ranking as Ranking
    from studio.recognition.classify import classify as classify
    from studio.recognition.evaluate import EvaluationReport as EvaluationReport
    from studio.recordings.dataset import load_dataset as load_dataset
    from studio.recordings.mcap_io import read_recording as read_recording
    from studio.recordings.mcap_io import write_recording as write_recording
    from studio.recordings.recording import Recording as Recording
    from studio.sim.grasp_replay import GraspReplay as GraspReplay
    from studio.workspace import Classification as Classification
    from studio.workspace import FitResult as FitResult
    from studio.workspace import Workspace as Workspace
