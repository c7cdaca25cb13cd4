"""``/api/fit`` and ``/api/models``: fit grasp primitives (to look at, or into the
session's library), list, export and import libraries.

Thin adapters over :class:`studio.workspace.Workspace`: exploring (``/api/fit``) leaves the
library as it is; ``add_to_library`` and ``/api/fit/all`` give the session a new library
value (the library's own rule restarts it when the parameters change).
"""

from __future__ import annotations

import time
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, File, Query, UploadFile
from fastapi.responses import JSONResponse, Response

from studio.errors import FormatError
from studio.hand.joints import FINGERS
from studio.primitives import GraspLibrary, GraspPrimitive
from studio.primitives.library import check_usable, parse_json
from studio.primitives.normalise import step_times
from studio.server.deps import Session, State
from studio.server.errors import NotFoundError, UploadTooLargeError
from studio.server.schemas import (
    FitAllRequest,
    FitAllResponse,
    FitRequest,
    FitResponse,
    JointTrajectory,
    LibraryState,
    ModelList,
    PlotData,
)
from studio.server.uploads import upload_name

router = APIRouter(tags=["models"])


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


def library_state(lib: GraspLibrary) -> LibraryState:
    """What a library holds, for responses and the page's library panel."""
    return LibraryState(
        grasps=lib.labels,
        spec=lib.spec.to_fields(),
        demonstrations={label: int(p.n_demos_) for label, p in lib.primitives.items()},
    )


@router.post(
    "/api/fit",
    response_model=FitResponse,
    summary="fit a grasp primitive to look at, or (add_to_library) into the session's library",
)
def fit(req: FitRequest, state: State, session: Session) -> Response:
    ws = state.workspace(session)
    lazy = not req.include_joints
    spec = req.spec()
    if req.add_to_library:
        result = ws.fit(spec, req.label, req.recording_ids, lazy_joints=lazy)
        state.commit(session, ws)
        state.events.publish("model_fitted", session=session, grasp=result.primitive.label)
    else:
        result = ws.explore(spec, req.label, req.recording_ids, lazy_joints=lazy)
    prim = result.primitive
    body = FitResponse(
        label=prim.label,
        recording_ids=list(result.recording_ids),
        summary=prim.summary(joints=req.include_joints),
        plot=_plot_data(
            prim,
            result.tips if req.include_originals else None,
            req.grid,
            joints=req.include_joints,
        ),
        in_library=result.in_library,
        library_reset=result.library_restarted,
        library=library_state(ws.library),
    )
    # the hot path of a live refit: pydantic's own JSON (a few ms less than FastAPI's
    # re-validation and the standard library's encoder)
    return Response(body.model_dump_json(), media_type="application/json")


@router.post(
    "/api/fit/all",
    response_model=FitAllResponse,
    summary="fit one grasp primitive per grasp label of the dataset, as the session's library",
)
def fit_all(req: FitAllRequest, state: State, session: Session) -> FitAllResponse:
    ws = state.workspace(session)
    start = time.perf_counter()
    lib = ws.fit_all(req.spec())
    seconds = time.perf_counter() - start
    state.commit(session, ws)
    for label in lib.labels:
        state.events.publish("model_fitted", session=session, grasp=label)
    return FitAllResponse(
        library=library_state(lib), fitted=len(lib.labels), seconds=round(seconds, 4)
    )


def primitive_of(lib: GraspLibrary, grasp: str) -> GraspPrimitive:
    """The library's primitive for ``grasp``, or NotFoundError listing the grasps."""
    if grasp not in lib.primitives:
        raise NotFoundError("grasp", grasp, lib.labels)
    return lib.primitives[grasp]


@router.get("/api/models", response_model=ModelList, summary="the session's grasp models")
def list_models(state: State, session: Session) -> ModelList:
    lib = state.sessions.get(session)
    return ModelList(
        library=library_state(lib), grasps=[p.summary() for p in lib.primitives.values()]
    )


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
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError(f"{name}: not UTF-8 text ({exc})") from None
    lib = GraspLibrary.from_dict(parse_json(text, name), source=name)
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
