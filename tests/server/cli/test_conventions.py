"""The conventions of the `umevo` command: --version, and help on everything."""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from importlib.metadata import version
from pathlib import Path

import pytest

from server.cli.main import build_parser, main


def test_version_prints_the_installed_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        main(["--version"])
    assert stopped.value.code == 0
    assert capsys.readouterr().out.strip() == f"umevo {version('umevo')}"


def _parsers(
    parser: argparse.ArgumentParser, name: str
) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for command, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {command}")


def _undocumented(parser: argparse.ArgumentParser, name: str) -> list[str]:
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helped = {choice.dest for choice in action._choices_actions if choice.help}
            missing += [f"{name} {c} (the command)" for c in action.choices if c not in helped]
        elif not action.help:
            missing.append(f"{name} {'/'.join(action.option_strings) or action.dest}")
    return missing


def test_every_option_and_argument_of_every_command_has_help() -> None:
    parsers = list(_parsers(build_parser(), "umevo"))
    assert len(parsers) > 10  # the walk reaches the subcommands
    missing = [item for name, parser in parsers for item in _undocumented(parser, name)]
    assert missing == [], "add help= to: " + ", ".join(missing)


def test_a_folder_given_as_a_file_is_one_line_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # umevo token add bob --file DIR raised IsADirectoryError with a traceback (only
    # FileNotFoundError was caught).
    assert main(["token", "add", "bob", "--file", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("umevo: ") and "Is a directory" in err and str(tmp_path) in err
    assert "Traceback" not in err and "Try 'umevo token --help'." in err


def test_the_command_starts_without_the_study_reports_libraries() -> None:
    """Every `umevo` process (each worker, each `umevo serve`) imports the CLI: scipy.stats
    and matplotlib, most of its import time, are loaded only by a study that writes a report."""
    heavy = ["scipy.stats", "matplotlib", "server.study.report"]
    probe = f"import sys, server.cli.main; print([m for m in {heavy!r} if m in sys.modules])"
    root = Path(__file__).resolve().parents[3]
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=root, capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_help_lists_pause_resume_cancel_and_study_spec() -> None:
    def helped(*args: str) -> str:
        done = subprocess.run(
            [sys.executable, "-m", "server.cli.main", *args, "--help"],
            env=os.environ | {"COLUMNS": "100"},
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 0, done.stderr
        return done.stdout

    top = helped()
    for command, words in [
        ("pause", "pause a queued or running experiment"),
        ("resume", "continue a paused experiment"),
        ("cancel", "stop an experiment for good"),
        ("results", "what an experiment found"),
    ]:
        # One line per command, its help beside it (the column is as wide as the longest name).
        assert re.search(rf"\n    {command} +{re.escape(words)}", top), top
    assert "spec" in helped("study") and "exact, complete spec" in helped("study")
