"""``/api/recordings``: list, read, upload, relabel, rename, delete (with undo) the shared
dataset's recordings.

Changes follow the upload's rules (the access policy's same-origin writes and token) and keep
what is stored whole (:mod:`studio.recordings.edits`): a relabel or rename rewrites the file
as one committed batch; a delete moves it into the dataset's trash, from where its undo
token puts it back byte for byte. The derived arrays (fingertips, normalised demonstrations)
depend on the motion only, so they stay cached; a library model fitted on a recording keeps
it under the label it had then (``library_fitted_on`` names those grasps: refit them).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, File, Form, Query, Response, UploadFile
from starlette.datastructures import UploadFile as StarletteUpload

from studio.errors import ParameterError
from studio.hand.joints import FINGERS, JOINT_NAMES
from studio.recordings.edits import check_label
from studio.recordings.recording import Recording
from studio.server.deps import Session, State
from studio.server.ingest import ImportRequest, import_upload
from studio.server.schemas import (
    DeleteResult,
    RecordingDetail,
    RecordingEdit,
    RecordingEditResult,
    RecordingInfo,
    RecordingList,
    RestoreResult,
    UploadResult,
    error_responses,
)

router = APIRouter(prefix="/api/recordings", tags=["recordings"])


def info(rec_id: str, rec: Recording) -> RecordingInfo:
    return RecordingInfo(
        id=rec_id,
        label=rec.label,
        subject=rec.subject,
        demo_index=rec.demo_index,
        duration=rec.duration,
        samples=rec.n_samples,
        glove=rec.glove,
        hand_scale=rec.hand_scale,
    )


@router.get(
    "",
    response_model=RecordingList,
    summary="list the dataset's recordings",
    responses=error_responses(400),
)
def list_recordings(state: State) -> RecordingList:
    store = state.store
    with store.lock:
        rows = [info(k, r) for k, r in store.recordings.items()]
    return RecordingList(recordings=rows, labels=store.labels(), load_errors=store.load_errors)


@router.get(
    "/{rec_id}",
    response_model=RecordingDetail,
    summary="one recording with its arrays",
    responses=error_responses(400, 404, 422),
)
def get_recording(
    rec_id: str,
    state: State,
    fingertips: Annotated[
        bool, Query(description="include the fingertips (the 3D player needs only t and q)")
    ] = True,
) -> RecordingDetail:
    rec = state.store.get(rec_id)
    tips = state.store.fingertips(rec_id).tolist() if fingertips else None
    return RecordingDetail(
        **info(rec_id, rec).model_dump(),
        source=rec.source,
        t=rec.t.tolist(),
        q=rec.joint_angles().tolist(),
        joint_names=list(JOINT_NAMES),
        fingers=list(FINGERS),
        fingertips=tips,
    )


def _options(**fields) -> dict:
    """The import options that were given, with list-valued ones split at commas."""
    opts = {k: v for k, v in fields.items() if v not in (None, "")}
    if "label_names" in opts:
        opts["label_names"] = [s.strip() for s in opts["label_names"].split(",") if s.strip()]
    return opts


@router.post(
    "",
    response_model=UploadResult,
    status_code=201,
    summary="upload a recording (MCAP, CSV + sensor map, NinaPro .mat)",
    responses={
        200: {"description": "nothing added: the dataset holds every recording already"},
        **error_responses(400, 408, 413, 422),
    },
)
def upload_recording(
    state: State,
    response: Response,
    file: Annotated[UploadFile, File(description=".mcap, .csv/.txt/.tsv/.dat or NinaPro .mat")],
    format: Annotated[str, Form(description="auto, mcap, csv or ninapro")] = "auto",
    sensor_map: Annotated[
        str | None, Form(description="shipped sensor map name (CSV, NinaPro)")
    ] = None,
    map_file: Annotated[
        UploadFile | str | None, File(description="a sensor map JSON instead of a name")
    ] = None,
    label: Annotated[str | None, Form(max_length=80, description="grasp label (CSV)")] = None,
    subject: Annotated[
        str | None, Form(max_length=80, description="subject id (CSV, NinaPro)")
    ] = None,
    demo_index: Annotated[
        int | None, Form(ge=0, le=9999, description="demonstration index (CSV)")
    ] = None,
    label_names: Annotated[
        str | None, Form(description="comma-separated movement names (NinaPro)")
    ] = None,
    sample_rate: Annotated[float | None, Form(gt=0, le=1e5, description="sample rate [Hz]")] = None,
    delimiter: Annotated[
        str | None, Form(description="CSV delimiter: auto, comma, semicolon, tab, whitespace")
    ] = None,
    allow_duplicates: Annotated[
        bool,
        Form(description="add recordings whose content is already in the dataset as copies"),
    ] = False,
    name_rule: Annotated[
        str | None,
        Form(
            max_length=120,
            description="read label, subject and demo index from the file name (CSV), e.g. "
            "{label}_{subject}_{n} reads cylinder_anna_3.csv; label, subject and demo_index "
            "given as fields come first",
        ),
    ] = None,
) -> UploadResult:
    """Import the file into a staging folder, validate it all, then add it to the dataset.

    A failure of any part leaves the dataset folder and the recordings unchanged. An upload
    is idempotent: a recording whose content (times, joint angles) is already in the
    dataset is not added again but answered in ``existing`` (201 when something was added,
    200 when nothing was); ``allow_duplicates`` adds copies instead.
    """
    if not isinstance(map_file, StarletteUpload):
        map_file = None  # an empty form field, not a file
    # stripped, no control characters, as a relabel takes them (an empty label is refused
    # once the file is read: the file itself may carry one)
    label = check_label(label, "label") if label and label.strip() else None
    subject = check_label(subject, "subject") if subject and subject.strip() else None
    if map_file is not None and sensor_map:
        raise ParameterError(
            "give sensor_map (a shipped name) or map_file (a JSON upload), not both"
        )
    req = ImportRequest(
        file=file,
        format=format,
        sensor_map=sensor_map,
        map_file=map_file,
        options=_options(
            label=label,
            subject=subject,
            demo_index=demo_index,
            label_names=label_names,
            sample_rate=sample_rate,
            delimiter=delimiter,
        ),
        allow_duplicates=allow_duplicates,
        name_rule=name_rule,
    )
    outcome = import_upload(state.store, req, state.max_upload_bytes)
    rows = [info(name[: -len(".mcap")], rec) for name, rec in outcome.added.items()]
    if rows:
        state.events.publish("recording_added", ids=[r.id for r in rows])
    else:
        response.status_code = 200  # nothing new: the dataset already holds it all
    existing = [info(rec_id, rec) for rec_id, rec in outcome.existing.items()]
    return UploadResult(added=rows, existing=existing)


def _fitted_on(state: State, session: str, rec: Recording) -> list[str]:
    """Grasps of the session's library fitted on ``rec`` (found by its content hash)."""
    return state.workspace(session).grasps_fitted_on(rec.content_hash)


def _edit_note(old: Recording, new: Recording, fitted: list[str]) -> str:
    if not fitted:
        return "no model of your library was fitted on this recording"
    grasps = ", ".join(fitted)
    if old.label == new.label:
        return f"the library's model of {grasps} was fitted on this recording; it stays as it is"
    return (
        f"the library's model of {grasps} was fitted on this recording when it was labelled "
        f"{old.label!r}; refit (Fit all grasps) so that the library follows the label "
        f"{new.label!r}"
    )


@router.patch(
    "/{rec_id}",
    response_model=RecordingEditResult,
    summary="relabel and/or rename a recording (its file is rewritten atomically)",
    responses=error_responses(400, 404, 408, 409, 413, 422),
)
def edit_recording(
    rec_id: str,
    state: State,
    session: Session,
    edit: Annotated[RecordingEdit, Body(description="a new label, subject and/or id")],
) -> RecordingEditResult:
    """Give a recording a new label, subject or id (its file name). The file is written anew
    in a staging folder and committed in one step: a failure or a crash leaves the old
    file as it was. 409 when the new id is taken."""
    store = state.store
    with store.lock:
        old = store.get(rec_id)
        new_id, new = store.edit(rec_id, edit.id, edit.label, edit.subject)
    changed = [k for k in ("label", "subject") if getattr(old, k) != getattr(new, k)]
    changed += ["id"] if new_id != rec_id else []
    fitted = _fitted_on(state, session, new)
    if changed:
        state.events.publish(
            "recording_changed", id=rec_id, new_id=new_id, label=new.label, changed=changed
        )
    return RecordingEditResult(
        recording=info(new_id, new),
        previous=info(rec_id, old),
        changed=changed,
        library_fitted_on=fitted,
        note=_edit_note(old, new, fitted),
    )


@router.delete(
    "/{rec_id}",
    response_model=DeleteResult,
    summary="delete a recording (into the dataset's trash: undo restores it)",
    responses=error_responses(400, 404, 409, 422),
)
def delete_recording(rec_id: str, state: State, session: Session) -> DeleteResult:
    """The file is moved into the dataset folder's trash (``.trash/``, the last 50
    deletions kept); ``POST /api/recordings/deleted/{undo}/restore`` puts it back."""
    rec, entry = state.store.delete(rec_id)
    state.events.publish("recording_deleted", id=rec_id, label=rec.label)
    return DeleteResult(
        deleted=rec_id,
        label=rec.label,
        remaining=len(state.store.ids()),
        undo=entry.token,
        library_fitted_on=_fitted_on(state, session, rec),
    )


@router.post(
    "/deleted/{token}/restore",
    response_model=RestoreResult,
    summary="undo a delete: the recording back under its id, byte for byte",
    responses=error_responses(400, 404, 409, 422),
)
def restore_recording(token: str, state: State, session: Session) -> RestoreResult:
    """404 when the trash no longer holds the deletion (undone already, or purged); 409
    when its id, or its content, is in the dataset again."""
    rec_id, rec = state.store.restore(token)
    state.events.publish("recording_added", ids=[rec_id])
    return RestoreResult(
        restored=info(rec_id, rec), library_fitted_on=_fitted_on(state, session, rec)
    )
