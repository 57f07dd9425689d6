"""Serving the dashboard: ``GET /`` (the page) and ``/dashboard/*`` (its modules and CSS)."""

from __future__ import annotations

import logging
import os
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.types import Scope

log = logging.getLogger("umevo.api")
STATIC_DIR = Path(__file__).resolve().parent / "static"
PREFIX = "/dashboard"

# Only this origin's own files run or load: no inline script, no CDN, no framing.
CONTENT_SECURITY_POLICY = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; "
    "frame-ancestors 'none'"
)
_MEDIA_TYPES = {
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".html": "text/html; charset=utf-8",
    ".svg": "image/svg+xml",
}
_HEADERS = {
    # Revalidate every time (the ETag makes that cheap), so an upgraded server never runs
    # against stale modules.
    "Cache-Control": "no-cache",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}


class DashboardFiles(StaticFiles):
    """StaticFiles with fixed media types and the dashboard's cache and security headers."""

    def file_response(
        self,
        full_path: str | os.PathLike[str],
        stat_result: os.stat_result,
        scope: Scope,
        status_code: int = 200,
    ) -> Response:
        response = super().file_response(full_path, stat_result, scope, status_code)
        media_type = _MEDIA_TYPES.get(Path(full_path).suffix)
        if media_type is not None and status_code == 200 and response.status_code == 200:
            response.headers["Content-Type"] = media_type
        response.headers.update(_HEADERS)
        return response


def install_dashboard(app: FastAPI) -> None:
    """Serve the dashboard page at ``/`` and its static files under ``/dashboard``."""
    if not (STATIC_DIR / "index.html").is_file():
        # A broken install keeps its API; only the dashboard is missing, and the log says why.
        log.error(
            "the dashboard's files are missing from %s; reinstall umevo with its package data "
            "(server/dashboard/static/*). Serving the API without the dashboard.",
            STATIC_DIR,
        )
        return
    app.mount(PREFIX, DashboardFiles(directory=STATIC_DIR), name="dashboard")

    @app.get("/", include_in_schema=False)
    def dashboard_page() -> FileResponse:
        return FileResponse(
            STATIC_DIR / "index.html",
            media_type=_MEDIA_TYPES[".html"],
            headers={**_HEADERS, "Content-Security-Policy": CONTENT_SECURITY_POLICY},
        )
