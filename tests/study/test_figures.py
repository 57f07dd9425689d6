"""Every figure the report links is drawn, from a study's numbers (here the committed reduced
study's data.json, synthetic curves and a replay of the hand-coded organiser)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from core.evaluation.evaluate import replay
from core.evaluation.organiser import genome_layout
from core.study.analysis import band
from core.study.baselines import hand_coded_chromosome
from core.study.plan import BUDGETS, study_plan
from server.study.figures import FIGURE_NAMES, render_figures
from server.study.numbers import StudyNumbers
from server.study.runner import RunResult
from server.study.significance import study_statistics
from server.study.text import render_markdown
from tests.study.synthetic import committed_data


@pytest.fixture(scope="module")
def numbers() -> StudyNumbers:
    data = committed_data()
    run = next(r for r in study_plan(BUDGETS["reduced"]) if r.key == data["analysis"]["run"])
    chromosome = hand_coded_chromosome(genome_layout(run.spec.organiser))
    traces = [replay(run.spec, chromosome, generation_seed=s) for s in (1, 2)]
    rng = np.random.default_rng(0)
    curves = {
        config: {"best": band([rng.random(15).cumsum() for _ in range(2)]),
                 "mean": band([rng.random(15).cumsum() / 2 for _ in range(2)])}
        for config in data["configs"]
    }  # fmt: skip
    zeros = np.zeros(15)
    analysed = RunResult(
        run, "exp-test", zeros, zeros, zeros, 0, 0.0, 0, 0, 1, chromosome, np.zeros(3),
        ("running",) * 3, None, None,
    )  # fmt: skip
    return StudyNumbers(
        data=data, curves=curves, traces=traces, analysed=analysed, analysed_chromosome=chromosome
    )


def test_every_linked_figure_is_drawn(numbers: StudyNumbers) -> None:
    figures = render_figures(numbers, study_statistics(numbers.data))
    assert set(figures) == set(FIGURE_NAMES)
    for name, png in figures.items():
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000, name
    linked = set(re.findall(r"\(figures/([a-z-]+\.png)\)", render_markdown(numbers.data)))
    assert linked == set(FIGURE_NAMES)
