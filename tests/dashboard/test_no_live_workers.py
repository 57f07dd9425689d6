"""The dashboard's experiment page says "no live workers" while an experiment waits for an RQ
worker that is not there, and stops saying it once the experiment ends."""

from __future__ import annotations

from typing import Any

import httpx

from tests.server.cli.test_no_live_workers import AUTH, server_without_workers  # noqa: F401


def test_the_experiment_page_says_no_live_workers_while_it_waits(
    server_without_workers: tuple[str, str, str],  # noqa: F811 (the imported fixture)
    page: Any,
) -> None:
    url, experiment_id, queue = server_without_workers
    page.goto(f"{url}/#/experiments/{experiment_id}")
    note = page.wait_for_selector("#workers-note .error-box")
    text = note.inner_text()
    assert "Waiting for workers" in text
    assert (
        "No live workers: nothing evaluates this experiment until a worker serves the server's "
        f'queue "{queue}".'
    ) in text
    assert "umevo worker" in text
    httpx.post(f"{url}/experiments/{experiment_id}/cancel", headers=AUTH)
    page.wait_for_selector("#workers-note:empty", state="attached")
