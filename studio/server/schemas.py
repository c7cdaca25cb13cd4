"""Request and response models of the REST API (pydantic): bounds live here.

Requests are validated before any work is done; a bad field is a 422 whose message names
the field. Arrays are nested lists in SI units (s, rad, m) unless a name says otherwise.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

Method = Literal["fce", "gk", "fcm"]
Estimator = Literal["global", "local"]
Projection = Literal["fcm", "variance"]
Combine = Literal["pooled", "mean", "nearest"]
Norm = Literal["l1", "fro"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RecordingInfo(BaseModel):
    """One row of ``GET /api/recordings``."""

    id: str
    label: str
    subject: str
    demo_index: int
    duration: float = Field(description="seconds from first to last sample")
    samples: int
    glove: str
    hand_scale: float


class RecordingDetail(RecordingInfo):
    """``GET /api/recordings/{id}``: the metadata and the arrays."""

    source: str
    t: list[float] = Field(description="sample times [s], (n,)")
    q: list[list[float]] = Field(description="joint angles [rad], (n, 20)")
    joint_names: list[str]
    fingers: list[str]
    fingertips: list[list[list[float]]] | None = Field(
        description="fingertip positions [m], (5, n, 3); null with ?fingertips=false"
    )


class RecordingList(BaseModel):
    recordings: list[RecordingInfo]
    labels: list[str]
    load_errors: dict[str, str] = Field(description="files of the folder that could not be read")


class UploadResult(BaseModel):
    """``POST /api/recordings``: 201 when something was added, 200 when nothing was."""

    added: list[RecordingInfo] = Field(description="recordings added to the dataset")
    existing: list[RecordingInfo] = Field(
        default_factory=list,
        description="recordings of the dataset holding content the upload repeats (same "
        "times and joint angles, whatever the label or file name): nothing was added for "
        "them, so uploading a file again is idempotent; empty with allow_duplicates",
    )


class ModelParameters(_Strict):
    """The TS model's hyperparameters, shared by ``/api/fit`` and ``/api/fit/all``."""

    c: int = Field(10, ge=2, le=50, description="clusters per model (n_clusters)")
    m: float = Field(2.0, gt=1.0, le=10.0, description="fuzzifier of the clustering")
    m_proj: float = Field(2.0, gt=1.0, le=10.0, description="fuzzifier of the time memberships")
    method: Method = "fce"
    estimator: Estimator | None = None
    alpha: float | None = Field(None, ge=0.0, le=1.0, description="elliptotype weight (fce)")
    projection: Projection | None = None
    combine: Combine = "mean"
    n_steps: int = Field(33, ge=4, le=400, description="time steps per normalised demonstration")

    @model_validator(mode="after")
    def _check_steps(self) -> ModelParameters:
        if self.c > self.n_steps:
            raise ValueError(f"c ({self.c}) must not exceed n_steps ({self.n_steps})")
        return self

    def model_params(self) -> dict[str, Any]:
        params: dict[str, Any] = {
            "n_clusters": self.c,
            "m": self.m,
            "m_proj": self.m_proj,
            "method": self.method,
        }
        for key in ("alpha", "projection", "estimator"):
            if getattr(self, key) is not None:
                params[key] = getattr(self, key)
        return params


class FitRequest(ModelParameters):
    """``POST /api/fit``: which demonstrations, and the TS model's hyperparameters."""

    recording_ids: list[str] | None = Field(
        None, min_length=1, max_length=2000, description="demonstrations to fit (one grasp)"
    )
    label: str | None = Field(
        None,
        min_length=1,
        max_length=80,
        description="grasp label: all its recordings, or the name for recording_ids",
    )
    grid: int = Field(200, ge=2, le=2000, description="points of the model curve in the plot data")
    include_originals: bool = Field(
        True, description="send the normalised originals (false on a refit of the same grasp)"
    )
    include_joints: bool = Field(
        True,
        description="fit and send the joint-angle model now (false: fitted when first needed, "
        "e.g. by GET /api/models/{grasp}/joints; a live slider refit skips it)",
    )

    @model_validator(mode="after")
    def _check_source(self) -> FitRequest:
        if self.recording_ids is None and self.label is None:
            raise ValueError("give recording_ids or label")
        return self


class FitAllRequest(ModelParameters):
    """``POST /api/fit/all``: one primitive per grasp label of the dataset."""


class PlotData(BaseModel):
    """Original-vs-model plot data (the paper's Fig. 9), per finger and coordinate."""

    fingers: list[str]
    coords: list[str]
    steps: list[float] = Field(description="normalised time 1..N of the originals, (N,)")
    originals: list[list[list[list[float]]]] | None = Field(
        description="normalised originals [m], (D, 5, N, 3); null when not asked for"
    )
    grid: list[float] = Field(description="fine normalised time grid, (G,)")
    model: list[list[list[float]]] = Field(
        description="model fingertips on the grid [m], (5, G, 3)"
    )
    time_centers: list[list[float]] = Field(description="time centres per finger, (5, c)")
    joints: list[list[float]] | None = Field(
        description="model joint angles on the grid [rad], (G, 20); null when not asked for"
    )
    duration_s: float = Field(description="real duration the normalised time 1..N spans [s]")


class JointTrajectory(BaseModel):
    """``GET /api/models/{grasp}/joints``: the joint-angle model on a grid, for the 3D hand."""

    grasp: str
    grid: list[float] = Field(description="normalised time 1..N, (G,)")
    joints: list[list[float]] = Field(description="joint angles [rad], (G, 20)")
    duration_s: float = Field(description="real duration the normalised time 1..N spans [s]")
    joint_rms_deg: dict[str, float] = Field(description="modelling error per finger [deg]")


class FitAllResponse(BaseModel):
    library: list[str] = Field(description="grasps now in the session's library")
    fitted: int
    seconds: float = Field(description="time the fits took [s]")


class FitResponse(BaseModel):
    label: str
    recording_ids: list[str]
    summary: dict[str, Any] = Field(
        description="time centres, modelling error per finger (GraspPrimitive.summary)"
    )
    plot: PlotData
    library_reset: bool = Field(
        description="the fit's parameters differed from the library's: "
        "the library was restarted with this grasp only"
    )
    library: list[str] = Field(description="grasps now in the session's library")


class ModelList(BaseModel):
    params: dict[str, Any]
    grasps: list[dict[str, Any]]


class ClassifyResponse(BaseModel):
    recording: str
    label: str = Field(description="the recording's own label ('' when unknown)")
    norm: Norm
    best: str
    ranking: list[dict[str, Any]] = Field(description="[{grasp, norm [m]}], best first")


class ReplayRequest(_Strict):
    """``POST /api/replay``."""

    grasp: str = Field(min_length=1, max_length=80)
    speed: float = Field(1.0, ge=0.25, le=4.0, description="speed factor")
    reverse: bool = Field(False, description="play backwards: open the hand")
    object: str | None = Field(None, max_length=80, description="demo grasp whose object to use")
    simulate: bool = Field(True, description="run MuJoCo until the fingers touch (forward only)")


class ReplayResponse(BaseModel):
    grasp: str
    speed: float
    reverse: bool
    duration_s: float
    samples: int
    ik_error_mm: float
    object: str
    contact_time_s: dict[str, float | None]
    touched: list[str]
    t: list[float] = Field(description="times [s], (m,)")
    q: list[list[float]] = Field(description="joint angles [rad], (m, 20)")
    joint_names: list[str]
