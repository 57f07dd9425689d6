"""Fixtures for the dashboard tests: a real uvicorn server with its embedded coordinator on a
free 127.0.0.1 port, and Debian's headless Chromium driven by Playwright.

Without Chromium or the playwright package the browser tests skip with the reason, and fail
under ``CI=true``. Every page's screenshot is saved under the test's ``screenshots`` folder.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn

from server.app import create_app
from server.coordinator.background import BackgroundCoordinator
from server.settings import Settings
from tests.services import chromium_path, service_missing

TOKEN = "dashboard-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-gpu",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
#: A spec that finishes its 30 generations in about a second.
TINY: dict[str, Any] = {
    "name": "tiny",
    "seed": 1,
    "ga": {"population_size": 6, "generations": 30},
    "evaluation": {"steps": 150, "copies": 2},
}


@dataclass
class LiveServer:
    url: str
    client: httpx.Client
    names: list[str] = field(default_factory=list)
    #: the server's own Storage, for fixtures that need many experiments without running them
    storage: Any = None
    #: the server's Settings (a test that changes one puts it back)
    settings: Any = None

    def submit(self, name: str, **overrides: Any) -> str:
        """Submit TINY (with overrides per section) and return the new experiment's id."""
        spec: dict[str, Any] = {**TINY, "name": name}
        for section, values in overrides.items():
            spec[section] = (
                {**TINY.get(section, {}), **values} if isinstance(values, dict) else values
            )
        response = self.client.post("/experiments", json=spec, headers=AUTH)
        assert response.status_code == 201, response.text
        experiment_id: str = response.json()["id"]
        return experiment_id

    def wait_status(self, experiment_id: str, statuses: set[str], timeout_s: float = 60.0) -> dict:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            body: dict = self.client.get(f"/experiments/{experiment_id}").json()
            if body["status"] in statuses:
                return body
            time.sleep(0.1)
        pytest.fail(f"{experiment_id} did not reach {statuses} in {timeout_s} s")


@pytest.fixture(scope="module")
def live_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """`umevo serve` in a thread: the app, its coordinator (one inline process) and SQLite."""
    data_dir = tmp_path_factory.mktemp("data")
    settings = Settings(data_dir=data_dir, api_token=TOKEN, workers=1)
    app = create_app(settings=settings, coordinator_factory=BackgroundCoordinator)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    server = uvicorn.Server(
        uvicorn.Config(app, log_level="warning", lifespan="on", access_log=False)
    )
    thread = threading.Thread(
        target=server.run, kwargs={"sockets": [sock]}, name="dashboard-test-server", daemon=True
    )
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            pytest.fail("the test server did not start")
        time.sleep(0.02)
    url = f"http://127.0.0.1:{port}"
    with httpx.Client(base_url=url, timeout=30) as client:
        yield LiveServer(url=url, client=client, storage=app.state.storage, settings=settings)
    server.should_exit = True
    thread.join(20)
    sock.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """Headless Chromium (Debian's); never a Playwright-downloaded browser."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        service_missing("the playwright package is not installed; pip install playwright")
    executable = chromium_path()
    with sync_playwright() as playwright:
        instance = playwright.chromium.launch(
            executable_path=executable, args=CHROMIUM_ARGS, headless=True
        )
        try:
            yield instance
        finally:
            instance.close()


@pytest.fixture
def screenshots(tmp_path: Path) -> Path:
    folder = tmp_path / "screenshots"
    folder.mkdir()
    return folder


@pytest.fixture
def page(browser: Any, live_server: LiveServer, screenshots: Path) -> Iterator[Any]:
    """A fresh browser context (empty localStorage) on the live server; fails on JS errors."""
    context = browser.new_context(
        viewport={"width": 1400, "height": 1000}, base_url=live_server.url
    )
    context.set_default_timeout(15_000)
    tab = context.new_page()
    errors: list[str] = []
    tab.on("pageerror", lambda error: errors.append(f"uncaught: {error}"))
    tab.on(
        "console",
        lambda message: (
            errors.append(f"console.error: {message.text}")
            if message.type == "error" and "Failed to load resource" not in message.text
            else None
        ),
    )
    try:
        yield tab
        assert not errors, "JavaScript errors in the page:\n" + "\n".join(errors)
    finally:
        try:
            tab.screenshot(path=str(screenshots / "last.png"), full_page=True)
        finally:
            context.close()


def save_token(page: Any) -> None:
    """Type the token into the top bar once, as a user would, and wait for the check."""
    page.fill("#token-input", TOKEN)
    page.click("#token-save")
    page.wait_for_selector("#token-state.ok")
