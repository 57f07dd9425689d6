"""The tests of the study report, computed from data.json's per-seed values alone.

`study_statistics(data)` returns data.json's "statistics" section: per configuration the
bootstrap interval of each validated mean, and one family of tests per table of the report,
Holm-corrected within the family. A family whose data a study did not produce is left out, so
a sentence about it is never written.

Baselines that are one deterministic organiser (the hand-coded rule, the best random organiser
of one generation), validated on the same episodes as the evolved ones, are fixed values: an
evolved sample is tested against them with Wilcoxon's signed-rank test. Two evolved samples
(measure I against II, a scaling row against the quartet) are compared with Mann-Whitney U.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np

from core.study import statistics as st

VALUES = ("measure_i", "measure_ii", "survival")
MEASURE_KEY = {"I": "measure_i", "II": "measure_ii"}


def outcome(p_holm: float, effect: float) -> str:
    """ "higher", "lower" (a against b, at ALPHA after Holm) or "no detectable difference"."""
    if p_holm < st.ALPHA and effect != 0:
        return "higher" if effect > 0 else "lower"
    return "no detectable difference"


def per_seed(data: dict[str, Any], config: str, value: str) -> list[float]:
    """The validated `value` of each seed's best organiser of `config`."""
    return [float(data["runs"][k]["validation"][value]) for k in data["configs"][config]["runs"]]


def _record(comparison: st.Comparison, **labels: Any) -> dict[str, Any]:
    return {**labels, **comparison.to_json()}


def _corrected(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    for record, p in zip(records, st.holm([r["p"] for r in records]), strict=True):
        record["p_holm"] = p
        record["outcome"] = outcome(p, record["effect"])
    return records


def _against_fixed(
    data: dict[str, Any],
    config: str,
    value: str,
    baseline: str,
    reference: float,
    rng: Callable[[str], np.random.Generator],
) -> dict[str, Any]:
    name = f"{config}:{value}:{baseline}"
    return _record(
        st.signed_rank(per_seed(data, config, value), reference, rng(name)),
        config=config,
        value=value,
        against=baseline,
        reference=reference,
    )


def _basic(data: dict[str, Any], rng: Callable[[str], np.random.Generator]) -> list[dict[str, Any]]:
    records = []
    picked = data["random_baseline"]["picked"]
    for config in ("basic/I", "basic/II"):
        if config not in data["configs"]:
            continue
        value = MEASURE_KEY[data["configs"][config]["measure"]]
        hand = data["configs"][config]["hand_coded"][value]
        records.append(_against_fixed(data, config, value, "hand-coded", hand, rng))
        records.append(_against_fixed(data, config, value, "random", picked[value], rng))
    return _corrected(records)


def _measures(
    data: dict[str, Any], rng: Callable[[str], np.random.Generator]
) -> list[dict[str, Any]]:
    if not {"basic/I", "basic/II"} <= set(data["configs"]):
        return []
    records = [
        _record(
            st.mann_whitney(
                per_seed(data, "basic/II", value),
                per_seed(data, "basic/I", value),
                rng(f"measures:{value}"),
            ),
            config="basic/II",
            value=value,
            against="basic/I",
        )
        for value in VALUES
    ]
    return _corrected(records)


def _generality(
    data: dict[str, Any], rng: Callable[[str], np.random.Generator]
) -> list[dict[str, Any]]:
    records = [
        _against_fixed(
            data,
            c,
            "measure_i",
            "hand-coded",
            data["configs"][c]["hand_coded"]["measure_i"],
            rng,
        )
        for c in data["generality"]
    ]
    return _corrected(records)


def _factorial(
    data: dict[str, Any], rng: Callable[[str], np.random.Generator]
) -> list[dict[str, Any]]:
    """Main effect of each behaviour's version on the mean validated fitness (measure I)."""
    cells = {
        tuple(int(code.split(".")[1]) for code in data["configs"][c]["behaviours"]): float(
            np.mean(per_seed(data, c, "measure_i"))
        )
        for c in data["generality"]
    }
    if len(cells) != 16:
        return []
    records = []
    for effect in st.main_effects(cells, lambda name: rng(f"factorial:{name}")):
        record = _record(
            effect.test,
            factor=f"B{effect.factor}",
            value="measure_i",
            against=f"B{effect.factor}.1",
            config=f"B{effect.factor}.2",
        )
        record["pairs"] = effect.pairs
        record["mean_level_1"] = effect.mean_level_1
        record["mean_level_2"] = effect.mean_level_2
        record["mean_effect"] = asdict(effect.effect)
        records.append(record)
    return _corrected(records)


def _scaling(
    data: dict[str, Any], rng: Callable[[str], np.random.Generator]
) -> list[dict[str, Any]]:
    rows = data["scaling"]
    reference = next((r for r in rows if r["behaviours"] == 4 and r["degree"] == 2), None)
    if reference is None:
        return []
    base = per_seed(data, reference["config"], "measure_i")
    records = [
        _record(
            st.mann_whitney(
                per_seed(data, r["config"], "measure_i"), base, rng(f"scaling:{r['config']}")
            ),
            config=r["config"],
            label=r["label"],
            value="measure_i",
            against=reference["config"],
        )
        for r in rows
        if r is not reference
    ]
    return _corrected(records)


def study_statistics(data: dict[str, Any]) -> dict[str, Any]:
    """data.json's "statistics" section (JSON-able), a function of `data`'s per-seed values."""
    seed = int(data["study_seed"])

    def rng(name: str) -> np.random.Generator:
        return st.rng_for(seed, name)

    intervals = {
        config: {
            value: asdict(st.interval(per_seed(data, config, value), rng(f"{config}:{value}")))
            for value in VALUES
        }
        for config in sorted(data["configs"])
    }
    if seeded_values(data):
        intervals["seeded/I"] = {
            "measure_i": asdict(st.interval(seeded_values(data), rng("seeded/I:measure_i")))
        }
    families = {
        "basic": _basic(data, rng),
        "measures": _measures(data, rng),
        "generality": _generality(data, rng),
        "factorial": _factorial(data, rng),
        "scaling": _scaling(data, rng),
        "tuning": _tuning(data, rng),
        "seeded": _seeded(data, rng),
        "selection": _selection(data, rng),
    }
    return {
        "method": {
            "confidence": st.CONFIDENCE,
            "alpha": st.ALPHA,
            "bootstrap": f"percentile, {st.RESAMPLES} resamples",
            "correction": "Holm, within each family",
            "seed": seed,
        },
        "intervals": intervals,
        "families": {name: records for name, records in families.items() if records},
    }


def _tuning(
    data: dict[str, Any], rng: Callable[[str], np.random.Generator]
) -> list[dict[str, Any]]:
    """Each tuning setting's run scores against the first edition's (Mann-Whitney U)."""
    rows = (data.get("tuning") or {}).get("table") or []
    rows = [r for r in rows if isinstance(r, dict) and len(r.get("scores") or []) >= 1]
    if len(rows) < 2:
        return []
    base = rows[0]
    records = [
        _record(
            st.mann_whitney(r["scores"], base["scores"], rng(f"tuning:{r['setting']}")),
            config=str(r["setting"]),
            value="tuning_score",
            against=str(base["setting"]),
        )
        for r in rows[1:]
    ]
    return _corrected(records)


def seeded_values(data: dict[str, Any]) -> list[float]:
    """Validation I of each seeded run's reported organiser (empty when none ran)."""
    seeded = data.get("seeded") or {}
    if not seeded.get("ran"):
        return []
    return [float(r["validation"]["measure_i"]) for r in (seeded.get("runs") or {}).values()]


def _seeded(
    data: dict[str, Any], rng: Callable[[str], np.random.Generator]
) -> list[dict[str, Any]]:
    """Seeded runs against the hand-coded organiser they started from, and against the runs
    from random (basic/I)."""
    values = seeded_values(data)
    if not values:
        return []
    hand = float(data["seeded"]["hand_coded_validation_i"])
    records = [
        _record(
            st.signed_rank(values, hand, rng("seeded:hand-coded")),
            config="seeded/I",
            value="measure_i",
            against="hand-coded",
            reference=hand,
        )
    ]
    if "basic/I" in data["configs"]:
        records.append(
            _record(
                st.mann_whitney(
                    values, per_seed(data, "basic/I", "measure_i"), rng("seeded:basic")
                ),
                config="seeded/I",
                value="measure_i",
                against="basic/I",
            )
        )
    return _corrected(records)


def _selection(
    data: dict[str, Any], rng: Callable[[str], np.random.Generator]
) -> list[dict[str, Any]]:
    """Reported (selected) organiser against the run's stored best, paired by run: the
    signed-rank test of the validation differences (the winner's curse, measured)."""
    records = []
    for config in ("basic/I", "basic/II"):
        if config not in data["configs"]:
            continue
        keys = data["configs"][config]["runs"]
        if not all("stored_best_validation" in data["runs"][k] for k in keys):
            continue
        value = MEASURE_KEY[data["configs"][config]["measure"]]
        diffs = [
            data["runs"][k]["validation"][value] - data["runs"][k]["stored_best_validation"][value]
            for k in keys
        ]
        records.append(
            _record(
                st.signed_rank(diffs, 0.0, rng(f"selection:{config}")),
                config=config,
                value=value,
                against="stored best",
                reference=None,
            )
        )
    return _corrected(records)
