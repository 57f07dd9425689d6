"""A sweep's grouped view, and tags, notes, archiving and deletion on the experiment page, in a
real browser against a real server."""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

from tests.dashboard.conftest import AUTH, TINY, LiveServer, save_token

#: 2 x 2 configurations x 3 seeds of the dashboard's tiny spec, shortened further.
SWEEP: dict[str, Any] = {
    **TINY,
    "name": "grid",
    "ga": {**TINY["ga"], "generations": 12, "mutation": "gaussian"},
    "sweep": {
        "grid": {"ga.mutation_sigma": [0.05, 0.3], "organiser.degree": [1, 2]},
        "seeds": [1, 2, 3],
    },
}
LABELS = [
    "ga.mutation_sigma=0.05, organiser.degree=1",
    "ga.mutation_sigma=0.05, organiser.degree=2",
    "ga.mutation_sigma=0.3, organiser.degree=1",
    "ga.mutation_sigma=0.3, organiser.degree=2",
]


def test_sweep_view_draws_one_chart_per_configuration_with_the_band_across_seeds(
    page: Any, live_server: LiveServer, screenshots: Path
):
    response = live_server.client.post("/sweeps", json=SWEEP, headers=AUTH)
    assert response.status_code == 201, response.text
    sweep = response.json()
    for member in sweep["members"]:
        live_server.wait_status(member["experiment"]["id"], {"completed"}, timeout_s=180)
    done = live_server.client.get(f"/sweeps/{sweep['id']}").json()

    page.goto("/#/sweeps")  # the list of sweeps, then the sweep
    page.click(f'#sweep-table tr[data-id="{sweep["id"]}"] a.sweep-link')
    page.wait_for_selector("#sweep-grid .multiple >> nth=3")
    assert "4 configurations × 3 seeds (1, 2, 3) = 12 experiments" in page.inner_text(
        "#sweep-facts"
    )
    panels = page.locator("#sweep-grid .multiple")
    assert panels.count() == 4
    assert page.locator("#sweep-grid .multiple-title").all_inner_texts() == LABELS
    for k in range(4):
        panel = panels.nth(k)
        assert "shaded: min–max over 3 seeds · line: median" in panel.inner_text()
        assert panel.locator("svg").get_attribute("data-bands") == "1"
        assert panel.locator("svg").get_attribute("data-points") == "12"  # the median line
        assert "3/3 done" in panel.inner_text()
    # one y axis for all: the same ticks in every panel
    ticks = [
        panels.nth(k).locator("svg .grid text[text-anchor=end]").all_inner_texts() for k in range(4)
    ]
    assert ticks[0] == ticks[1] == ticks[2] == ticks[3] and len(ticks[0]) >= 2

    # the table by configuration: the median of its seeds' final best, as the API has them
    for configuration in done["configurations"]:
        finals = [
            m["experiment"]["best_fitness"]
            for m in done["members"]
            if m["configuration_index"] == configuration["index"]
        ]
        row = page.locator(
            f'#sweep-configuration-table tr[data-configuration="{configuration["index"]}"] td'
        ).all_inner_texts()
        assert row[2] == "3"  # seeds
        assert row[3] == f"{statistics.median(finals):.3f}"
        assert row[4] == f"{min(finals):.3f}" and row[5] == f"{max(finals):.3f}"
    assert page.locator("#sweep-member-table tbody tr").count() == 12

    page.screenshot(path=str(screenshots / "dashboard-sweep.png"), full_page=True)

    # into the compare view across all 12: the swept fields (and the seed) are what differ
    page.click("#sweep-compare")
    page.wait_for_selector("#compare-table")
    fields = page.eval_on_selector_all(
        "#compare-table tbody tr[data-field]", "rows => rows.map(r => r.dataset.field)"
    )
    assert fields == ["ga.mutation_sigma", "organiser.degree", "seed"]
    assert page.input_value("#compare-axis") == "ga.mutation_sigma"
    assert page.get_attribute("#compare-plot svg", "data-points") == "12"


def test_the_experiment_page_tags_notes_archives_and_deletes(page: Any, live_server: LiveServer):
    experiment_id = live_server.submit("labelled", ga={"generations": 4})
    live_server.wait_status(experiment_id, {"completed"})
    page.goto(f"/#/experiments/{experiment_id}")
    save_token(page)
    page.wait_for_selector("#labels")

    page.fill("#tag-input", "baseline")
    page.click("#tag-add")
    page.wait_for_selector('#tags .tag[data-tag="baseline"]')
    page.fill("#tag-input", "bad tag")
    page.click("#tag-add")
    page.wait_for_selector("#labels-notice .error-box")
    assert "'bad tag' is not a tag" in page.inner_text("#labels-notice")
    page.fill("#note-input", "the first try; sigma too small")
    with page.expect_response(lambda r: r.request.method == "PATCH"):
        page.click("#note-save")
    page.reload()
    page.wait_for_selector('#tags .tag[data-tag="baseline"]')
    assert page.input_value("#note-input") == "the first try; sigma too small"

    page.goto("/")  # the tag in the list filters by it
    row = f'#experiment-table tr[data-id="{experiment_id}"]'
    page.click(f"{row} button.tag:text('baseline')")
    page.wait_for_selector("#tag-filter .tag:text('tag: baseline ×')")
    # The filter's button is drawn before the filtered list arrives: wait for the list itself.
    page.wait_for_function(
        "() => document.querySelectorAll('#experiment-table a.exp-link').length === 1"
    )
    assert page.locator("#experiment-table a.exp-link").all_inner_texts() == ["labelled"]
    assert page.evaluate("location.hash") == "#/?tag=baseline"

    page.goto(f"/#/experiments/{experiment_id}")  # archived: hidden from the list by default
    page.click("#archive")
    page.wait_for_selector("#archive:text('Unarchive')")
    assert "Archived" in page.inner_text("#archived-state")
    page.goto("/")
    page.wait_for_selector("#experiments > *")  # the table, or the note that none is listed
    assert page.locator(row).count() == 0
    page.select_option("#archived-filter", "true")
    page.wait_for_selector(f"{row} .archived-mark")

    page.goto(f"/#/experiments/{experiment_id}")  # deleted, after the browser's confirmation
    page.wait_for_selector("#delete:not([disabled])")
    dialogs: list[str] = []

    def accept(dialog: Any) -> None:
        dialogs.append(dialog.message)
        dialog.accept()

    page.on("dialog", accept)
    page.click("#delete")
    page.wait_for_selector("#experiments")  # back on the list
    assert page.evaluate("location.hash") == "#/"
    assert dialogs and "cannot be undone" in dialogs[0]
    assert live_server.client.get(f"/experiments/{experiment_id}").status_code == 404
