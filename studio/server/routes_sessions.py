"""``/api/sessions``: save the caller's studio session (dataset, page parameters, fitted
library) under the sessions folder, list the saved ones, and load one back."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from pydantic import Field

from studio.saved_sessions import (
    check_name,
    list_sessions,
    read_session,
    session_names,
    session_path,
)
from studio.server.deps import Session, State
from studio.server.errors import NotFoundError
from studio.server.schemas import _Strict

router = APIRouter(prefix="/api/sessions", tags=["sessions"])


class SaveRequest(_Strict):
    name: str = Field(min_length=1, max_length=64, description="letters, digits, _ . -")
    parameters: dict[str, Any] = Field(
        default_factory=dict, description="the page's state: sliders, selection (JSON object)"
    )
    overwrite: bool = Field(False, description="replace a saved session of the same name")


@router.get("", summary="the saved studio sessions, newest first")
def sessions(state: State) -> dict[str, Any]:
    saved, errors = list_sessions(state.sessions_dir)
    return {
        "folder": str(state.sessions_dir),
        "sessions": [s.summary() for s in saved],
        "unreadable": errors,
    }


@router.post("", summary="save the caller's session (dataset, parameters, library)")
def save(req: SaveRequest, state: State, session: Session) -> dict[str, Any]:
    saved = state.workspace(session).save_session(
        state.sessions_dir, req.name, req.parameters, overwrite=req.overwrite
    )
    return {**saved.summary(), "path": str(session_path(state.sessions_dir, req.name))}


@router.get("/{name}", summary="one saved session, its library included")
def get_session(name: str, state: State) -> dict[str, Any]:
    path = session_path(state.sessions_dir, check_name(name))
    if not path.is_file():
        raise NotFoundError("session", name, session_names(state.sessions_dir))
    return read_session(path).to_dict(base=state.sessions_dir)


@router.post("/{name}/load", summary="make a saved session the caller's: library and parameters")
def load(name: str, state: State, session: Session) -> dict[str, Any]:
    ws = state.workspace(session)
    saved, missing = ws.load_session(state.sessions_dir, name)
    state.commit(session, ws)
    state.events.publish("library_imported", session=session, grasps=saved.library.labels)
    return {**saved.summary(), "missing_recordings": missing}
