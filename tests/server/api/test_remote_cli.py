"""`umevo submit | status | watch | results` against the API through a TestClient."""

from __future__ import annotations

import argparse
import http.server
import json
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from fastapi.testclient import TestClient

from server.cli import remote
from server.client import Client
from tests.server.api.conftest import AUTH, Seeded, storage_of, tiny_spec


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="umevo")
    remote.add_remote_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.handler(args))


@pytest.fixture
def api(client: TestClient, monkeypatch: pytest.MonkeyPatch) -> TestClient:
    client.headers.update(AUTH)
    monkeypatch.setattr(remote, "make_client", lambda args: Client(client))
    return client


def test_submit_yaml_prints_the_id(
    api: TestClient, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(tiny_spec()))
    assert run_cli(["submit", str(path)]) == 0
    experiment_id = capsys.readouterr().out.strip()
    assert api.get(f"/experiments/{experiment_id}").json()["name"] == "tiny"


def test_submit_shows_field_and_fix_of_a_refused_spec(
    api: TestClient, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(tiny_spec(ga={"generations": 10**9})))
    assert run_cli(["submit", str(path)]) == 2
    err = capsys.readouterr().err
    assert "ga.generations" in err and "1000000000" in err and "20000" in err
    assert api.get("/experiments").json()["total"] == 0


def test_submit_missing_file_is_explained(
    api: TestClient, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_cli(["submit", str(tmp_path / "nope.yaml")]) == 2
    assert "no spec file" in capsys.readouterr().err


def test_status_lists_and_shows(
    api: TestClient, seeded: Seeded, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_cli(["status"]) == 0
    assert seeded.experiment_id in capsys.readouterr().out
    assert run_cli(["status", seeded.experiment_id, "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["current_generation"] == 1


def test_status_of_one_experiment_counts_its_refused_results_by_reason_and_worker_names(
    api: TestClient, seeded: Seeded, capsys: pytest.CaptureFixture[str]
) -> None:
    storage = storage_of(api)
    storage.record_rejected(seeded.experiment_id, 0, 0, "verification failed: x", worker="m1")
    for _ in range(2):
        storage.record_rejected(seeded.experiment_id, 0, 0, "quarantined worker 'm1'", worker="m1")
    storage.record_rejected(seeded.experiment_id, 0, 0, "fitness is NaN", worker="m2")
    assert run_cli(["status", seeded.experiment_id]) == 0
    shown = " ".join(capsys.readouterr().out.split())  # as read, whatever the table's wrapping
    assert "rejected results 4 (verification 1, quarantined 2, invalid 1) from 2 worker" in shown


def test_results_json_has_generations_and_best(
    api: TestClient, seeded: Seeded, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_cli(["results", seeded.experiment_id, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["generations"]) == 1
    assert out["best"]["index"] == seeded.best_index
    assert run_cli(["results", seeded.experiment_id]) == 0
    assert "U[B1.1] =" in capsys.readouterr().out


def test_watch_ends_with_the_experiment(
    api: TestClient, seeded: Seeded, capsys: pytest.CaptureFixture[str]
) -> None:
    api.post(f"/experiments/{seeded.experiment_id}/cancel")
    assert run_cli(["watch", seeded.experiment_id, "--interval", "0.01"]) == 1
    assert "cancelled" in capsys.readouterr().out


def test_unknown_experiment_and_unreachable_server(
    api: TestClient, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_cli(["status", "exp-missing"]) == 2
    assert "not found" in capsys.readouterr().err
    monkeypatch.undo()  # the real client, aimed at a closed port
    assert run_cli(["status", "--server", "http://127.0.0.1:1", "--token", "x"]) == 3
    assert "cannot reach the umevo server" in capsys.readouterr().err


class _NotUmevo(http.server.BaseHTTPRequestHandler):
    """Some other web server: HTML for /experiments, an HTML 404 page for the rest."""

    def do_GET(self) -> None:
        found = self.path.split("?")[0] == "/experiments"
        body = b"<!DOCTYPE html><html><body><h1>" + (b"Hello" if found else b"404") + b"</h1>"
        self.send_response(200 if found else 404)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: object) -> None:
        pass


@pytest.fixture
def other_server() -> Iterator[str]:
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _NotUmevo)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()
    thread.join()


@pytest.mark.parametrize("argv", [["status"], ["status", "exp-1"], ["results", "exp-1"]])
def test_a_server_url_that_is_not_umevo_is_one_line_naming_server(
    other_server: str, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    # Another web server at --server answered HTML: the CLI printed "Expecting value: line 1
    # column 1 (char 0)" for a 200, and the whole HTML page for a 404.
    assert run_cli([*argv, "--server", other_server, "--token", "x"]) == 3
    err = capsys.readouterr().err
    assert err.startswith(f"umevo: the server at {other_server}")
    assert "is not a umevo server" in err and "--server" in err
    assert "<" not in err and "Expecting value" not in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", ["status", "watch", "results"])
def test_an_unknown_id_names_the_cli_command_that_lists_the_ids(
    api: TestClient, command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    # The server's fix speaks HTTP ("GET /experiments lists the experiments"); a CLI user's
    # next step is umevo status.
    assert run_cli([command, "exp-missing"]) == 2
    err = capsys.readouterr().err
    assert "experiment 'exp-missing' not found" in err
    assert "umevo status lists the experiments and their ids" in err
