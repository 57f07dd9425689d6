"""The dashboard in a real browser against a real server running real (tiny) experiments."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from core.render.colours import BEHAVIOUR_COLOURS
from tests.dashboard.conftest import AUTH, LiveServer, save_token


def _rgb(hex_colour: str) -> str:
    """'#1f77b4' as a browser reports a style colour: 'rgb(31, 119, 180)'."""
    r, g, b = (int(hex_colour[k : k + 2], 16) for k in (1, 3, 5))
    return f"rgb({r}, {g}, {b})"


def _points(page: Any) -> int:
    value = page.get_attribute("#fitness-chart svg", "data-points")
    return int(value or 0)


def test_list_shows_an_experiment_with_its_status_and_best_fitness(
    page: Any, live_server: LiveServer, screenshots: Path
):
    experiment_id = live_server.submit("listed")
    live_server.wait_status(experiment_id, {"completed"})

    page.goto("/")
    row = page.locator(f'#experiment-table tr[data-id="{experiment_id}"]')
    row.wait_for()
    assert row.locator("a.exp-link").inner_text() == "listed"
    assert row.locator("[data-status]").inner_text() == "completed"
    assert row.locator(".progress-label").inner_text() == "30 / 30"
    assert float(row.locator("td.num").inner_text()) > 0
    page.wait_for_selector("#workers-card")
    assert "busy" in page.inner_text("#workers-card")
    page.screenshot(path=str(screenshots / "list.png"), full_page=True)

    row.locator("a.exp-link").click()
    page.wait_for_url(f"**/#/experiments/{experiment_id}")
    page.wait_for_selector("#utilities .utility")


def test_running_experiment_curve_grows_and_cancel_stops_it(
    page: Any, live_server: LiveServer, screenshots: Path
):
    experiment_id = live_server.submit(
        "growing",
        ga={"population_size": 12, "generations": 2000},
        evaluation={"steps": 300, "copies": 2, "battery_life_s": 2.0},
    )
    try:
        _watch_and_cancel(page, live_server, screenshots, experiment_id)
    finally:  # never leave it running for the other tests
        live_server.client.post(f"/experiments/{experiment_id}/cancel", headers=AUTH)


def _watch_and_cancel(page: Any, live_server: LiveServer, screenshots: Path, experiment_id: str):
    live_server.wait_status(experiment_id, {"running"})

    page.goto("/")
    save_token(page)
    page.goto(f"/#/experiments/{experiment_id}")
    page.wait_for_function(
        "() => Number(document.querySelector('#fitness-chart svg')?.dataset.points) > 0"
    )
    first = _points(page)
    page.wait_for_function(
        f"() => Number(document.querySelector('#fitness-chart svg').dataset.points) >= {first + 3}",
        timeout=20_000,
    )
    assert _points(page) > first
    assert page.locator("#generation-table tbody tr").count() >= first + 3
    page.wait_for_selector("#utilities .utility pre")
    page.wait_for_function(  # a few more generations for the picture
        "() => Number(document.querySelector('#fitness-chart svg').dataset.points) >= 25",
        timeout=20_000,
    )
    page.screenshot(path=str(screenshots / "experiment.png"), full_page=False)

    assert page.is_enabled("#pause") and page.is_disabled("#resume")
    page.click("#pause")
    page.wait_for_selector('.page-head [data-status="paused"]')
    assert page.is_enabled("#resume") and page.is_disabled("#pause")
    page.click("#resume")
    page.wait_for_selector('.page-head [data-status="running"]')
    page.click("#cancel")
    page.wait_for_selector('.page-head [data-status="cancelled"]')
    assert page.is_disabled("#cancel") and page.is_disabled("#pause")
    assert live_server.client.get(f"/experiments/{experiment_id}").json()["status"] == "cancelled"


def test_replay_plays_and_scrubs(page: Any, live_server: LiveServer, screenshots: Path):
    experiment_id = live_server.submit("replayed", ga={"generations": 8})
    live_server.wait_status(experiment_id, {"completed"})

    page.goto(f"/#/replay/{experiment_id}")
    page.wait_for_selector("#scrub")
    assert page.input_value("#scrub") == "0"
    assert page.get_attribute("#frame-counter", "data-frame") == "0"
    page.click("#play")
    page.wait_for_function("() => Number(document.querySelector('#scrub').value) > 20")
    assert int(page.get_attribute("#frame-counter", "data-frame") or 0) > 0
    # the arena is drawn (not a blank canvas) and the side panel follows the frame
    painted = page.evaluate(
        """() => {
            const c = document.querySelector('#arena-canvas');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let dark = 0;
            for (let i = 0; i < d.length; i += 4) if (d[i] < 100 && d[i + 1] < 100) dark++;
            return dark;
        }"""
    )
    assert painted > 1000
    assert page.inner_text("#active-behaviour").strip()
    # each abstract variable x[B] wears behaviour B's colour, as in the PNG timeline
    swatches = page.evaluate(
        "() => [...document.querySelectorAll('#abstract-values .swatch')]"
        ".map((s) => s.style.background)"
    )
    assert swatches == [_rgb(BEHAVIOUR_COLOURS[code]) for code in ("B1.1", "B2.1", "B4.1")]
    page.click("#play")  # pause
    page.fill("#scrub", "10")
    page.wait_for_function("() => document.querySelector('#frame-counter').dataset.frame === '10'")
    page.click('tr[data-copy="1"]')
    page.wait_for_selector('tr[data-copy="1"].chosen')
    page.fill("#scrub", "150")  # the end: full trails and any termination marks
    page.wait_for_function("() => document.querySelector('#frame-counter').dataset.frame === '150'")
    assert page.inner_text("#play") == "Replay"
    page.screenshot(path=str(screenshots / "replay.png"), full_page=True)


def test_bad_spec_shows_the_field_error_on_its_line_read_only(page: Any, screenshots: Path):
    page.goto("/#/submit")
    page.wait_for_selector("#spec-text")
    assert page.is_disabled("#submit")  # no token: read-only
    page.fill(
        "#spec-text", "name: too-long\nga:\n  population_size: 10\n  generations: 1000000000\n"
    )
    page.click("#validate")
    error = page.locator('#spec-errors li[data-field="ga.generations"]')
    error.wait_for()
    assert "ga.generations=1000000000 exceeds the limit" in error.inner_text()
    assert "line 4" in error.inner_text()
    assert page.get_attribute(".gutter .line.err", "data-line") == "4"
    page.screenshot(path=str(screenshots / "submit-error.png"), full_page=True)

    page.fill("#spec-text", "name: [unclosed\n")
    page.click("#validate")
    page.wait_for_selector("#spec-errors li")
    assert "not valid YAML or JSON" in page.inner_text("#spec-errors")


def test_good_spec_is_submitted_and_listed(page: Any, live_server: LiveServer):
    page.goto("/#/submit")
    save_token(page)
    page.wait_for_selector("#submit:enabled")
    name = f"from-the-browser-{int(time.time())}"
    page.fill(
        "#spec-text",
        f"name: {name}\nseed: 4\nga: {{population_size: 6, generations: 5}}\n"
        "evaluation: {steps: 100, copies: 2}\n",
    )
    page.click("#submit")
    page.wait_for_url("**/#/experiments/exp-*")
    page.goto("/")
    page.wait_for_selector(f'#experiment-table a.exp-link:text-is("{name}")')


def test_study_compares_experiments_and_workers_page_lists_the_pool(
    page: Any, live_server: LiveServer, screenshots: Path
):
    ids = [
        live_server.submit("study-all"),
        live_server.submit("study-no-scout", organiser={"behaviours": ["B1.1", "B2.1", "B3.1"]}),
    ]
    for experiment_id in ids:
        live_server.wait_status(experiment_id, {"completed"})
    page.goto(f"/#/study?ids={','.join(ids)}")
    page.wait_for_selector("#study-grid .multiple >> nth=1")
    assert page.locator("#study-summary tbody tr").count() == 2
    assert "B1.1 B2.1 B3.1" in page.inner_text("#study-summary")
    page.wait_for_selector("#study-summary .share-bar")
    for experiment_id in ids:
        points = page.get_attribute(
            f'#study-grid .multiple[data-id="{experiment_id}"] svg', "data-points"
        )
        assert int(points or 0) == 30
    page.screenshot(path=str(screenshots / "study.png"), full_page=True)

    page.goto("/#/workers")
    page.wait_for_selector("#local-workers")
    assert "1 local evaluation process " in page.inner_text("#local-workers")

    # A worker the coordinator quarantined (only it writes these): listed with its reason.
    reason = "verification failed: individual 3: the result claims fitness=75.0"
    live_server.storage.quarantine_worker(ids[0], "mallory:1", 2, 1, reason)
    page.wait_for_selector('#quarantined-table tr[data-worker="mallory:1"]')
    row = page.inner_text('#quarantined-table tr[data-worker="mallory:1"]')
    assert ids[0] in row and "2 / 1" in row and "fitness=75.0" in row
    page.wait_for_function(
        "() => document.querySelector('#quarantine-card .card-value')?.textContent === '1'"
    )
    page.screenshot(path=str(screenshots / "workers.png"), full_page=True)


@pytest.mark.parametrize("answer", ["accept", "dismiss"])
def test_a_costly_spec_is_submitted_only_once_the_user_confirms_the_servers_question(
    page: Any, live_server: LiveServer, answer: str
):
    before = live_server.client.get("/experiments").json()["total"]
    threshold = live_server.settings.confirm_core_hours
    live_server.settings.confirm_core_hours = 0.0  # every spec needs confirming
    asked: list[str] = []

    def reply(dialog: Any) -> None:
        asked.append(dialog.message)
        dialog.accept() if answer == "accept" else dialog.dismiss()

    try:
        page.goto("/#/submit")
        save_token(page)
        page.wait_for_selector("#submit:enabled")
        page.fill(
            "#spec-text",
            f"name: confirmed-{answer}\nga: {{population_size: 6, generations: 5}}\n"
            "evaluation: {steps: 100, copies: 2}\n",
        )
        page.on("dialog", reply)
        page.click("#submit")
        if answer == "accept":
            page.wait_for_url("**/#/experiments/exp-*")
        else:
            page.wait_for_selector('#spec-status:text-is("not submitted")')
    finally:
        live_server.settings.confirm_core_hours = threshold
    (question,) = asked
    assert "more than UMEVO_CONFIRM_CORE_HOURS=0, so it needs confirming" in question
    assert question.endswith("Start it anyway?")
    stored = live_server.client.get("/experiments").json()["total"] - before
    assert stored == (1 if answer == "accept" else 0)


def test_the_experiment_page_splits_its_rejected_results_by_reason_and_worker_names(
    page: Any, live_server: LiveServer
):
    experiment_id = live_server.submit("refused-results")
    live_server.wait_status(experiment_id, {"completed"})
    storage = live_server.storage
    storage.record_rejected(experiment_id, 0, 0, "verification failed: x", worker="m1")
    storage.record_rejected(experiment_id, 0, 0, "quarantined worker 'm1'", worker="m1")
    storage.record_rejected(experiment_id, 0, 0, "quarantined worker 'm2'", worker="m2")
    page.goto(f"/#/experiments/{experiment_id}")
    card = page.locator(".card", has_text="rejected results")
    card.wait_for()
    assert card.locator(".card-value").inner_text() == "3"
    assert card.locator(".card-note").inner_text() == (
        "verification 1, quarantined 2, from 2 worker names"
    )


def test_the_experiment_page_says_which_search_evolves_it(page: Any, live_server: LiveServer):
    cma = live_server.submit("searched-by-cma", search={"algorithm": "cma-es"})
    ga = live_server.submit("searched-by-ga")
    live_server.wait_status(cma, {"completed"})
    page.goto(f"/#/experiments/{cma}")
    card = page.locator(".card", has_text="search")
    card.wait_for()
    assert card.locator(".card-value").inner_text() == "CMA-ES"
    assert "sep-CMA above" in card.locator(".card-note").inner_text()
    page.goto(f"/#/experiments/{ga}")
    page.locator(".card-value", has_text="GA").wait_for()
    assert "the paper's GA" in page.locator(".card", has_text="search").inner_text()


def test_experiment_page_says_a_rollback_happened_from_which_generation_and_why(
    page: Any, live_server: LiveServer, screenshots: Path
):
    experiment_id = live_server.submit("rolled", ga={"population_size": 4, "generations": 3})
    live_server.wait_status(experiment_id, {"completed"})
    live_server.storage.roll_back(
        experiment_id, 1, {}, None, "mallory", "worker identity 'mallory' was caught (a lie)"
    )

    page.goto(f"/#/experiments/{experiment_id}")
    box = page.locator('.rollback-box[data-epoch="1"]')
    box.wait_for()
    text = box.inner_text()
    assert "Rolled back to generation 1 (from 3)" in text
    assert "worker identity 'mallory' was caught (a lie)" in text
    page.screenshot(path=str(screenshots / "rollback.png"), full_page=True)


def test_experiment_page_says_a_completed_run_was_reopened_by_its_rollback(
    page: Any, live_server: LiveServer
):
    experiment_id = live_server.submit("reopened", ga={"population_size": 4, "generations": 3})
    live_server.wait_status(experiment_id, {"completed"})
    live_server.storage.roll_back(
        experiment_id, 1, {}, None, "mallory", "caught after it completed", reopen=True
    )

    page.goto(f"/#/experiments/{experiment_id}")
    box = page.locator('.rollback-box[data-epoch="1"]')
    box.wait_for()
    assert box.get_attribute("data-reopened") == "true"
    assert "The completed run was reopened: Rolled back to generation 1 (from 3)" in (
        box.inner_text()
    )
