"""The experiment page's fitness chart in a real browser: the quantile bands the API serves,
zoom and pan along the generations, and the SVG / PNG / CSV exports."""

from __future__ import annotations

import csv
import io
import struct
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from tests.dashboard.conftest import AUTH, LiveServer

SVG = "#fitness-chart svg"
SVG_NS = "{http://www.w3.org/2000/svg}"


@pytest.fixture(scope="module")
def finished(live_server: LiveServer) -> str:
    """A completed 30-generation experiment (generations 0..29)."""
    experiment_id = live_server.submit("charted", ga={"population_size": 8, "generations": 30})
    live_server.wait_status(experiment_id, {"completed"})
    return experiment_id


def _open(page: Any, experiment_id: str) -> None:
    page.goto(f"/#/experiments/{experiment_id}")
    page.wait_for_function(f"() => document.querySelector('{SVG}')?.dataset.points === '30'")


def _view(page: Any) -> tuple[float, float, int, str]:
    data = page.eval_on_selector(SVG, "svg => ({...svg.dataset})")
    return float(data["x0"]), float(data["x1"]), int(data["points"]), data["zoomed"]


def _plot(page: Any) -> dict[str, float]:
    box: dict[str, float] = page.locator(f"{SVG} rect.hit").bounding_box()
    return box


def _generations(live_server: LiveServer, experiment_id: str) -> list[dict[str, Any]]:
    page = live_server.client.get(f"/experiments/{experiment_id}/generations").json()
    items: list[dict[str, Any]] = page["items"]
    return items


def test_bands_show_the_apis_quantiles_with_a_legend_that_names_them(
    page: Any, live_server: LiveServer, finished: str, screenshots: Path
) -> None:
    _open(page, finished)
    assert page.get_attribute(SVG, "data-bands") == "3"
    legend = page.text_content(f"{SVG} .legend") or ""
    for name in ("best so far", "best", "mean", "median", "min–max", "10–90 %", "25–75 %"):
        assert name in legend
    assert "25th–75th" in page.inner_text(".chart-help")
    for label in ("min–max", "10–90 %", "25–75 %"):  # one polygon over the 30 generations
        points = page.get_attribute(f'{SVG} g.band[data-label="{label}"] polygon', "points")
        assert len((points or "").split()) == 2 * 30

    # Hovering generation 12 reads out the band edges the API gives for it.
    quantiles = _generations(live_server, finished)[12]["quantiles"]
    box = _plot(page)
    page.mouse.move(box["x"] + box["width"] * 12 / 29, box["y"] + box["height"] / 2)
    page.wait_for_selector(f'{SVG} .tooltip[visibility="visible"]')
    tooltip = page.text_content(f"{SVG} .tooltip") or ""
    assert "generation 12" in tooltip
    assert f"median {quantiles['p50']:.3f}" in tooltip
    assert f"min–max {quantiles['p0']:.3f}–{quantiles['p100']:.3f}" in tooltip
    assert f"10–90 % {quantiles['p10']:.3f}–{quantiles['p90']:.3f}" in tooltip
    assert f"25–75 % {quantiles['p25']:.3f}–{quantiles['p75']:.3f}" in tooltip
    row = page.locator('#generation-table tr[data-generation="12"] td').nth(3)
    assert row.inner_text() == f"{quantiles['p50']:.3f}"  # the median column
    page.screenshot(path=str(screenshots / "experiment-bands.png"), full_page=True)


def test_dragging_zooms_into_generations_shift_drag_pans_and_double_click_resets(
    page: Any, finished: str
) -> None:
    _open(page, finished)
    assert _view(page) == (0.0, 29.0, 30, "false")
    assert page.is_disabled("#chart-reset")
    box = _plot(page)
    y = box["y"] + box["height"] / 2

    def at(fraction: float) -> float:
        return float(box["x"] + box["width"] * fraction)

    page.mouse.move(at(0.25), y)
    page.mouse.down()
    page.mouse.move(at(0.4), y, steps=4)
    page.mouse.move(at(0.5), y, steps=4)
    page.mouse.up()
    page.wait_for_function(f"() => document.querySelector('{SVG}').dataset.zoomed === 'true'")
    x0, x1, points, _ = _view(page)
    assert x0 == pytest.approx(29 * 0.25, abs=0.3) and x1 == pytest.approx(29 * 0.5, abs=0.3)
    assert points == sum(1 for g in range(30) if x0 <= g <= x1) < 30
    assert page.inner_text("#zoom-range").startswith(f"generations {int(-(-x0 // 1))}–")
    assert page.is_enabled("#chart-reset")

    page.keyboard.down("Shift")  # pan right by a tenth of the plot: the view keeps its span
    page.mouse.move(at(0.6), y)
    page.mouse.down()
    page.mouse.move(at(0.5), y, steps=5)
    page.mouse.up()
    page.keyboard.up("Shift")
    panned = _view(page)
    assert panned[0] > x0 and panned[1] - panned[0] == pytest.approx(x1 - x0, abs=0.02)

    page.keyboard.down("Control")  # Ctrl+wheel (a pinch) zooms in further at the pointer
    page.mouse.move(at(0.5), y)
    page.mouse.wheel(0, -200)
    page.keyboard.up("Control")
    page.wait_for_function(
        f"() => {{ const d = document.querySelector('{SVG}').dataset; "
        f"return d.x1 - d.x0 < {panned[1] - panned[0] - 0.5}; }}"
    )

    page.dblclick(f"{SVG} rect.hit")
    page.wait_for_function(f"() => document.querySelector('{SVG}').dataset.zoomed === 'false'")
    assert _view(page) == (0.0, 29.0, 30, "false")

    page.mouse.move(at(0.1), y)  # the button resets too
    page.mouse.down()
    page.mouse.move(at(0.3), y, steps=4)
    page.mouse.up()
    page.wait_for_selector("#chart-reset:enabled")
    page.click("#chart-reset")
    page.wait_for_function(f"() => document.querySelector('{SVG}').dataset.zoomed === 'false'")


def _download(page: Any, button: str) -> bytes:
    with page.expect_download() as info:
        page.click(button)
    path = info.value.path()
    return Path(path).read_bytes()


def test_export_buttons_save_a_standalone_svg_a_png_and_the_generations_as_csv(
    page: Any, live_server: LiveServer, finished: str
) -> None:
    _open(page, finished)

    svg = _download(page, "#export-svg")
    root = ET.fromstring(svg)
    assert root.tag == f"{SVG_NS}svg"
    width, height = float(root.get("width") or 0), float(root.get("height") or 0)
    assert width >= 480 and height == 320
    bands = [g for g in root.iter(f"{SVG_NS}g") if g.get("class") == "band"]
    assert len(bands) == 3 and all(g.find(f"{SVG_NS}polygon") is not None for g in bands)
    texts = "".join(t.text or "" for t in root.iter(f"{SVG_NS}text"))
    assert "25–75 %" in texts and "generation" in texts
    assert not [e for e in root.iter() if "hit" in (e.get("class") or "")]  # no hover parts
    tick = next(t for t in root.iter(f"{SVG_NS}text") if t.get("class") == "tick")
    assert tick.get("font-size") == "11px" and tick.get("fill")  # the stylesheet, inlined

    png = _download(page, "#export-png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    png_width, png_height = struct.unpack(">II", png[16:24])  # the IHDR chunk
    assert (png_width, png_height) == (round(2 * width), round(2 * height))

    rows = list(csv.DictReader(io.StringIO(_download(page, "#export-csv").decode())))
    generations = _generations(live_server, finished)
    assert len(rows) == len(generations) == 30
    for row, generation in zip(rows, generations, strict=True):
        assert int(row["generation"]) == generation["generation"]
        assert row["status"] == "complete" and "seed" not in row  # JSON.parse would round it
        assert float(row["best"]) == generation["best"]
        for key in ("p10", "p25", "p50", "p75", "p90"):
            assert float(row[key]) == generation["quantiles"][key]


def test_a_zoomed_view_stays_put_while_a_running_experiment_adds_generations(
    page: Any, live_server: LiveServer
) -> None:
    experiment_id = live_server.submit(
        "zoomed-live",
        ga={"population_size": 12, "generations": 2000},
        evaluation={"steps": 300, "copies": 2, "battery_life_s": 2.0},
    )
    try:
        live_server.wait_status(experiment_id, {"running"})
        page.goto(f"/#/experiments/{experiment_id}")
        page.wait_for_function(
            f"() => Number(document.querySelector('{SVG}')?.dataset.points) >= 12"
        )
        box = _plot(page)
        y = box["y"] + box["height"] / 2
        page.mouse.move(box["x"] + box["width"] * 0.1, y)
        page.mouse.down()
        page.mouse.move(box["x"] + box["width"] * 0.6, y, steps=5)
        page.mouse.up()
        page.wait_for_function(f"() => document.querySelector('{SVG}').dataset.zoomed === 'true'")
        x0, x1, _, _ = _view(page)
        rows = page.locator("#generation-table tbody tr").count()
        page.wait_for_function(
            f"() => document.querySelectorAll('#generation-table tbody tr').length >= {rows + 3}",
            timeout=20_000,
        )
        assert _view(page)[:2] == (x0, x1)
        assert page.get_attribute(SVG, "data-zoomed") == "true"
    finally:  # never leave it running for the other tests
        live_server.client.post(f"/experiments/{experiment_id}/cancel", headers=AUTH)


def test_the_keyboard_zooms_and_pans_and_the_legend_hides_a_series(
    page: Any, finished: str
) -> None:
    _open(page, finished)
    page.focus(SVG)
    page.keyboard.press("+")
    page.wait_for_function(f"() => document.querySelector('{SVG}').dataset.zoomed === 'true'")
    x0, x1, _, _ = _view(page)
    assert x1 - x0 == pytest.approx(0.8 * 29, abs=0.02)
    assert page.evaluate("() => document.activeElement.matches('#fitness-chart svg')")
    page.keyboard.press("ArrowLeft")  # the focus followed the re-drawn chart
    assert _view(page)[0] == pytest.approx(x0 - 0.1 * (x1 - x0), abs=0.02)
    page.keyboard.press("0")
    page.wait_for_function(f"() => document.querySelector('{SVG}').dataset.zoomed === 'false'")

    assert page.locator(f'{SVG} g.series[data-label="mean"]').count() == 1
    page.click(f'{SVG} .legend-item[data-label="mean"]')
    page.wait_for_selector(f'{SVG} .legend-item.off[data-label="mean"]')
    assert page.locator(f'{SVG} g.series[data-label="mean"]').count() == 0
    page.click(f'{SVG} .legend-item[data-label="min–max"]')
    page.wait_for_selector(f'{SVG} .legend-item.off[data-label="min–max"]')
    assert page.get_attribute(SVG, "data-bands") == "3"
    assert page.locator(f"{SVG} g.band").count() == 2
    page.click(f'{SVG} .legend-item[data-label="mean"]')  # and back
    page.wait_for_selector(f'{SVG} g.series[data-label="mean"]')
