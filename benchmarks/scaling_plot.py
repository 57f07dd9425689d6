"""The scaling model's figure: predicted against measured, and the predicted curves."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def plot(
    checks: list[dict[str, Any]], rows: list[dict[str, Any]], cases: Sequence[Any], path: Path
) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(15, 11))
    _validation(axes[0][0], checks)
    by_case: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        by_case.setdefault(row["case"], []).append(row)
    single = [c for c in cases if c.experiments == 1]
    study = [c for c in cases if c.experiments > 1 and c.group == "baseline"]
    remedies = [c for c in cases if c.group == "remedy"]
    _curves(
        axes[0][1],
        by_case,
        single,
        "Predicted: one experiment (dotted: what-ifs)",
        legend="upper right",
    )
    _curves(axes[1][0], by_case, study, "Predicted: a study of 50 experiments at once")
    _curves(axes[1][1], by_case, remedies, "Remedies for the study of 50", reference=study[:1])
    fig.suptitle(
        "umevo scaling model (docs/SCALING.md): population 100 x 5 copies x 2000 steps, "
        "evolved workload unless named",
        fontsize=11,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _validation(ax: Any, checks: list[dict[str, Any]]) -> None:
    ax.plot([0, 1], [0, 1], color="0.7", lw=1, zorder=0)
    for row in checks:
        if "quoted" in row:
            ax.plot(row["efficiency"], row["model_efficiency"], "D", color="tab:green", ms=6)
            ax.annotate(
                f"W=2 {row['workload']} (quoted)",
                (row["efficiency"], row["model_efficiency"]),
                fontsize=7,
                xytext=(6, -12),
                textcoords="offset points",
            )
            continue
        runs = row["efficiency_runs"]
        batch = "" if row["batch_size"] is None else f" b{row['batch_size']}"
        label = f"W={row['workers']}{batch} {row['database']} {row['workload']}"
        ax.errorbar(
            row["efficiency"],
            row["model_efficiency"],
            xerr=[[max(0, row["efficiency"] - min(runs))], [max(0, max(runs) - row["efficiency"])]],
            fmt="o",
            color="tab:red",
            ms=5,
            capsize=2,
        )
        ax.plot(
            row["efficiency_of_available_cores"],
            row["model_cpu_efficiency"],
            "s",
            color="tab:blue",
            ms=5,
        )
        ax.annotate(
            label,
            (row["efficiency_of_available_cores"], row["model_cpu_efficiency"]),
            fontsize=7,
            xytext=(4, -8),
            textcoords="offset points",
        )
    ax.plot([], [], "o", color="tab:red", label="wall efficiency (runs' range)")
    ax.plot(
        [],
        [],
        "s",
        color="tab:blue",
        label="efficiency of the cores not taken\nby others (model: CPU)",
    )
    ax.plot([], [], "D", color="tab:green", label="wall, earlier quieter session")
    ax.set_xlim(0, 1.05)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("measured (median of runs, shared 2-core machine)")
    ax.set_ylabel("model (dedicated cores)")
    ax.set_title("Model against the measured 1- and 2-worker points", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)


def _curves(
    ax: Any,
    by_case: dict[str, list[dict[str, Any]]],
    cases: Sequence[Any],
    title: str,
    reference: Sequence[Any] = (),
    legend: str = "lower left",
) -> None:
    for case in reference:
        rows = by_case[case.name]
        ax.plot(
            [r["workers"] for r in rows],
            [r["efficiency"] for r in rows],
            ls=":",
            color="0.4",
            marker=".",
            label=f"{case.name} (as now)",
        )
    colours = plt.get_cmap("tab10")
    for n, case in enumerate(cases):
        rows = by_case[case.name]
        style = "--" if case.database == "pg" else ":" if case.group == "what-if" else "-"
        ax.plot(
            [r["workers"] for r in rows],
            [r["efficiency"] for r in rows],
            ls=style,
            color=colours(n % 10),
            marker="o",
            ms=4,
            label=case.name,
        )
    ax.set_xscale("log", base=2)
    workers = [r["workers"] for r in next(iter(by_case.values()))]
    ax.set_xticks(workers)
    ax.set_xticklabels([str(w) for w in workers])
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("workers W (one core each)")
    ax.set_ylabel("parallel efficiency = serial / (W x wall)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7.5, loc=legend)
