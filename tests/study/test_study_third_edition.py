"""`umevo study paper --edition 3` with a tiny budget: every part of the third edition runs and
lands in data.json under the keys issue 23 names, and the report renders from it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from core.study import budgets
from core.study.paired import EQUIVALENCE_MARGIN_M
from core.study.plan import generality_combinations
from server.cli.main import main
from server.study.figures import THIRD_FIGURE_NAMES
from server.study.report import DATA, REPORT, render_markdown
from tests.study.tiny_third import TINY_THIRD

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def third(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("third")
    with pytest.MonkeyPatch.context() as patch:
        patch.setitem(budgets.THIRD_EDITION_BUDGETS, "reduced", TINY_THIRD)
        args = ["study", "paper", "--budget", "reduced", "--edition", "3"]
        assert main([*args, "--data-dir", str(root / "data"), "--out", str(root / "out")]) == 0
    return root / "out"


def test_third_edition_data_holds_every_section_issue_23_names(third: Path) -> None:
    data = json.loads((third / DATA).read_text())
    assert data["edition"] == 3
    assert data["budget"]["generality_seeds"] == list(TINY_THIRD.generality_seeds)
    assert data["budget"]["validation_episodes"] == TINY_THIRD.validation_episodes
    for key in ("baselines", "search_comparison", "headline", "generality_tests", "cost"):
        assert data[key], key
    # the hooks of the analyses built elsewhere are named, not faked
    assert data["pending_steps"] == [k for k in ("oracle", "deaths") if k not in data]

    baselines = data["baselines"]["combinations"]
    assert len(baselines) == len(generality_combinations())
    for row in baselines.values():
        assert row["tuning_score"] >= row["untuned_tuning_score"]
        assert row["tuning_robot_steps"] > 0 and row["ga_run_robot_steps"] > 0


def test_third_edition_compares_ga_and_cma_es_paired_by_seed_at_checkpoints(third: Path) -> None:
    comparison = json.loads((third / DATA).read_text())["search_comparison"]
    design = TINY_THIRD.search_comparison
    assert design is not None
    ga, cma = comparison["arms"]["ga"]["seeds"], comparison["arms"]["cma-es"]["seeds"]
    assert set(ga) == set(cma) == {str(s) for s in design.seeds}
    for seed in ga:
        assert ga[seed]["robot_steps"] == cma[seed]["robot_steps"]  # equal evaluations
        assert ga[seed]["generations"] == cma[seed]["generations"] == [0, 2, 4]
        for row in (ga[seed], cma[seed]):
            # best so far never falls as the checkpoints advance
            best = row["training_best_so_far"]
            assert best == sorted(best)
    test = comparison["test"]
    assert test["seeds"] == len(design.seeds)
    expected = [cma[s]["scores"][-1] - ga[s]["scores"][-1] for s in sorted(ga, key=int)]
    assert test["per_seed_differences"] == pytest.approx(expected)
    assert 0 <= test["signed_rank"]["p"] <= 1 and "cohens_dz" in test
    assert comparison["hand_coded"]["low"] <= comparison["hand_coded"]["mean"]


def test_third_edition_headline_is_a_paired_test_at_the_margin_stated_before_the_run(
    third: Path,
) -> None:
    data = json.loads((third / DATA).read_text())
    headline = data["headline"]
    assert headline["margin_m"] == EQUIVALENCE_MARGIN_M
    assert headline["verdict"] in {"superior", "equivalent", "inferior", "undecided"}
    episodes = data["configs"]["basic/I"]["validation_i_episodes"]
    assert len(episodes) == len(TINY_THIRD.basic_seeds)
    assert all(len(row) == TINY_THIRD.validation_episodes for row in episodes)
    assert headline["bootstrap"]["seeds"] == len(TINY_THIRD.basic_seeds)
    tests = data["generality_tests"]
    assert tests["family"] == TINY_THIRD.generality_family == "pooled"
    assert tests["of"] == len(generality_combinations())


def test_third_edition_report_renders_from_its_data_with_its_figures(third: Path) -> None:
    data = json.loads((third / DATA).read_text())
    text = (third / REPORT).read_text()
    assert text == render_markdown(data)
    conclusion = text.split("## Conclusion")[1]
    assert "TOST" in conclusion and "signed-rank" in conclusion
    assert "plateau" not in conclusion
    for name in THIRD_FIGURE_NAMES:
        assert (third / "figures" / name).stat().st_size > 10_000


def test_third_edition_measures_the_headroom_to_the_oracle_in_every_arm(third: Path) -> None:
    data = json.loads((third / DATA).read_text())
    oracle = data["oracle"]
    n = TINY_THIRD.oracle_episodes
    assert oracle["episodes"] == n and "not a proof of a bound" in oracle["reference"]
    assert set(oracle["arms"]) == {"quartet", "1112", "no_moving_obstacles", "avoiding_obstacles"}
    for arm in oracle["arms"].values():
        o = np.asarray(arm["oracle"]["episodes"])
        e = np.asarray(arm["evolved"]["episodes"])
        h = np.asarray(arm["hand_coded"]["episodes"])
        assert o.shape == h.shape == (n,) and e.shape[1] == n
        gap = arm["gap"]
        assert gap["headroom_m"] == pytest.approx(o.mean() - h.mean())
        if gap["closed"] is not None:
            assert gap["closed"] == pytest.approx((e.mean() - h.mean()) / (o.mean() - h.mean()))
        for c in arm["comparisons"]:
            assert c["p_holm"] >= c["p_two_sided"]
    # The oracle's episodes are the first of the broader validation every number uses: the
    # quartet's and 1112's evolved and hand-coded organisers score there as in `configs`.
    for arm, config in (("quartet", "basic/I"), ("1112", "generality/1112")):
        row = oracle["arms"][arm]
        validated = np.asarray(data["configs"][config]["validation_i_episodes"])[:, :n]
        np.testing.assert_allclose(row["evolved"]["episodes"], validated)
        np.testing.assert_allclose(
            row["hand_coded"]["episodes"], data["configs"][config]["hand_coded_i_episodes"][:n]
        )
    assert data["validation"]["stream"] == "broad_validation"
    deaths = data["deaths"]["arenas"]["default"]["measure_i"]["evolved"]
    k = TINY_THIRD.deaths_episodes
    basic = np.asarray(data["configs"]["basic/I"]["validation_i_episodes"])[:, :k]
    assert list(deaths.values()) == pytest.approx(list(basic.mean(axis=1)))
    assert data["pending_steps"] == []


def test_third_edition_results_are_its_own_and_name_the_oracle_for_what_it_is(third: Path) -> None:
    text = (third / REPORT).read_text()
    results = text.split("## Results")[1].split("## Conclusion")[0]
    assert "**Headroom.**" in results and "not a proof of a bound" in results
    for second_edition in ("**Measure I against measure II.**", "**Scaling.**", "tuning study"):
        assert second_edition not in results
    assert "## The headroom" in text and "figures/headroom.png" in text
    conclusion = text.split("## Conclusion")[1]
    assert "of the headroom to the oracle" in conclusion.lower()
