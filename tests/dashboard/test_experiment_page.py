"""The experiment page as a person reads it, in Chromium against a live server: a paused
experiment says paused (no generation 'evaluating'), the time running leaves the pause out,
no panel is drawn empty, the utility polynomials show their dominant terms (the same as
`umevo results`) with each whole one a click away, and the Extend button gives a finished
experiment more generations (asking first when the server wants it confirmed)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from core.spec import ExperimentSpec
from server.cli.summary import dominant_term_lines
from tests.dashboard.conftest import AUTH, TINY, LiveServer, save_token

#: Slow enough to pause part way: a few tenths of a second per generation.
SLOW = {"ga": {"population_size": 20, "generations": 2000}, "evaluation": {"steps": 1500}}


def _completed(live_server: LiveServer, name: str) -> str:
    experiment_id = live_server.submit(name)
    live_server.wait_status(experiment_id, {"completed"})
    return experiment_id


def _open(page: Any, experiment_id: str) -> None:
    page.goto(f"/#/experiments/{experiment_id}")
    page.wait_for_selector("#utilities .utility")
    page.wait_for_selector("#generation-table")


def test_a_paused_experiment_says_paused_and_no_generation_is_shown_evaluating(
    page: Any, live_server: LiveServer, screenshots: Path
) -> None:
    experiment_id = live_server.submit("paused-page", **SLOW)
    try:
        live_server.wait_status(experiment_id, {"running"})
        deadline = time.monotonic() + 120
        while (
            live_server.client.get(f"/experiments/{experiment_id}").json()["current_generation"] < 2
        ):
            assert time.monotonic() < deadline, "it never reached generation 2"
            time.sleep(0.05)
        paused = live_server.client.post(f"/experiments/{experiment_id}/pause", headers=AUTH)
        assert paused.status_code == 200, paused.text
        _open(page, experiment_id)
        page.wait_for_selector('.page-head [data-status="paused"]')
        stored = live_server.client.get(f"/experiments/{experiment_id}").json()
        label = page.inner_text("#stats .progress-label")
        assert label == f"{stored['current_generation']} / 2000 generations, paused"
        # The generation it stopped in says paused: no evaluation count, nothing evaluating.
        open_row = page.locator("#generation-table tbody tr").first
        assert open_row.get_attribute("data-generation") == str(stored["current_generation"])
        cells = open_row.locator("td").all_inner_texts()
        assert cells[6:8] == ["–", "paused"]
        assert "evaluating" not in page.inner_text("body")
        # The time running leaves the pause out, and says so.
        running = page.locator(".card", has_text="time running")
        assert "paused time not counted" in running.inner_text()
        page.screenshot(path=str(screenshots / "paused.png"), full_page=True)
    finally:
        live_server.client.post(f"/experiments/{experiment_id}/cancel", headers=AUTH)


def test_a_completed_experiments_page_draws_no_empty_panel(
    page: Any, live_server: LiveServer, screenshots: Path
) -> None:
    experiment_id = _completed(live_server, "no-empty-panel")
    _open(page, experiment_id)
    page.wait_for_selector("#best-fitness")
    panels = page.locator("section.panel:visible, .card:visible")
    texts = panels.all_inner_texts()
    assert texts and all(text.strip() for text in texts), texts
    assert not page.is_visible("#individuals-panel")  # drawn once a generation is chosen
    page.click('#generation-table tr[data-generation="3"]')
    page.wait_for_selector("#individual-table")
    assert "Generation 3: individuals 0–5 of 6" in page.inner_text("#individuals-panel")
    page.screenshot(path=str(screenshots / "completed.png"), full_page=True)


def test_the_best_utilities_show_the_dominant_terms_umevo_results_prints_and_each_whole_on_demand(
    page: Any, live_server: LiveServer
) -> None:
    experiment_id = _completed(live_server, "dominant-terms")
    best = live_server.client.get(f"/experiments/{experiment_id}/best").json()
    _open(page, experiment_id)
    # The lines `umevo run` / `umevo results` print for this organiser (one function).
    printed = dominant_term_lines(ExperimentSpec.model_validate(TINY), np.array(best["chromosome"]))
    for code, whole in best["utilities"].items():
        box = page.locator(f'#utilities .utility[data-behaviour="{code}"]')
        if code not in best["dominant_utilities"]:  # the zero utility: nothing to shorten
            assert box.locator("pre.poly").inner_text() == whole
            continue
        shown = box.locator("pre.dominant").inner_text()
        assert shown == best["dominant_utilities"][code]
        assert f"  {shown}" in printed
        assert len(shown) < len(whole) / 4
        full = box.locator("pre.whole")
        assert not full.is_visible()
        box.locator("details.poly-full summary").click()
        assert full.is_visible() and full.inner_text() == whole
        assert (
            box.locator("summary").inner_text()
            == f"all {whole.count(' + ') + whole.count(' - ') + 1} terms"
        )


@pytest.mark.parametrize("confirm", [False, True])
def test_the_extend_button_asks_for_the_generations_and_the_run_goes_on(
    page: Any, live_server: LiveServer, screenshots: Path, confirm: bool
) -> None:
    experiment_id = _completed(live_server, f"extended-{confirm}")
    threshold = live_server.settings.confirm_core_hours
    if confirm:
        live_server.settings.confirm_core_hours = 0.0  # every extension needs confirming
    asked: list[tuple[str, str]] = []

    def reply(dialog: Any) -> None:
        asked.append((dialog.type, dialog.message))
        dialog.accept("45") if dialog.type == "prompt" else dialog.accept()

    try:
        _open(page, experiment_id)
        assert page.is_disabled("#extend")  # read-only without the token
        save_token(page)
        page.wait_for_selector("#extend:enabled")
        page.on("dialog", reply)
        page.click("#extend")
        page.wait_for_selector('#stats .progress-label:text-matches("/ 45 generations")')
        finished = live_server.wait_status(experiment_id, {"completed"})
    finally:
        live_server.settings.confirm_core_hours = threshold
    assert (finished["generations"], finished["current_generation"]) == (45, 45)
    page.wait_for_selector('#stats .progress-label:text-is("45 / 45 generations")')
    kinds = [kind for kind, _ in asked]
    assert kinds == (["prompt", "confirm"] if confirm else ["prompt"])
    assert "to how many generations in all? It asks for 30 now" in asked[0][1]
    if confirm:
        assert "UMEVO_CONFIRM_CORE_HOURS=0, so it needs confirming" in asked[1][1]
        assert asked[1][1].endswith("Extend it anyway?")
    page.screenshot(path=str(screenshots / "extended.png"), full_page=True)


def test_an_extension_that_is_not_a_number_above_the_total_is_refused_naming_the_field(
    page: Any, live_server: LiveServer
) -> None:
    experiment_id = _completed(live_server, "not-extended")
    _open(page, experiment_id)
    save_token(page)
    page.wait_for_selector("#extend:enabled")
    page.on("dialog", lambda dialog: dialog.accept("12"))
    page.click("#extend")
    error = page.locator("#notice .error-box")
    error.wait_for()
    assert '"12" is not a whole number above 30' in error.inner_text()
    assert error.locator('[data-field="generations"]').count() == 1
    assert live_server.client.get(f"/experiments/{experiment_id}").json()["generations"] == 30
