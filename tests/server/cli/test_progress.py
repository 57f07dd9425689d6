"""The progress bar of `umevo run` and `umevo watch`: running time that stops while paused, an
ETA from the pace so far, and a bar that ends on the final generation count and best."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from server.cli.progress import RunningClock, clock, describe_time
from tests.serving import REPO


class FakeTime:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_the_running_clock_counts_no_time_while_paused_or_queued() -> None:
    time = FakeTime()
    running = RunningClock(already_s=10.0, now=time)
    for at, status in [(0, "queued"), (5, "running"), (8, "paused"), (100, "paused")]:
        time.now = at
        running.observe(status)
    time.now = 101
    running.observe("running")
    time.now = 103
    running.observe("completed")
    # 10 s before the first read, 5-8 and 101-103 running; the 92 s paused and 5 s queued not.
    assert running.elapsed_s == 15.0
    assert describe_time(running, 30, 30, "completed") == "0:00:15 elapsed"


def test_the_eta_is_the_running_pace_so_far_times_the_generations_left() -> None:
    time = FakeTime()
    running = RunningClock(now=time)
    running.observe("running")
    assert describe_time(running, 0, 100, "running") == "0:00:00 elapsed, ETA -:--:--"
    time.now = 40
    running.observe("running")
    assert running.eta_s(20, 100) == 160.0  # 2 s per generation, 80 left
    assert describe_time(running, 20, 100, "running") == "0:00:40 elapsed, ETA 0:02:40"
    time.now = 1000
    running.observe("paused")
    assert describe_time(running, 20, 100, "paused") == "0:16:40 elapsed, paused"
    assert clock(3600 * 12) == "12:00:00"


TINY = {
    "name": "tiny",
    "seed": 7,
    "evaluation": {"copies": 3, "steps": 300, "battery_life_s": 3.0},
    "ga": {"population_size": 6, "generations": 4},
}


@pytest.mark.slow
@pytest.mark.parametrize("threshold", [None, 0.01])
def test_run_ends_its_bar_on_the_final_generation_count_and_best(
    tmp_path: Path, threshold: float | None
) -> None:
    spec = TINY | {"ga": TINY["ga"] | {"fitness_threshold": threshold}}
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(spec))
    env = {
        k: v for k, v in os.environ.items() if k not in ("UMEVO_DATABASE_URL", "UMEVO_REDIS_URL")
    }
    env |= {"UMEVO_DATA_DIR": str(tmp_path / "data"), "UMEVO_WORKERS": "0", "COLUMNS": "200"}
    done = subprocess.run(
        [sys.executable, "-m", "server.cli.main", "run", str(path), "--out", str(tmp_path)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    best = re.search(r"^best fitness (\d+\.\d{3}) m in generation", done.stdout, re.MULTILINE)
    assert best, done.stdout
    rows = re.findall(r"^│\s+(\d+) │", done.stdout, re.MULTILINE)
    generations = int(rows[-1]) + 1  # the summary table's last row is the last generation
    if threshold is not None:
        assert generations < 4  # the threshold stopped it early
    bar = [line for line in done.stdout.splitlines() if line.startswith("tiny (exp-")]
    assert re.search(
        rf" {generations}/{generations} best {best.group(1)} m \d+:\d\d:\d\d elapsed$", bar[-1]
    ), bar
