"""/docs (Swagger UI) and /redoc (ReDoc) render the API offline: in a real browser every
request stays on the server's own origin, the pages' Content-Security-Policy allows only it,
and nothing in the page fails (the ``page`` fixture fails on any console error)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tests.dashboard.conftest import LiveServer


def _record_requests(page: Any) -> list[str]:
    urls: list[str] = []
    page.on("request", lambda request: urls.append(request.url))
    return urls


def _left_the_server(urls: list[str], live_server: LiveServer) -> list[str]:
    # blob: is ReDoc's search worker, built in the page from the served bundle.
    local = (f"{live_server.url}/", f"blob:{live_server.url}/", "data:")
    return [url for url in urls if not url.startswith(local)]


def test_docs_renders_the_operations_with_no_request_leaving_the_server(
    page: Any, live_server: LiveServer, screenshots: Path
) -> None:
    urls = _record_requests(page)
    page.goto("/docs")
    submit = page.locator('.opblock-post .opblock-summary-path[data-path="/experiments"]')
    submit.wait_for()
    assert submit.inner_text().strip() == "/experiments"
    assert page.locator(".opblock-get").count() >= 5  # the other routes are there too
    page.wait_for_load_state("networkidle")
    page.screenshot(path=str(screenshots / "docs.png"), full_page=False)

    assert _left_the_server(urls, live_server) == []
    assert f"{live_server.url}/openapi.json" in urls
    assert f"{live_server.url}/docs/assets/swagger-ui-bundle.js" in urls


def test_redoc_renders_the_operations_with_no_request_leaving_the_server(
    page: Any, live_server: LiveServer, screenshots: Path
) -> None:
    urls = _record_requests(page)
    page.goto("/redoc")
    page.locator("h2", has_text="Submit Experiment").wait_for()
    assert page.locator("redoc h1").first.inner_text().startswith("umevo")
    page.wait_for_load_state("networkidle")
    page.screenshot(path=str(screenshots / "redoc.png"), full_page=False)

    assert _left_the_server(urls, live_server) == []
    assert f"{live_server.url}/docs/assets/redoc.standalone.js" in urls


def test_docs_pages_allow_scripts_from_the_server_only(live_server: LiveServer) -> None:
    for path in ("/docs", "/redoc"):
        response = live_server.client.get(path)
        assert response.status_code == 200
        policy = response.headers["content-security-policy"]
        script_src = next(p for p in policy.split("; ") if p.startswith("script-src "))
        assert script_src.split()[1] == "'self'"
        assert all(source.startswith("'sha256-") for source in script_src.split()[2:])
        assert "cdn" not in response.text
