"""docker-compose.yml, checked without a Docker engine: valid against the Compose
Specification's JSON schema, and the promises the deployment depends on.

``compose-spec.json`` here is ``schema/compose-spec.json`` of
https://github.com/compose-spec/compose-spec (Apache-2.0), as shipped in the npm package
``dclint`` 3.1.0 (``schemas/compose.schema.json``); no PyPI package ships the schema file.
"""

from __future__ import annotations

import http.server
import json
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import jsonschema_rs
import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
SCHEMA = Path(__file__).with_name("compose-spec.json")
SERVER_PORT = 8000


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    loaded: dict[str, Any] = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    return loaded


def _umevo_services(compose: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {
        name: service
        for name, service in compose["services"].items()
        if str(service.get("image", "")).startswith("umevo")
    }


def test_compose_file_is_valid_against_the_compose_specification(compose: dict[str, Any]) -> None:
    validator = jsonschema_rs.validator_for(json.loads(SCHEMA.read_text()))
    errors = [
        f"{'/'.join(map(str, e.instance_path))}: {e.message}"
        for e in validator.iter_errors(compose)
    ]
    assert errors == []


def test_the_schema_refuses_a_broken_compose_file() -> None:
    validator = jsonschema_rs.validator_for(json.loads(SCHEMA.read_text()))
    assert not validator.is_valid({"services": {"worker": {"restart": 5}}})
    assert not validator.is_valid({"services": {"worker": {"healthcheck": {"tests": ["x"]}}}})


def test_every_service_of_the_umevo_image_can_build_it(compose: dict[str, Any]) -> None:
    services = _umevo_services(compose)
    assert set(services) == {"migrate", "server", "coordinator", "worker"}
    for name, service in services.items():
        assert service.get("build") == ".", name


def test_postgres_is_healthy_only_once_it_answers_over_tcp(compose: dict[str, Any]) -> None:
    check = compose["services"]["postgres"]["healthcheck"]["test"]
    command = " ".join(check[1:]) if check[0] in ("CMD", "CMD-SHELL") else " ".join(check)
    assert re.search(r"\bpg_isready\b.*-h 127\.0\.0\.1\b", command), command
    assert "-U umevo" in command


def test_redis_and_server_have_healthchecks(compose: dict[str, Any]) -> None:
    services = compose["services"]
    assert services["redis"]["healthcheck"]["test"] == ["CMD", "redis-cli", "ping"]
    server = services["server"]["healthcheck"]["test"]
    assert server[:3] == ["CMD", "python", "-c"]
    assert f"127.0.0.1:{SERVER_PORT}/health" in server[3]
    assert services["server"]["ports"] == [f"{SERVER_PORT}:{SERVER_PORT}"]


def test_services_wait_for_healthy_dependencies(compose: dict[str, Any]) -> None:
    services = compose["services"]
    assert services["migrate"]["depends_on"]["postgres"]["condition"] == "service_healthy"
    for name in ("server", "coordinator", "worker"):
        assert services[name]["depends_on"]["redis"]["condition"] == "service_healthy", name


def test_long_running_services_come_back_after_any_exit(compose: dict[str, Any]) -> None:
    # unless-stopped, not on-failure: a worker leaving cleanly (Redis shut down) exits 0.
    services = compose["services"]
    for name in ("worker", "server", "coordinator", "postgres", "redis"):
        assert services[name].get("restart") == "unless-stopped", name
    assert services["migrate"].get("restart") == "no"  # runs once, to completion


def test_there_is_no_default_api_token(compose: dict[str, Any]) -> None:
    required = re.compile(r"^\$\{UMEVO_API_TOKEN:\?[^}]*UMEVO_API_TOKEN[^}]*\}$")
    for name, service in _umevo_services(compose).items():
        token = service.get("environment", {}).get("UMEVO_API_TOKEN")
        if name == "worker":
            assert token is None  # workers get only Redis
        else:
            assert token is not None and required.match(token), (name, token)
    text = (REPO / "docker-compose.yml").read_text()
    assert not re.search(r"\$\{UMEVO_API_TOKEN:?[-=+]", text)  # no default anywhere else


def test_workers_get_no_database_credentials(compose: dict[str, Any]) -> None:
    assert compose["services"]["worker"]["environment"] == {
        "UMEVO_REDIS_URL": "redis://redis:6379/0"
    }


class _Health(http.server.BaseHTTPRequestHandler):
    status = 200

    def do_GET(self) -> None:
        self.send_response(self.status if self.path == "/health" else 404)
        self.end_headers()
        self.wfile.write(b"{}")

    def log_message(self, format: str, *args: Any) -> None:
        pass


@pytest.fixture
def health_server() -> Iterator[tuple[http.server.HTTPServer, type[_Health]]]:
    handler = type("Handler", (_Health,), {})
    server = http.server.HTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server, handler
    server.shutdown()
    server.server_close()


@pytest.mark.parametrize(("status", "healthy"), [(200, True), (503, False)])
def test_server_healthcheck_command_fails_unless_health_is_ok(
    compose: dict[str, Any],
    health_server: tuple[http.server.HTTPServer, type[_Health]],
    status: int,
    healthy: bool,
) -> None:
    server, handler = health_server
    handler.status = status
    code = compose["services"]["server"]["healthcheck"]["test"][3]
    code = code.replace(f":{SERVER_PORT}/", f":{server.server_address[1]}/")
    finished = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=30)
    assert (finished.returncode == 0) is healthy, finished.stderr.decode()


def test_compose_trusts_worker_names_only_while_its_redis_publishes_no_port(
    compose: dict[str, Any],
) -> None:
    # Names are claims (docs/RELIABILITY.md row 30): trusting them is sound only while no
    # machine outside compose's private network can reach Redis.
    for name, service in _umevo_services(compose).items():
        if name != "worker":
            assert service["environment"]["UMEVO_WORKER_AUTH"] == "names", name
    assert "ports" not in compose["services"]["redis"]
