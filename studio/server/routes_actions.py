"""``/api/classify`` and ``/api/replay``: recognise a recording, play a grasp on the hand."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Annotated

import numpy as np
from fastapi import APIRouter, File, Form, UploadFile
from starlette.datastructures import UploadFile as StarletteUpload

from studio.errors import ParameterError
from studio.hand.joints import JOINT_NAMES
from studio.server.deps import Session, State
from studio.server.ingest import ImportRequest, read_upload
from studio.server.schemas import (
    ClassifyResponse,
    Features,
    Norm,
    ReplayRequest,
    ReplayResponse,
)

router = APIRouter(tags=["actions"])


@router.post(
    "/api/classify",
    response_model=list[ClassifyResponse],
    summary="rank every grasp model for a stored recording or an uploaded file",
)
def classify(
    state: State,
    session: Session,
    recording_id: Annotated[str | None, Form(description="a stored recording")] = None,
    file: Annotated[
        UploadFile | str | None, File(description="or a recording file to classify (not stored)")
    ] = None,
    format: Annotated[
        str, Form(description="format of the file: auto, mcap, csv, ninapro")
    ] = "auto",
    sensor_map: Annotated[str | None, Form(description="shipped sensor map (CSV)")] = None,
    norm: Annotated[
        Norm | None, Form(description="l1 (the paper's) or fro; default: the library's")
    ] = None,
    features: Annotated[
        Features | None, Form(description="fingertips, joints or both; default: the library's")
    ] = None,
    in_sample: Annotated[
        bool,
        Form(
            description="rank against models fitted on the recording as they are (default: "
            "such a model is refitted without it, a held-out answer)"
        ),
    ] = False,
    merge: Annotated[
        str, Form(max_length=2000, description="merged classes 'a,b;c,d' or 'paper'")
    ] = "",
) -> list[ClassifyResponse]:
    """One result per recording (an uploaded NinaPro file may hold several), best model first."""
    ws = state.workspace(session)
    upload = file if isinstance(file, StarletteUpload) and file.filename else None
    if (recording_id is None) == (upload is None):
        raise ParameterError(
            "give exactly one of recording_id (a stored recording) or file (an upload)"
        )
    if upload is None:
        assert recording_id is not None
        results = ws.classify([recording_id], in_sample, norm, features, merge)
    else:
        req = ImportRequest(file=upload, format=format, sensor_map=sensor_map)
        with tempfile.TemporaryDirectory(prefix="studio-classify-") as work:
            recs = read_upload(req, Path(work), state.max_upload_bytes)
        names = [
            f"{upload.filename}#{k}" if len(recs) > 1 else str(upload.filename)
            for k in range(len(recs))
        ]
        results = ws.classify(recs, in_sample, norm, features, merge, names=names)
    return [ClassifyResponse(**r.to_dict()) for r in results]


@router.post(
    "/api/replay",
    response_model=ReplayResponse,
    summary="play a grasp primitive on the simulated hand",
)
def replay(req: ReplayRequest, state: State, session: Session) -> ReplayResponse:
    """TS fingertip targets at the speed factor, TS inverse kinematics, MuJoCo until contact."""
    ws = state.workspace(session)
    result = ws.replay(req.grasp, req.speed, req.reverse, req.object, simulate=req.simulate)
    state.events.publish("replayed", session=session, grasp=req.grasp)
    return ReplayResponse(
        grasp=req.grasp,
        speed=req.speed,
        reverse=req.reverse,
        **result.to_dict(),
        t=np.asarray(result.t).tolist(),
        q=np.asarray(result.q).tolist(),
        joint_names=list(JOINT_NAMES),
    )
