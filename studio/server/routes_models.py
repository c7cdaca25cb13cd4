"""``/api/fit`` and ``/api/models``: fit grasp primitives into the session's library, list,
export and import libraries.

A session's library is replaced, never mutated (copy on write), so a request that reads it
while another fits sees one consistent library. All grasps of a library share one set of
model parameters (the same c): a fit with other parameters restarts the library.
"""

from __future__ import annotations

import json
import time
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, File, Query, UploadFile
from fastapi.responses import JSONResponse, Response

from studio.errors import FormatError, ParameterError, choices
from studio.hand.joints import FINGERS
from studio.primitives import GraspLibrary, GraspPrimitive
from studio.primitives.library import check_usable
from studio.primitives.normalise import step_times
from studio.server.deps import Session, State
from studio.server.errors import NotFoundError, UploadTooLargeError
from studio.server.schemas import (
    FitAllRequest,
    FitAllResponse,
    FitRequest,
    FitResponse,
    JointTrajectory,
    ModelList,
    PlotData,
)
from studio.server.state import StudioState
from studio.server.uploads import upload_name

router = APIRouter(tags=["models"])


def _demo_ids(req: FitRequest, state: StudioState) -> tuple[str, list[str]]:
    """The primitive's label and the recording ids it is fitted from."""
    store = state.store
    if req.recording_ids:
        ids = list(dict.fromkeys(req.recording_ids))
        labels = sorted({store.get(i).label for i in ids})
        if req.label is None and len(labels) > 1:
            raise ParameterError(
                f"recording_ids hold several grasps ({choices(labels)}); "
                "give label to name the primitive"
            )
        return req.label or labels[0], ids
    ids = store.ids_with_label(req.label)
    if not ids:
        raise NotFoundError("grasp", req.label, store.labels())
    return req.label, ids


PLOT_DECIMALS = 7
"""Plot data is rounded to 0.1 um / 0.1 urad: a third of the JSON, no visible change."""


def _rounded(a: np.ndarray) -> list:
    return np.round(np.asarray(a, dtype=float), PLOT_DECIMALS).tolist()


def _plot_data(
    prim: GraspPrimitive, tips: np.ndarray | None, n_grid: int, joints: bool = True
) -> PlotData:
    grid = np.linspace(1.0, float(prim.n_steps), n_grid)
    return PlotData(
        fingers=list(FINGERS),
        coords=["x", "y", "z"],
        steps=step_times(prim.n_steps).tolist(),
        originals=None if tips is None else _rounded(tips),
        grid=grid.tolist(),
        model=_rounded(prim.fingertips(grid)),
        time_centers=np.asarray(prim.fingertip_model_.time_centers_).tolist(),
        joints=_rounded(prim.joint_angles(grid)) if joints else None,
        duration_s=float(prim.duration_),
    )


def _fit_one(
    state: StudioState,
    label: str,
    ids: list[str],
    params: dict[str, Any],
    combine: str,
    n_steps: int,
    lazy_joints: bool = False,
) -> tuple[GraspPrimitive, np.ndarray]:
    """A primitive fitted on the cached normalised demonstrations ``ids`` (no kinematics)."""
    pairs = [state.store.normalised(i, n_steps) for i in ids]
    tips = np.stack([p[0] for p in pairs])
    q = np.stack([p[1] for p in pairs])
    durations = [state.store.get(i).duration for i in ids]
    prim = GraspPrimitive(label, params, combine, n_steps).fit_arrays(
        tips, q, durations, lazy_joints=lazy_joints
    )
    return prim, tips


def _store(
    state: StudioState,
    session: str,
    prims: list[GraspPrimitive],
    params: dict[str, Any],
    combine: str,
    n_steps: int,
) -> tuple[GraspLibrary, bool]:
    """Put ``prims`` into the session's library (copy on write); True when it was restarted."""
    old = state.sessions.get(session)
    same = (old.model_params, old.combine, old.n_steps) == (params, combine, n_steps)
    reset = bool(old.primitives) and not same
    lib = GraspLibrary(params, combine, n_steps)
    if same:
        lib.primitives = dict(old.primitives)
    for prim in prims:
        lib.primitives[prim.label] = prim
    state.sessions.set(session, lib)
    return lib, reset


@router.post(
    "/api/fit",
    response_model=FitResponse,
    summary="fit a grasp primitive into the session's library",
)
def fit(req: FitRequest, state: State, session: Session) -> Response:
    label, ids = _demo_ids(req, state)
    params = req.model_params()
    lazy = not req.include_joints
    prim, tips = _fit_one(state, label, ids, params, req.combine, req.n_steps, lazy_joints=lazy)
    lib, reset = _store(state, session, [prim], params, req.combine, req.n_steps)
    state.events.publish("model_fitted", session=session, grasp=label)
    body = FitResponse(
        label=label,
        recording_ids=ids,
        summary=prim.summary(joints=req.include_joints),
        plot=_plot_data(
            prim, tips if req.include_originals else None, req.grid, joints=req.include_joints
        ),
        library_reset=reset,
        library=lib.labels,
    )
    # the hot path of a live refit: pydantic's own JSON (a few ms less than FastAPI's
    # re-validation and the standard library's encoder)
    return Response(body.model_dump_json(), media_type="application/json")


@router.post(
    "/api/fit/all",
    response_model=FitAllResponse,
    summary="fit one grasp primitive per grasp label of the dataset",
)
def fit_all(req: FitAllRequest, state: State, session: Session) -> FitAllResponse:
    labels = state.store.labels()
    if not labels:
        raise ParameterError("the dataset holds no recordings; upload some first")
    params = req.model_params()
    start = time.perf_counter()
    prims = []
    for label in labels:
        ids = state.store.ids_with_label(label)
        prims.append(_fit_one(state, label, ids, params, req.combine, req.n_steps)[0])
    for prim in prims:
        prim.centers_  # noqa: B018 - per-demonstration centres now, so classify is quick
    lib, _ = _store(state, session, prims, params, req.combine, req.n_steps)
    seconds = time.perf_counter() - start
    for label in labels:
        state.events.publish("model_fitted", session=session, grasp=label)
    return FitAllResponse(library=lib.labels, fitted=len(prims), seconds=round(seconds, 4))


def _params(lib: GraspLibrary) -> dict[str, Any]:
    return {"model": lib.model_params, "combine": lib.combine, "n_steps": lib.n_steps}


def primitive_of(lib: GraspLibrary, grasp: str) -> GraspPrimitive:
    """The library's primitive for ``grasp``, or NotFoundError listing the grasps."""
    if grasp not in lib.primitives:
        raise NotFoundError("grasp", grasp, lib.labels)
    return lib.primitives[grasp]


@router.get("/api/models", response_model=ModelList, summary="the session's grasp models")
def list_models(state: State, session: Session) -> ModelList:
    lib = state.sessions.get(session)
    return ModelList(params=_params(lib), grasps=[p.summary() for p in lib.primitives.values()])


@router.get("/api/models/export", summary="the session's whole library (GraspLibrary JSON)")
def export_models(state: State, session: Session) -> JSONResponse:
    lib = state.sessions.get(session)
    return JSONResponse(
        lib.to_dict(), headers={"content-disposition": 'attachment; filename="library.json"'}
    )


@router.post(
    "/api/models/import",
    response_model=ModelList,
    summary="replace the session's library by an uploaded one",
)
def import_models(
    state: State,
    session: Session,
    file: Annotated[
        UploadFile, File(description="a library JSON written by export or 'studio fit'")
    ],
) -> ModelList:
    name = upload_name(file, "library.json")
    data = file.file.read(state.max_upload_bytes + 1)
    if len(data) > state.max_upload_bytes:
        raise UploadTooLargeError(state.max_upload_bytes, f"uploaded file {name!r}")
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"{name}: not valid JSON ({exc})") from None
    lib = GraspLibrary.from_dict(doc, source=name)
    check_usable(lib, name)
    state.sessions.set(session, lib)
    state.events.publish("library_imported", session=session, grasps=lib.labels)
    return list_models(state, session)


@router.get(
    "/api/models/{grasp}/joints",
    response_model=JointTrajectory,
    summary="a grasp model's joint angles on a grid (for the 3D hand)",
)
def model_joints(
    grasp: str,
    state: State,
    session: Session,
    grid: Annotated[int, Query(ge=2, le=2000, description="points from 1 to N")] = 200,
) -> JointTrajectory:
    """Fits the joint-angle model first when the fit left it for later (include_joints false)."""
    prim = primitive_of(state.sessions.get(session), grasp)
    times = np.linspace(1.0, float(prim.n_steps), grid)
    summary = prim.summary(joints=True)
    return JointTrajectory(
        grasp=grasp,
        grid=times.tolist(),
        joints=_rounded(prim.joint_angles(times)),
        duration_s=float(prim.duration_),
        joint_rms_deg=summary["joint_rms_deg"],
    )


@router.get("/api/models/{grasp}", summary="one grasp model: summary and centre matrix")
def get_model(grasp: str, state: State, session: Session) -> dict[str, Any]:
    prim = primitive_of(state.sessions.get(session), grasp)
    return {
        **prim.summary(),
        "n_steps": prim.n_steps,
        "duration_s": prim.duration_,
        "combine": prim.combine,
        "centers": np.asarray(prim.centers_).tolist(),
    }
