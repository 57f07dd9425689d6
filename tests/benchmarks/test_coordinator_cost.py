"""`benchmarks/coordinator_cost.py` runs and reports what it promises (no timing is judged)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "coordinator_cost.py"
#: Results held for their generation's boundary (off by default), whose writes these count.
HELD = ("--write-behind-s", "0.5")


def test_the_coordinator_cost_benchmark_reports_one_boundary_write_per_generation() -> None:
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--generations", "4", "--repeats", "1", *HELD, "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert figures["benchmark"] == "coordinator_cost" and figures["generations"] == 4
    assert figures["cpu_ms_per_generation"] > 0
    storage = figures["storage_per_generation"]
    # Generation 0 starts alone; the 3 boundaries after it are one write each, which stores
    # the generation's results too (the others held for it); only the last generation's
    # results are writes of their own (it completes alone).
    assert storage["complete_and_start_generation"]["calls"] == 3 / 4
    assert storage["record_results"]["calls"] == 2 / 4
    assert figures["steady_cpu_ms_per_generation"] > 0
    assert figures["steady_from_generation"] == 2
    assert figures["excluded_executor_cpu_ms_per_generation"] > 0
    assert figures["statements_per_generation"] > 0  # the boundary's, at least, counted
    assert "get_fitness" not in storage
    row = storage["record_results"]
    assert 0 < row["p50_ms"] <= row["p90_ms"] <= row["max_ms"]


def test_the_verify_comparison_reports_the_re_evaluation_cost_against_the_evaluations() -> None:
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--verify", "--generations", "2", "--repeats", "1", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert figures["verify"] is True and figures["generations"] == 2
    assert figures["evaluation_cpu_ms_per_generation"] > 0
    # Generation 0's best and its first batch's spot check at least: something was re-run.
    assert figures["verified_individuals_per_generation"] >= 0.5
    assert figures["re_evaluation_cpu_ms_per_generation"] > 0
    share = (
        figures["re_evaluation_cpu_ms_per_generation"] / figures["evaluation_cpu_ms_per_generation"]
    )
    assert figures["re_evaluation_share_of_evaluation"] == share


ARGS = ("--generations", "3", "--repeats", "1")


def test_jobs_sets_the_jobs_per_generation_and_out_of_range_is_refused() -> None:
    done = subprocess.run(
        [sys.executable, str(SCRIPT), *ARGS, *HELD, "--jobs", "5", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert figures["jobs_per_generation"] == 5
    # Five results per generation, held and written with the boundary, except in the last
    # generation, each of whose results is a write of its own.
    assert figures["storage_per_generation"]["record_results"]["calls"] == 5 / 3
    refused = subprocess.run(
        [sys.executable, str(SCRIPT), "--jobs", "0"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert refused.returncode == 2
    assert "--jobs must be between 1 and 100" in refused.stderr
