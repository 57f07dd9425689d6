"""The API's interactive docs, ``/docs`` (Swagger UI) and ``/redoc`` (ReDoc), served offline.

FastAPI's own pages load their scripts from a CDN, so they are blank without the internet.
This is FastAPI's self-hosted recipe instead: the app is built with ``docs_url=None`` and
``redoc_url=None``, and these routes render :func:`get_swagger_ui_html` /
:func:`get_redoc_html` pointing at the Swagger UI and ReDoc bundles that the
``fastapi-offline`` package ships (MIT; Swagger UI is Apache-2.0, ReDoc MIT), mounted under
``/docs/assets``. Nothing loads from another origin: no CDN, no Google fonts, no validator
badge, a local favicon, and ReDoc's footer logo (which the bundle fetches from Redocly's CDN)
replaced by an empty image in the copy of the bundle served here.

Each page carries a Content-Security-Policy allowing only this origin, plus the one inline
script each page needs, allowed by its SHA-256 hash (computed from the page itself, so it
follows FastAPI's template). ReDoc writes its styles into ``<style>`` elements at run time,
so styles may be inline; scripts may not.
"""

from __future__ import annotations

import base64
import hashlib
import logging
import re
from importlib import resources
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.openapi.docs import (
    get_redoc_html,
    get_swagger_ui_html,
    get_swagger_ui_oauth2_redirect_html,
)
from fastapi.responses import HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

log = logging.getLogger("umevo.api")

DOCS_URL = "/docs"
REDOC_URL = "/redoc"
ASSETS_URL = "/docs/assets"
ASSETS = ("swagger-ui-bundle.js", "swagger-ui.css", "redoc.standalone.js", "favicon.png")
#: Swagger UI settings: no badge calling the public validator (it would leave the host).
SWAGGER_PARAMETERS = {"validatorUrl": None}

#: The one remote URL in ReDoc's bundle (its footer logo), and what is served in its place.
REDOC_REMOTE_LOGO = b"https://cdn.redoc.ly/redoc/logo-mini.svg"
EMPTY_IMAGE = b"data:image/svg+xml,%3Csvg xmlns='http://www.w3.org/2000/svg'/%3E"

_INLINE_SCRIPT = re.compile(r"<script>(.*?)</script>", re.DOTALL)
_HEADERS = {"X-Content-Type-Options": "nosniff", "Referrer-Policy": "no-referrer"}


def assets_dir() -> Path | None:
    """Where the installed ``fastapi-offline`` keeps the bundles, or None if it is missing."""
    try:
        folder = Path(str(resources.files("fastapi_offline") / "static"))
    except ModuleNotFoundError:
        return None
    return folder if all((folder / name).is_file() for name in ASSETS) else None


def content_security_policy(html: str) -> str:
    """Only this origin, and the page's own inline scripts by hash."""
    hashes = " ".join(
        f"'sha256-{base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()}'"
        for script in _INLINE_SCRIPT.findall(html)
    )
    script_src = f"'self' {hashes}".strip()
    return (
        f"default-src 'self'; script-src {script_src}; style-src 'self' 'unsafe-inline'; "
        "img-src 'self' data:; font-src 'self' data:; connect-src 'self'; "
        "worker-src 'self' blob:; object-src 'none'; base-uri 'none'; form-action 'self'; "
        "frame-ancestors 'none'"
    )


def _secured(page: HTMLResponse) -> HTMLResponse:
    html = bytes(page.body).decode()
    headers = {**_HEADERS, "Content-Security-Policy": content_security_policy(html)}
    return HTMLResponse(html, headers=headers)


def install_api_docs(app: FastAPI) -> None:
    """Serve ``/docs``, its OAuth2 redirect page and ``/redoc`` from the packaged bundles.

    The app must be built with ``docs_url=None, redoc_url=None``.
    """
    folder = assets_dir()
    if folder is None:
        # The API still works; only its docs pages are missing, and the log says why.
        log.error(
            "the API docs' files (package fastapi-offline) are missing; pip install "
            "fastapi-offline (or reinstall umevo). /docs and /redoc are not served; "
            "/openapi.json is."
        )
        return
    redoc_js = (folder / "redoc.standalone.js").read_bytes().replace(REDOC_REMOTE_LOGO, EMPTY_IMAGE)

    @app.get(f"{ASSETS_URL}/redoc.standalone.js", include_in_schema=False)
    def redoc_bundle() -> Response:  # before the mount, which would serve the original
        return Response(
            redoc_js,
            media_type="text/javascript; charset=utf-8",
            headers={**_HEADERS, "Cache-Control": "no-cache"},
        )

    app.mount(ASSETS_URL, StaticFiles(directory=folder), name="api-docs-assets")
    openapi_url = app.openapi_url or "/openapi.json"
    oauth2_redirect_url = app.swagger_ui_oauth2_redirect_url

    @app.get(DOCS_URL, include_in_schema=False)
    def swagger_ui(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return _secured(
            get_swagger_ui_html(
                openapi_url=root + openapi_url,
                title=f"{app.title} - Swagger UI",
                oauth2_redirect_url=(root + oauth2_redirect_url) if oauth2_redirect_url else None,
                swagger_js_url=f"{root}{ASSETS_URL}/swagger-ui-bundle.js",
                swagger_css_url=f"{root}{ASSETS_URL}/swagger-ui.css",
                swagger_favicon_url=f"{root}{ASSETS_URL}/favicon.png",
                swagger_ui_parameters=SWAGGER_PARAMETERS,
            )
        )

    if oauth2_redirect_url:

        @app.get(oauth2_redirect_url, include_in_schema=False)
        def swagger_ui_redirect() -> HTMLResponse:
            return _secured(get_swagger_ui_oauth2_redirect_html())

    @app.get(REDOC_URL, include_in_schema=False)
    def redoc(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return _secured(
            get_redoc_html(
                openapi_url=root + openapi_url,
                title=f"{app.title} - ReDoc",
                redoc_js_url=f"{root}{ASSETS_URL}/redoc.standalone.js",
                redoc_favicon_url=f"{root}{ASSETS_URL}/favicon.png",
                with_google_fonts=False,
            )
        )
