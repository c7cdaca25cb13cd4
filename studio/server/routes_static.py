"""The page: ``/`` and ``/static/*`` from ``frontend_static/`` (``studio/_page`` once
installed), and ``/api/config`` (what the page's controls offer).

The page needs no third-party script: its plots are drawn by its own canvas renderer
(``frontend_static/canvas_plot.js``), so nothing is vendored or downloaded at run time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from studio import __version__
from studio.gloves.library import shipped_glove_maps
from studio.server.deps import State
from studio.server.schemas import error_responses
from studio.spec import PARAM_BY_NAME, PARAMS, config_entry


def find_frontend() -> Path:
    """The page's folder: ``studio/_page`` in an installed wheel (pyproject.toml maps
    ``frontend_static/`` there), else ``frontend_static/`` beside the package (a source
    checkout or an editable install)."""
    package = Path(__file__).resolve().parents[1]
    installed = package / "_page"
    if (installed / "index.html").is_file():
        return installed
    return package.parent / "frontend_static"


FRONTEND_DIR = find_frontend()
UPLOAD_FORMATS = ("auto", "mcap", "csv", "ninapro")

PAGE_HEADERS = {"origin-agent-cluster": "?1"}
"""Asks the browser to keep the page in an agent cluster (and, where it can, a process) of
its own origin: the viser iframe is on the same host, another port, and its software-WebGL
renders would otherwise share the page's main thread."""

router = APIRouter(tags=["page"])


def merge_presets(labels: list[str]) -> dict[str, str]:
    """Named groupings of grasp labels for the classify panel: none, the paper's, the demo's."""
    from studio.recognition.merge import DEMO_GROUPS as DEFAULT_MERGE_GROUPS
    from studio.recognition.merge import PAPER_GROUPS

    presets = {"none": ""}
    for name, groups in (("paper", PAPER_GROUPS), ("demo", DEFAULT_MERGE_GROUPS)):
        kept = [g for g in (tuple(x for x in grp if x in labels) for grp in groups) if len(g) > 1]
        text = ";".join(",".join(g) for g in kept)
        if kept and text not in presets.values():
            presets[name] = text
    return presets


@router.get(
    "/api/config",
    summary="what the page's controls offer, and their defaults",
    responses=error_responses(400),
)
def config(state: State) -> dict[str, Any]:
    """Generated from ``studio.spec.PARAMS``: the page hard-codes no default or limit."""
    numeric = [p for p in PARAMS if not p.options]
    return {
        "version": __version__,
        "viewer": {"enabled": state.viewer is not None},
        "parameters": [config_entry(p) for p in PARAMS],
        "defaults": {p.field: p.default for p in PARAMS},
        "limits": {p.field: [p.low, p.high] for p in numeric},
        "choices": {p.field: list(p.options) for p in PARAMS if p.options},
        "methods": list(PARAM_BY_NAME["method"].options),
        "norms": list(PARAM_BY_NAME["norm"].options),
        "merge_presets": merge_presets(state.store.labels()),
        "sensor_maps": shipped_glove_maps(),
        "formats": list(UPLOAD_FORMATS),
        "max_upload_bytes": state.max_upload_bytes,
    }


class PageFiles(StaticFiles):
    """The page's modules: revalidated on every load, so an upgrade never runs stale code."""

    def file_response(self, *args, **kwargs):
        response = super().file_response(*args, **kwargs)
        response.headers["cache-control"] = "no-cache"
        return response


def install_page(app: FastAPI, frontend: Path = FRONTEND_DIR) -> None:
    """Serve the page's files; ``/`` is its index.html (a JSON 404 if the folder is missing)."""
    app.include_router(router)

    @app.get("/", include_in_schema=False, response_model=None)
    def index() -> FileResponse | JSONResponse:
        page = frontend / "index.html"
        if not page.is_file():
            return JSONResponse({"error": f"the page is missing ({page})"}, status_code=404)
        return FileResponse(page, headers={"cache-control": "no-cache", **PAGE_HEADERS})

    if frontend.is_dir():
        app.mount("/static", PageFiles(directory=frontend), name="static")
