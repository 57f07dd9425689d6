"""`umevo study spec KEY`: the exact, complete spec one run of the paper study ran.

The spec comes from the study's own plan (`core.study.runs.every_run`), with the choices the
second and third editions made before their main runs (the tuning study's search options and the
re-tuned hand-coded rule) read from where the study recorded them: its report's data.json. The YAML
printed is every field of the `ExperimentSpec`, so `umevo run` evolves that run bit for bit.
"""

from __future__ import annotations

import json
import textwrap
from collections import defaultdict
from pathlib import Path
from typing import Any

import yaml

from core.study.baselines import HandCodedRule
from core.study.budgets import Budget
from core.study.plan import QUARTET, StudyRun, combination_code
from core.study.rule_family import FamilyRule
from core.study.runs import Rule, every_run
from server.study.editions import paper_command, report_folder
from server.study.runner import StudyError

REPO = Path(__file__).resolve().parents[2]
DATA = "data.json"  # server.study.report's, not imported: it loads the report's libraries
QUARTET_CODE = combination_code(QUARTET)


def default_report(budget: str, edition: int) -> Path:
    """The committed report of a budget and edition, in this checkout."""
    return REPO / report_folder(budget, edition)


def recorded_choices(budget: Budget, report: Path) -> tuple[dict[str, Any] | None, Rule | None]:
    """The search options and hand-coded rule the study chose, from ``report``/data.json
    (none for the first edition, which makes no choices)."""
    if budget.edition == 1:
        return None, None
    path = report / DATA
    try:
        data = json.loads(path.read_text())
        search = dict(data["tuning"]["chosen_overrides"]) if data.get("tuning") else {}
        if budget.edition >= 3:  # the seeded runs start from the quartet's re-tuned member
            family = data["baselines"]["combinations"][QUARTET_CODE]["rule"]
            return search, FamilyRule(**family)
        rule = data.get("hand_coded_rule")
        return search, None if rule is None else HandCodedRule(**rule)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise StudyError(
            f"the search options the {budget.name} study chose are recorded in {path}, which "
            f"cannot be read ({type(exc).__name__}: {exc}); pass --report with the folder of "
            f"a report of that study, or run umevo study paper --budget {budget.name} first"
        ) from exc


def find_run(runs: list[StudyRun], key: str, budget: Budget) -> StudyRun:
    """The run named ``key``; an unknown key is a StudyError listing the valid ones."""
    for run in runs:
        if run.key == key.strip("/"):
            return run
    raise StudyError(
        f"no run {key!r} in the {budget.name} study (edition {budget.edition}); its runs are:\n"
        + "\n".join(f"  {line}" for line in valid_keys(runs))
        + "\ne.g. umevo study spec "
        + runs[len(runs) // 2].key
        + (f" --budget {budget.name}" if budget.name != "full" else "")
    )


def valid_keys(runs: list[StudyRun]) -> list[str]:
    """'basic/I/seed-N, N = 1-10', one line per configuration."""
    seeds: dict[str, list[int]] = defaultdict(list)
    for run in runs:
        seeds[run.config].append(run.seed)
    return [f"{config}/seed-N, N = {_span(values)}" for config, values in seeds.items()]


def _span(values: list[int]) -> str:
    ordered = sorted(values)
    if ordered == list(range(ordered[0], ordered[-1] + 1)) and len(ordered) > 2:
        return f"{ordered[0]}-{ordered[-1]}"
    return ", ".join(str(v) for v in ordered)


def run_spec_yaml(run: StudyRun, budget: Budget, report: Path, command: str) -> str:
    """The run's complete spec as YAML, headed by comments saying where it comes from."""
    source = (
        "the first edition's settings"
        if budget.edition == 1
        else f"the search options its tuning study chose (recorded in {_shown(report / DATA)})"
    )
    header = (
        f"Run {run.key} of `{paper_command(budget.name, budget.edition)}` (edition "
        f"{budget.edition}): its spec, every field, exactly as the study submits it: the "
        f"budget's population, generations, copies and steps, and {source}. Made by "
        f"`{command}`; `umevo run` this file to evolve that run bit for bit."
    )
    body = yaml.safe_dump(run.spec.model_dump(mode="json"), sort_keys=False, width=100)
    return "".join(f"# {line}\n" for line in textwrap.wrap(header, 90)) + body


def _shown(path: Path) -> str:
    """The path relative to the checkout when it is in it (the same in every clone)."""
    try:
        return str(path.resolve().relative_to(REPO))
    except ValueError:
        return str(path)


def study_run_spec(budget: Budget, key: str, report: Path | None, command: str) -> str:
    """The YAML `umevo study spec` prints for ``key``."""
    folder = report or default_report(budget.name, budget.edition)
    search, rule = recorded_choices(budget, folder)
    runs = every_run(budget, search, rule)
    return run_spec_yaml(find_run(runs, key, budget), budget, folder, command)
