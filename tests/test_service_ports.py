"""No test names a service's port or a loopback address with a port itself: every service URL
comes from the variables `tests.services` reads, so `make test` runs on a machine whose
Postgres and Redis listen elsewhere (README, Running the tests)."""

from __future__ import annotations

import re
from pathlib import Path

from tests.serving import REPO

TESTS = REPO / "tests"
#: The one module that may name them: it holds the defaults of the variables.
HOME = TESTS / "services.py"
#: Postgres's and Redis's standard ports, anywhere (a URL, an int, a message).
STANDARD_PORT = re.compile(r"(?<![\d.])(5432|6379)(?![\d.])")
#: A loopback host with a literal port. Port 1 is allowed: nothing listens there, which is
#: what the tests of an unreachable server need.
LOOPBACK_PORT = re.compile(r"(?:localhost|127\.0\.0\.1|\[::1\]|0\.0\.0\.0):(\d+)")
#: Text that names a port but no service any test reaches, each with why.
ALLOWED = {
    ("tests/deploy/test_compose.py", '"UMEVO_REDIS_URL": "redis://redis:6379/0"'): (
        "docker-compose.yml's own URL, compared as text, never connected to"
    ),
}


def literal_ports(root: Path = TESTS) -> list[str]:
    """``path:line: text`` of every line under ``root`` that names a port literally."""
    found = []
    for path in sorted(root.rglob("*.py")):
        if path == HOME or path == Path(__file__):
            continue
        relative = (path.relative_to(REPO) if path.is_relative_to(REPO) else path).as_posix()
        allowed = [text for (where, text) in ALLOWED if where == relative]
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            if any(text in line for text in allowed):
                continue
            loopback = [p for p in LOOPBACK_PORT.findall(line) if p != "1"]
            if STANDARD_PORT.search(line) or loopback:
                found.append(f"{relative}:{number}: {line.strip()}")
    return found


def test_no_test_file_names_a_service_port_or_a_loopback_port() -> None:
    found = literal_ports()
    assert not found, (
        "these lines name a port literally; take the URL from tests.services (POSTGRES_URL, "
        "REDIS_URL, postgres_server()) or a free port (tests.serving.free_port):\n"
        + "\n".join(found)
    )


def test_the_check_catches_each_kind_of_literal_port(tmp_path: Path) -> None:
    (tmp_path / "test_bad.py").write_text(
        'A = "postgresql+psycopg://postgres@db:5432/test"\n'
        "B = 6379\n"
        'C = f"http://127.0.0.1:8000/health"\n'
        'D = "redis://localhost:6380/0"\n'
        'OK = "redis://127.0.0.1:1/0"  # the unreachable port\n'
        "OK2 = 54321  # no standard port\n"
        'OK3 = f"http://127.0.0.1:{port}"\n'
    )
    found = [line.split(": ", 1)[0].rsplit(":", 1)[1] for line in literal_ports(tmp_path)]
    assert found == ["1", "2", "3", "4"]
