"""The third edition's numbers (issue 23): data.json `baselines`, `search_comparison`,
`headline` and `generality_tests`, and the steps other analyses plug into (`STEPS`).

- `baselines`: the hand-coded family re-tuned per combination on tuning environments
  (`core.study.baseline_search`), computed before the main runs (the seeded runs start from
  the quartet's rule);
- `search_comparison`: the GA against CMA-ES at equal evaluations, paired by seed
  (`core.study.search_comparison`): each run's best-so-far chromosome at every checkpoint
  generation scored on selection environments, with the hand-coded organiser's score there as
  a band, and the test at equal budget on the last checkpoint (signed-rank on the per-seed
  differences, named before the run; a paired t-test, Cohen's d_z and the crossed paired
  bootstrap over seeds and episodes beside it);
- `headline`: evolved (basic/I) against the quartet's re-tuned rule, a superiority or an
  equivalence statement at the margin fixed before the run (`core.study.paired`);
- `generality_tests`: each combination against its own re-tuned rule, as the budget's family
  design names it (`core.study.power.generality_design`): per combination with Holm, or one
  pooled signed-rank test.

`headline` and `generality_tests` are functions of data.json's per-episode values
(`configs.*.validation_i_episodes`, `configs.*.hand_coded_i_episodes`), so they recompute from
data.json alone.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import stats

from core.evaluation.organiser import genome_layout
from core.study import statistics as st
from core.study.baseline_search import (
    BaselineSearchResult,
    baseline_search_plan,
    baselines_section,
    tune_family,
)
from core.study.budgets import Budget
from core.study.environments import selection_seeds
from core.study.paired import EQUIVALENCE_MARGIN_M, paired_bootstrap, superiority, tost
from core.study.plan import QUARTET, combination_code
from core.study.power import generality_design
from core.study.rule_family import FamilyRule, family_chromosome
from core.study.search_comparison import ARMS
from core.study.validation import validate
from server.study.oracle import oracle_step
from server.study.runner import RunResult

BASIC = "basic/I"
QUARTET_CODE = combination_code(QUARTET)


def tune_baselines(
    budget: Budget, search: Mapping[str, Any] | None = None
) -> list[BaselineSearchResult]:
    """The family re-tuned for each combination (none where the budget has no family search)."""
    return [tune_family(job) for job in baseline_search_plan(budget, search)]


def family_rules(results: list[BaselineSearchResult]) -> dict[str, FamilyRule]:
    return {r.code: r.rule for r in results}


# --- the GA against CMA-ES -------------------------------------------------------------------


def _episode_scores(run: RunResult, genes: np.ndarray, seeds: list[int]) -> np.ndarray:
    """(B, K) measure I of each chromosome on each episode."""
    v = validate(run.run.spec, genes, seeds)
    return np.asarray(v.copy_fitness.sum(axis=2), dtype=np.float64)


def search_comparison_section(
    budget: Budget, results: Mapping[str, RunResult], rule: FamilyRule
) -> dict[str, Any] | None:
    """data.json `search_comparison` (module docstring); None without a comparison."""
    comparison = budget.search_comparison
    if comparison is None:
        return None
    seeds = selection_seeds(comparison.selection_episodes)
    arms: dict[str, Any] = {}
    finals: dict[str, list[list[float]]] = {}
    hand: np.ndarray | None = None
    for arm, config in ARMS.items():
        members = sorted(
            (r for r in results.values() if r.run.config == config), key=lambda r: r.run.seed
        )
        per_seed = {}
        finals[arm] = []
        for r in members:
            bests = r.generation_bests or {}
            generations = sorted(bests)
            scores = _episode_scores(r, np.stack([bests[g] for g in generations]), seeds)
            per_seed[str(r.run.seed)] = {
                "run": r.run.key,
                "experiment_id": r.experiment_id,
                "evaluations": r.evaluations,
                "robot_steps": r.run.spec.robot_steps(),
                "generations": generations,
                "scores": [float(x) for x in scores.mean(axis=1)],
                "training_best_so_far": [float(np.max(r.best[: g + 1])) for g in generations],
            }
            finals[arm].append([float(x) for x in scores[-1]])
            if hand is None:
                layout = genome_layout(r.run.spec.organiser)
                hand = _episode_scores(r, family_chromosome(layout, rule)[None], seeds)[0]
        arms[arm] = {"config": config, "seeds": per_seed}
    if hand is None:
        return None
    se = float(np.std(hand, ddof=1) / np.sqrt(hand.size)) if hand.size > 1 else float("nan")
    t_crit = float(stats.t.ppf(0.975, hand.size - 1)) if hand.size > 1 else float("nan")
    return {
        "design": asdict(comparison) | {"seeds": list(comparison.seeds)},
        "environments": "selection: SeedSequence(2004, (SEL, k)), k < selection_episodes",
        "scored": "each checkpoint generation's best-so-far chromosome (the fittest, by "
        "training fitness, of the first generation up to it with the highest best so far)",
        "measure": "I",
        "arms": arms,
        "hand_coded": {
            "rule": f"the quartet's re-tuned family rule (baselines.combinations.{QUARTET_CODE})",
            "episode_scores": [float(x) for x in hand],
            "mean": float(hand.mean()),
            "low": float(hand.mean() - t_crit * se),
            "high": float(hand.mean() + t_crit * se),
            "band": "95 % t-interval of the mean over the selection episodes",
        },
        "test": search_test(finals, int(comparison.seeds[0])),
    }


def search_test(finals: Mapping[str, list[list[float]]], seed: int) -> dict[str, Any]:
    """CMA-ES - GA at the last checkpoint, paired by seed (finals: arm -> seeds x episodes)."""
    ga, cma = np.asarray(finals["ga"]), np.asarray(finals["cma-es"])
    d = cma.mean(axis=1) - ga.mean(axis=1)
    out: dict[str, Any] = {
        "difference": "CMA-ES - GA, measure I on the selection episodes, last checkpoint",
        "seeds": int(d.size),
        "per_seed_differences": [float(x) for x in d],
        "primary": "Wilcoxon signed-rank, two-sided, on the per-seed differences",
    }
    if d.size < 2:
        return out | {"decided": False, "reason": "fewer than two seeds"}
    rng = st.rng_for(seed, "search comparison")
    signed = st.signed_rank(list(d), 0.0, rng)
    t = stats.ttest_rel(cma.mean(axis=1), ga.mean(axis=1))
    sd = float(np.std(d, ddof=1))
    boot = paired_bootstrap(cma, ga, st.rng_for(seed, "search comparison bootstrap"))
    return out | {
        "signed_rank": signed.to_json(),
        "paired_t": {"t": float(t.statistic), "p": float(t.pvalue), "df": int(d.size - 1)},
        "mean_difference": asdict(st.interval(list(d), rng)),
        "cohens_dz": float(d.mean() / sd) if sd > 0 else None,
        "bootstrap": boot.to_json(),
        "tost": tost(d, EQUIVALENCE_MARGIN_M).to_json(),
        "decided": signed.p < st.ALPHA,
        "better": ("CMA-ES" if d.mean() > 0 else "GA") if signed.p < st.ALPHA else None,
    }


# --- evolved against the re-tuned rule ---------------------------------------------------------


def verdict(boot: dict[str, Any]) -> str:
    """'superior', 'equivalent', 'inferior' or 'undecided' at ALPHA (paired bootstrap); with
    one seed the seed-to-seed variance is unknown, so nothing is decided."""
    if boot["seeds"] < 2:
        return "undecided"
    if boot["p_superiority"] < st.ALPHA:
        return "superior"
    if boot["p_equivalence"] < st.ALPHA:
        return "equivalent"
    if boot["p_two_sided"] < st.ALPHA and boot["estimate"] < 0:
        return "inferior"
    return "undecided"


def paired_record(config: Mapping[str, Any], seed: int, name: str) -> dict[str, Any]:
    """One configuration's evolved organisers against its hand-coded baseline, paired over
    seeds and the shared validation episodes."""
    a = np.asarray(config["validation_i_episodes"], dtype=np.float64)
    b = np.asarray(config["hand_coded_i_episodes"], dtype=np.float64)
    boot = paired_bootstrap(a, b, st.rng_for(seed, f"paired {name}")).to_json()
    d = a.mean(axis=1) - b.mean()
    record: dict[str, Any] = {
        "config": name,
        "evolved_mean": float(a.mean()),
        "baseline_mean": float(b.mean()),
        "per_seed_differences": [float(x) for x in d],
        "bootstrap": boot,
        "verdict": verdict(boot),
    }
    if d.size >= 2:
        record["superiority"] = superiority(d).to_json()
        record["tost"] = tost(d, EQUIVALENCE_MARGIN_M).to_json()
    return record


def headline(data: Mapping[str, Any]) -> dict[str, Any] | None:
    """data.json `headline`: basic/I against the quartet's re-tuned rule."""
    config = data["configs"].get(BASIC)
    if not config or "validation_i_episodes" not in config:
        return None
    record = paired_record(config, int(data["study_seed"]), BASIC)
    return record | {
        "margin_m": EQUIVALENCE_MARGIN_M,
        "stated": "before the run: superiority if the paired bootstrap's one-sided p < 0.05, "
        "else equivalence if its TOST p at +-margin < 0.05 (core/study/paired.py)",
        "baseline": f"baselines.combinations.{QUARTET_CODE}.rule",
    }


def generality_tests(data: Mapping[str, Any], budget: Budget) -> dict[str, Any] | None:
    """data.json `generality_tests`: every combination against its own re-tuned rule."""
    names = [c for c in data["generality"] if "validation_i_episodes" in data["configs"][c]]
    if not names:
        return None
    seed = int(data["study_seed"])
    rows = [paired_record(data["configs"][c], seed, c) for c in names]
    rng = st.rng_for(seed, "generality family")
    signed = [st.signed_rank(r["per_seed_differences"], 0.0, rng) for r in rows]
    adjusted = st.holm([s.p for s in signed])
    for row, test, p_holm in zip(rows, signed, adjusted, strict=True):
        row["signed_rank"] = test.to_json()
        row["p_holm"] = p_holm
        row["beats_baseline"] = bool(p_holm < st.ALPHA and test.effect > 0)
    pooled_d = [x for r in rows for x in r["per_seed_differences"]]
    pooled = st.signed_rank(pooled_d, 0.0, rng).to_json() if len(pooled_d) >= 2 else None
    family = budget.generality_family
    decisive = (
        pooled
        if family == "pooled"
        else {"holm_p": min(adjusted), "any_beats": any(r["beats_baseline"] for r in rows)}
    )
    return {
        "family": family,
        "design": generality_design(budget).to_json(),
        "combinations": {r["config"]: r for r in rows},
        "pooled": pooled,
        "decisive": decisive,
        "beats_baseline": sum(r["beats_baseline"] for r in rows),
        "of": len(rows),
    }


# --- the steps other analyses plug into --------------------------------------------------------


@dataclass(frozen=True)
class StepContext:
    """What a third-edition analysis step may read: the budget, every main run's result, the
    re-tuned rules per combination, data.json as computed so far (read-only by contract), and
    each run's reported chromosome by run key (`StudyNumbers.reported`)."""

    budget: Budget
    results: Mapping[str, RunResult]
    family_rules: Mapping[str, FamilyRule]
    data: Mapping[str, Any]
    reported: Mapping[str, np.ndarray] = field(default_factory=dict)


#: A step returns its data.json section (None: it has nothing for this budget).
Step = Callable[[StepContext], dict[str, Any] | None]

#: The analyses that join the third edition's data.json after its numbers, by key, in order:
#: the oracle organiser's headroom per arm (`oracle`, issue 23 item 1, server/study/oracle.py;
#: None, so pending, where the budget sets no `oracle_episodes`). The deaths analysis
#: (`deaths`, item 5) is made inside `server.study.numbers.study_numbers`
#: (server/study/deaths.py) when the budget sets `deaths_episodes`. A planned analysis that
#: data.json lacks is listed under `pending_steps`, and the report says it is not measured.
STEPS: dict[str, Step] = {"oracle": oracle_step}
PLANNED_STEPS: tuple[str, ...] = ("oracle", "deaths")


def run_steps(context: StepContext, steps: Mapping[str, Step] | None = None) -> dict[str, Any]:
    """Each step's section by key, and `pending_steps`: the planned analyses data.json lacks."""
    steps = STEPS if steps is None else steps
    out: dict[str, Any] = {}
    for key, step in steps.items():
        section = step(context)
        if section is not None:
            out[key] = section
    out["pending_steps"] = [k for k in PLANNED_STEPS if k not in out and k not in context.data]
    return out


def third_edition_sections(
    budget: Budget,
    data: Mapping[str, Any],
    baselines: list[BaselineSearchResult],
    comparison_results: Mapping[str, RunResult],
) -> dict[str, Any]:
    """The third edition's data.json sections computed from its runs (the steps excepted)."""
    rules = family_rules(baselines)
    return {
        "baselines": baselines_section(budget, baselines),
        "search_comparison": search_comparison_section(
            budget, comparison_results, rules[QUARTET_CODE]
        ),
        "headline": headline(data),
        "generality_tests": generality_tests(data, budget),
        "equivalence_margin_m": EQUIVALENCE_MARGIN_M,
    }
