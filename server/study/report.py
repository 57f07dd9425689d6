"""The study report: README.md (from data.json alone), data.json and the PNG figures.

`render_markdown(data)` reads nothing but the numbers in `data`, so every figure in the text
can be traced to data.json, and data.json to the stored experiments (`server.study.numbers`);
its "statistics" section (`server.study.significance`) is computed from data.json's per-seed
values, so the tests too can be recomputed from data.json alone.
"""

from __future__ import annotations

import json
from pathlib import Path

from server.study.figures import render_figures
from server.study.numbers import StudyNumbers
from server.study.significance import study_statistics
from server.study.text import render_markdown

__all__ = ["DATA", "FIGURES", "REPORT", "render_markdown", "write_report"]

REPORT = "README.md"
DATA = "data.json"
FIGURES = "figures"


def write_report(numbers: StudyNumbers, out_dir: Path) -> list[Path]:
    """Write README.md, data.json and figures/ into out_dir; returns the paths written."""
    figures_dir = out_dir / FIGURES
    figures_dir.mkdir(parents=True, exist_ok=True)
    written = []
    data = {**numbers.data, "statistics": study_statistics(numbers.data)}
    for name, png in render_figures(numbers, data["statistics"]).items():
        path = figures_dir / name
        path.write_bytes(png)
        written.append(path)
    text = json.dumps(data, indent=1, sort_keys=True) + "\n"
    data_path = out_dir / DATA
    data_path.write_text(text)
    report_path = out_dir / REPORT
    # Rendered from data.json as written (sorted keys), so the README is a function of it alone.
    report_path.write_text(render_markdown(json.loads(text)))
    return [report_path, data_path, *written]
