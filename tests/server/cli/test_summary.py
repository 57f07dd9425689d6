"""`umevo run` / `umevo demo` end by saying how each copy of the best organiser ended, and
draw one timeline per copy."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from core.evolution import evolve
from core.spec import ExperimentSpec
from server.cli.summary import outcome_lines, replay_best, summary_json
from server.specs import load_spec_file

REPO = Path(__file__).resolve().parents[3]
ENDING = re.compile(
    r"^  copy (\d): (survived to the end \(\d+\.\d s\)"
    r"|collided with (the arena wall|a stationary obstacle|a moving obstacle) at t = \d+\.\d\d s"
    r"|battery ran empty at t = \d+\.\d\d s), \d+\.\d\d m travelled$",
    re.MULTILINE,
)
TINY = {
    "name": "tiny",
    "seed": 7,
    "organiser": {"behaviours": ["B1.1", "B2.1", "B3.1", "B4.1"]},
    "evaluation": {"copies": 3, "steps": 300, "battery_life_s": 3.0},
    "ga": {"population_size": 6, "generations": 2},
}


@pytest.mark.slow
def test_run_names_how_each_copy_of_the_best_organiser_ended(tmp_path):
    spec_path = tmp_path / "tiny.yaml"
    spec_path.write_text(yaml.safe_dump(TINY))
    env = {
        k: v for k, v in os.environ.items() if k not in ("UMEVO_DATABASE_URL", "UMEVO_REDIS_URL")
    }
    env |= {"UMEVO_DATA_DIR": str(tmp_path / "data"), "UMEVO_WORKERS": "0", "COLUMNS": "200"}
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "server.cli.main", "run", str(spec_path), "--out", str(out)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    text = done.stdout
    assert re.search(
        r"how the best organiser's 3 copies ended, replayed in generation \d+'s environment: "
        r"(all 3 copies survived|(none|\d) of (the )?3 (copies )?survived: .+)",
        text,
    ), text
    assert [int(m.group(1)) for m in ENDING.finditer(text)] == [0, 1, 2], text
    pictures = ["best-arena.png", *(f"best-timeline-copy{c}.png" for c in range(3))]
    for name in pictures:
        assert (out / name).stat().st_size > 0
        assert f"wrote {out / name}" in text


def test_json_summary_lists_each_copys_ending():
    spec = ExperimentSpec.model_validate(TINY)
    result = evolve(spec)
    best = replay_best(result)
    summary = summary_json(result, best, wall_s=1.0, pictures=[])
    copies = summary["best_copies"]
    assert [c["copy"] for c in copies] == [0, 1, 2]
    for c, outcome in zip(copies, best.outcomes, strict=True):
        assert c["ending"] in {"survived", "collided", "battery"}
        assert c["text"] == outcome.describe()
        assert c["distance_m"] == outcome.distance_m
    assert sum(c["distance_m"] for c in copies) == pytest.approx(summary["best_fitness"])
    assert summary["best_outcome"].startswith(("all 3", "none of the 3", "1 of 3", "2 of 3"))


@pytest.mark.slow
def test_the_demo_ends_with_an_organiser_that_survives_in_most_copies():
    spec = load_spec_file(REPO / "examples" / "demo.yaml").spec
    result = evolve(spec)
    best = replay_best(result)
    survived = sum(o.ending == "survived" for o in best.outcomes)
    told = "\n".join(outcome_lines(best))
    hint = (
        "the demo no longer ends with an organiser worth showing; if the simulator or the GA "
        "changed, pick the seed again as examples/demo.yaml's comments describe:\n" + told
    )
    assert 2 * survived > len(best.outcomes), hint
    assert result.best.best / len(best.outcomes) > 1.0, hint  # metres per copy in 20 s
