"""The dashboard's list paging, the compare view, the study's small multiples and the submit
form's compute estimate, in a real browser against a real server."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from core.spec import ExperimentSpec
from server.specs.estimate import about, spell_core_hours, spell_duration
from server.storage.records import ExperimentStatus
from tests.dashboard.conftest import TINY, LiveServer

BULK = 205  # past the API's largest page (200)


@pytest.fixture(scope="module")
def bulk(live_server: LiveServer) -> list[str]:
    """BULK cancelled experiments straight into the server's storage (nothing runs), oldest
    first; their names are bulk-000 ... bulk-204."""
    ids = []
    for k in range(BULK):
        spec = ExperimentSpec.model_validate({**TINY, "name": f"bulk-{k:03d}"})
        record = live_server.storage.create_experiment(
            spec.model_dump(mode="json"), seed=spec.seed, name=spec.name
        )
        live_server.storage.set_status(record.id, ExperimentStatus.CANCELLED)
        ids.append(record.id)
    return ids


def _names(page: Any) -> list[str]:
    names: list[str] = page.locator("#experiment-table a.exp-link").all_inner_texts()
    return names


def _total(live_server: LiveServer, status: str | None = None) -> int:
    params: dict[str, str | int] = {"limit": 1}
    if status:
        params["status"] = status
    total: int = live_server.client.get("/experiments", params=params).json()["total"]
    return total


def test_list_pages_past_the_first_200_and_keeps_the_status_filter(
    page: Any, live_server: LiveServer, bulk: list[str]
):
    finished = live_server.submit("not-cancelled")
    live_server.wait_status(finished, {"completed"})
    total, cancelled = _total(live_server), _total(live_server, "cancelled")
    assert total > 200 and cancelled >= BULK

    page.goto("/")
    page.wait_for_selector(f"#page-info:text('page 1 of 2 · 1–200 of {total}')")
    assert len(_names(page)) == 200
    assert "bulk-000" not in _names(page)  # the oldest is beyond the first page
    assert page.is_disabled("#page-prev")

    page.click("#page-next")
    page.wait_for_selector(f"#page-info:text('page 2 of 2 · 201–{total} of {total}')")
    assert "bulk-000" in _names(page)
    assert page.is_disabled("#page-next")
    assert page.evaluate("location.hash") == "#/?page=2"

    page.select_option("#status-filter", "cancelled")  # a new filter starts at its first page
    page.wait_for_selector(f"#page-info:text('page 1 of 2 · 1–200 of {cancelled}')")
    assert "not-cancelled" not in _names(page)
    page.click("#page-next")
    page.wait_for_selector(f"#page-info:text('page 2 of 2 · 201–{cancelled} of {cancelled}')")
    assert "bulk-000" in _names(page)
    statuses = set(page.locator("#experiment-table [data-status]").all_inner_texts())
    assert statuses == {"cancelled"}
    assert page.evaluate("location.hash") == "#/?status=cancelled&page=2"

    page.reload()  # the hash is a link to this page of this filter
    page.wait_for_selector(f"#page-info:text('page 2 of 2 · 201–{cancelled} of {cancelled}')")
    assert page.input_value("#status-filter") == "cancelled"
    page.click("#page-prev")
    page.wait_for_selector(f"#page-info:text('page 1 of 2 · 1–200 of {cancelled}')")
    assert page.evaluate("location.hash") == "#/?status=cancelled"


def _differing(page: Any) -> list[str]:
    fields: list[str] = page.eval_on_selector_all(
        "#compare-table tbody tr[data-field]", "rows => rows.map(r => r.dataset.field)"
    )
    return fields


def _cells(page: Any, field: str) -> list[str]:
    cells: list[str] = page.locator(f'#compare-table tr[data-field="{field}"] td').all_inner_texts()
    return cells[1:]


def test_compare_shows_exactly_the_spec_fields_two_experiments_differ_in(
    page: Any, live_server: LiveServer, screenshots: Path
):
    first = live_server.submit("pop-6", seed=1)
    second = live_server.submit("pop-10", seed=7, ga={"population_size": 10})
    third = live_server.submit(
        "no-scouting", seed=3, organiser={"behaviours": ["B1.1", "B2.1", "B3.1"]}
    )
    for experiment_id in (first, second, third):
        live_server.wait_status(experiment_id, {"completed"})

    page.goto("/")  # tick two in the list and press Compare specs
    page.wait_for_selector(f'#experiment-table tr[data-id="{first}"]')
    page.check(f'#experiment-table tr[data-id="{first}"] input[type=checkbox]')
    page.check(f'#experiment-table tr[data-id="{second}"] input[type=checkbox]')
    assert page.inner_text("#compare") == "Compare specs (2)"
    page.click("#compare")
    page.wait_for_selector("#compare-table")

    assert _differing(page) == ["ga.population_size", "seed"]
    assert _cells(page, "seed") == ["1", "7"]
    assert _cells(page, "ga.population_size") == ["6", "10"]
    headings = page.locator("#compare-table thead th[data-id] a").all_inner_texts()
    assert headings == ["pop-6", "pop-10"]
    best = page.locator("#compare-table tfoot tr:first-child td").all_inner_texts()
    assert len(best) == 2 and all(float(value) > 0 for value in best)
    # the equal fields are folded away, one click from view
    assert not page.is_visible('#compare-same tr[data-field="ga.generations"]')
    assert "fields are equal in all 2" in page.inner_text("#compare-same summary")

    # best fitness against a chosen field: one point per experiment, and the choice is linkable
    options = page.locator("#compare-axis option").all_inner_texts()
    assert options == ["ga.population_size (numeric)", "seed (numeric)"]
    assert page.input_value("#compare-axis") == "ga.population_size"  # the first numeric one
    page.select_option("#compare-axis", "seed")
    assert page.get_attribute("#compare-plot svg", "data-points") == "2"
    assert page.locator("#compare-plot svg .axis-label").first.text_content() == "seed"
    link = page.evaluate("location.hash")
    assert link == f"#/compare?ids={first},{second}&x=seed"

    # a third experiment ticked in the view's own picker adds its differing field
    page.click("text=Choose experiments")
    page.check(f'#compare-picker input[data-id="{third}"]')
    page.wait_for_selector('#compare-table tr[data-field="organiser.behaviours"]')
    assert _differing(page) == ["ga.population_size", "organiser.behaviours", "seed"]
    assert _cells(page, "organiser.behaviours") == [
        "B1.1, B2.1, B3.1, B4.1",
        "B1.1, B2.1, B3.1, B4.1",
        "B1.1, B2.1, B3.1",
    ]
    page.select_option("#compare-axis", "organiser.behaviours")  # categorical: a strip plot
    assert page.get_attribute("#compare-plot svg", "data-points") == "3"
    assert "strip plot" in page.inner_text("#compare-plot-note")
    page.click("text=Choose experiments")
    page.screenshot(path=str(screenshots / "dashboard-compare.png"), full_page=True)

    page.goto("/")  # the link opens the same comparison
    page.goto(f"/{link}")
    page.wait_for_selector("#compare-table")
    assert _differing(page) == ["ga.population_size", "seed"]
    assert page.input_value("#compare-axis") == "seed"


def test_study_draws_one_panel_per_run_on_a_shared_scale(
    page: Any, live_server: LiveServer, screenshots: Path
):
    runs = {
        "study-all": live_server.submit("study-all"),
        "study-no-scout": live_server.submit(
            "study-no-scout", organiser={"behaviours": ["B1.1", "B2.1", "B3.1"]}
        ),
        "study-short": live_server.submit("study-short", ga={"generations": 12}),
    }
    for experiment_id in runs.values():
        live_server.wait_status(experiment_id, {"completed"})

    page.goto(f"/#/study?ids={','.join(runs.values())}")
    page.wait_for_selector("#study-grid .multiple >> nth=2")
    panels = page.locator("#study-grid .multiple")
    assert panels.count() == 3
    assert page.locator("#study-grid .multiple-title").all_inner_texts() == list(runs)
    for name, experiment_id in runs.items():
        panel = page.locator(f'#study-grid .multiple[data-id="{experiment_id}"]')
        assert panel.locator("svg.chart").count() == 1
        assert name in panel.inner_text()
        expected = 12 if name == "study-short" else 30
        assert panel.locator("svg").get_attribute("data-points") == str(expected)
    # the same y ticks in every panel: one scale to compare them by eye
    ticks = [
        panels.nth(k).locator("svg .grid text[text-anchor=end]").all_inner_texts() for k in range(3)
    ]
    assert ticks[0] == ticks[1] == ticks[2] and len(ticks[0]) >= 2
    assert not page.is_visible("#study-overlay svg")  # the all-in-one chart is folded away
    assert page.get_attribute("#study-compare", "href") == (
        f"#/compare?ids={','.join(runs.values())}"
    )
    page.screenshot(path=str(screenshots / "dashboard-study.png"), full_page=True)


SPEC = "name: estimated\nga: {population_size: 10, generations: 20}\n"
SPEC += "evaluation: {copies: 2, steps: 300}\n"


def test_submit_form_shows_the_estimated_compute_as_the_spec_is_edited(page: Any):
    page.goto("/#/submit")
    estimate = page.locator("#spec-estimate")
    page.wait_for_selector("#spec-estimate .estimate-steps")  # the example, before any edit
    assert "900,000 robot-steps" in estimate.inner_text()  # 20 x 30 x 3 x 500

    page.fill("#spec-text", SPEC)
    page.wait_for_selector("#spec-estimate .estimate-steps:text-is('120,000')")
    text = estimate.inner_text()
    assert "120,000 robot-steps" in text and "10 × 20 × 2 × 300" in text

    page.fill("#spec-text", SPEC.replace("generations: 20", "generations: 1000000000"))
    page.wait_for_selector("#spec-estimate:has-text('No estimate')")
    assert "ga.generations" in estimate.inner_text()


def test_submit_estimate_falls_back_to_robot_steps_without_core_hours(page: Any):
    """An older server answers validate without cpu_core_hours: the robot-steps alone."""

    def without_hours(route: Any) -> None:
        response = route.fetch()
        body = response.json()
        body.pop("cpu_core_hours", None)
        body.pop("robot_steps_per_core_s", None)
        route.fulfill(response=response, body=json.dumps(body))

    page.route(re.compile(r".*/experiments/validate$"), without_hours)
    page.goto("/#/submit")
    page.fill("#spec-text", SPEC)
    page.wait_for_selector("#spec-estimate .estimate-steps:text-is('120,000')")
    assert "core-hours" not in page.inner_text("#spec-estimate")
    assert page.locator("#spec-estimate .estimate-hours").count() == 0


def test_spec_differences_cover_absent_fields_lists_and_nested_objects(page: Any):
    """specdiff.js on its own, in the browser: what the compare table's rows are made from."""
    page.goto("/")
    found = page.evaluate(
        """async () => {
            const { differences, formatValue } = await import("/dashboard/specdiff.js");
            const a = { name: "a", seed: 1, organiser: { behaviours: ["B1.1", "B2.1"] },
                        ga: { mutation_rate: null }, arena: null };
            const b = { name: "b", seed: 1, organiser: { behaviours: ["B1.1"] },
                        ga: { mutation_rate: 0.1 },
                        arena: { obstacles: [{ x: 1 }, { x: 2 }] } };
            const { differing, same } = differences([a, b]);
            return {
                differing: differing.map(
                    (row) => [row.field, row.kind, row.values.map(formatValue)]),
                same: same.map((row) => row.field),
            };
        }"""
    )
    assert found["differing"] == [
        ["arena", "categorical", ["null", "(absent)"]],
        ["arena.obstacles[0].x", "categorical", ["(absent)", "1"]],
        ["arena.obstacles[1].x", "categorical", ["(absent)", "2"]],
        ["ga.mutation_rate", "categorical", ["null", "0.1"]],
        ["organiser.behaviours", "categorical", ["B1.1, B2.1", "B1.1"]],
    ]
    assert found["same"] == ["seed"]  # and the name is not compared at all


@pytest.mark.parametrize(
    "spec",
    [
        "name: default-sized\n",  # the defaults: minutes on one core
        "name: big\nga: {population_size: 2000, generations: 20000}\n"
        "evaluation: {copies: 5, steps: 5000}\n",  # the largest the server takes: days
    ],
)
def test_submit_estimate_shows_the_cpu_core_hours_in_the_clis_words(
    page: Any, live_server: LiveServer, spec: str
):
    checked = live_server.client.post(
        "/experiments/validate", content=spec, headers={"Content-Type": "application/yaml"}
    ).json()
    page.goto("/#/submit")
    page.fill("#spec-text", spec)
    steps = f"{checked['robot_steps']:,}"
    page.wait_for_selector(f"#spec-estimate .estimate-steps:text-is('{steps}')")
    hours, rate = checked["cpu_core_hours"], checked["robot_steps_per_core_s"]
    expected = (
        f"{about(spell_core_hours(hours))} CPU core-hours ({spell_duration(hours)} on one core "
        f"at {rate / 1e6:.3g}M robot-steps/s)"
    )
    assert expected in page.inner_text("#spec-estimate")
    page.click("#validate")  # the Validate answer says the same
    page.wait_for_selector("#spec-result .ok-box")
    assert expected in page.inner_text("#spec-result")


@pytest.mark.parametrize("view", ["compare", "study"])
def test_a_failed_listing_shows_its_error_in_the_picker(page: Any, view: str) -> None:
    # The picker's error box was replaced by the (empty) list at once: a listing that failed
    # read as "No experiments match."
    def unavailable(route: Any) -> None:
        body = {
            "code": "service_unavailable",
            "detail": [{"field": "database", "message": "the database is down", "fix": "retry"}],
        }
        route.fulfill(status=503, content_type="application/json", body=json.dumps(body))

    page.route(re.compile(r".*/experiments\?limit=200$"), unavailable)
    page.goto(f"/#/{view}")
    box = page.wait_for_selector(f"#{view}-picker .error-box")
    assert "Could not list the experiments" in box.inner_text()
    assert "the database is down" in box.inner_text()
    assert "No experiments match" not in page.inner_text(f"#{view}-picker")
