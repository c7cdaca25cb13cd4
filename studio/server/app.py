"""The FastAPI application factory and its error handlers.

Error contract: every error is JSON ``{"error": message, ...}``.

- :class:`~studio.errors.StudioError` (bad file, bad parameter...): 400;
  :class:`~studio.server.errors.NotFoundError`: 404 with ``valid`` (the known ids/labels);
  :class:`~studio.server.errors.UploadTooLargeError`: 413.
- request validation (pydantic): 422, the message names the field(s).
- HTTP errors of the framework (unknown route, wrong method): their status.
- anything else is a bug: logged with its traceback and answered 500 with the exception's
  type, never disguised as a client error.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from studio import __version__
from studio.errors import StudioError
from studio.primitives import GraspLibrary
from studio.saved_sessions import DatasetMismatchError, SessionExistsError
from studio.server.errors import NotFoundError, UploadTooLargeError
from studio.server.security import AccessMiddleware, AccessPolicy
from studio.server.state import StudioState
from studio.server.uploads import BodyLimitMiddleware

DEFAULT_MAX_UPLOAD_BYTES = 20 * 2**20
log = logging.getLogger("studio.server")

Extension = Callable[[FastAPI, StudioState], None]
"""A hook run once by :func:`create_app`: mount a web page, start a viser viewer, subscribe to
``state.events``... (``studio serve`` passes the 3D viewer's, see routes_viewer)."""


def _field(loc: Sequence) -> str:
    parts = [str(p) for p in loc if p not in ("body", "query", "path", "header", "cookie", "form")]
    return ".".join(parts) or "body"


def _validation_message(exc: RequestValidationError) -> str:
    items = [f"{_field(e.get('loc', ()))}: {e.get('msg', 'invalid')}" for e in exc.errors()]
    return "invalid request: " + "; ".join(items)


def _install_handlers(app: FastAPI) -> None:
    @app.exception_handler(NotFoundError)
    async def not_found(_request: Request, exc: NotFoundError) -> JSONResponse:
        return JSONResponse(
            {"error": str(exc), "kind": exc.kind, "valid": exc.valid}, status_code=404
        )

    @app.exception_handler(UploadTooLargeError)
    async def too_large(_request: Request, exc: UploadTooLargeError) -> JSONResponse:
        return JSONResponse({"error": str(exc), "limit_bytes": exc.limit}, status_code=413)

    @app.exception_handler(SessionExistsError)
    @app.exception_handler(DatasetMismatchError)
    async def conflict(_request: Request, exc: StudioError) -> JSONResponse:
        return JSONResponse({"error": str(exc), "type": type(exc).__name__}, status_code=409)

    @app.exception_handler(StudioError)
    async def studio_error(_request: Request, exc: StudioError) -> JSONResponse:
        return JSONResponse({"error": str(exc), "type": type(exc).__name__}, status_code=400)

    @app.exception_handler(RequestValidationError)
    async def invalid(_request: Request, exc: RequestValidationError) -> JSONResponse:
        fields = [_field(e.get("loc", ())) for e in exc.errors()]
        detail = [{k: e[k] for k in ("loc", "msg", "type") if k in e} for e in exc.errors()]
        return JSONResponse(
            {"error": _validation_message(exc), "fields": fields, "detail": detail}, status_code=422
        )

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
        return JSONResponse(
            {"error": str(exc.detail)}, status_code=exc.status_code, headers=exc.headers
        )

    @app.exception_handler(Exception)
    async def bug(request: Request, exc: Exception) -> JSONResponse:
        log.error("internal error on %s %s", request.method, request.url.path, exc_info=exc)
        return JSONResponse(
            {
                "error": f"internal error ({type(exc).__name__}: {exc}); "
                "this is a bug, please report it"
            },
            status_code=500,
        )


def create_app(
    data_dir: Path,
    max_upload_bytes: int = DEFAULT_MAX_UPLOAD_BYTES,
    library: GraspLibrary | None = None,
    extensions: Sequence[Extension] = (),
    sessions_dir: Path | None = None,
    access: AccessPolicy | None = None,
) -> FastAPI:
    """Build the studio's web app on a dataset folder.

    The dataset is loaded (and its normalised demonstrations cached) here, once.

    Args:
        data_dir: dataset folder of MCAP recordings (may be empty; must exist).
        max_upload_bytes: largest request body / uploaded file [bytes] (413 beyond).
        library: the grasp library every session starts with (None: empty).
        extensions: hooks called with ``(app, state)`` after the routes are installed.
        sessions_dir: where studio sessions are saved (None: the dataset folder's parent,
            ``sessions/`` for ``sessions/demo``).
        access: trusted hosts, same-origin writes and the token
            (:mod:`studio.server.security`); ``studio serve`` always gives one. None: no
            such checks (an app embedded in tests or behind a proxy of its own).

    Raises:
        FormatError: ``data_dir`` is not a folder.
    """
    from studio.server import (
        routes_actions,
        routes_models,
        routes_recordings,
        routes_sessions,
    )
    from studio.server.routes_static import install_page

    state = StudioState(Path(data_dir), max_upload_bytes, library, sessions_dir)
    app = FastAPI(
        title="Grasp Studio",
        version=__version__,
        description="Glove recordings, time-clustering TS grasp primitives, recognition, replay. "
        "Send a `studio-session` header or cookie to keep a library of your own.",
    )
    app.state.studio = state
    _install_handlers(app)
    for module in (routes_recordings, routes_models, routes_actions, routes_sessions):
        app.include_router(module.router)
    install_page(app)
    app.add_middleware(BodyLimitMiddleware, limit=state.max_upload_bytes)
    if access is not None:  # outermost: a refused request is never read
        app.add_middleware(AccessMiddleware, policy=access)
        state.access = access
    for extension in extensions:
        extension(app, state)
    return app
