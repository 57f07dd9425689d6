"""`study_throughput.py`'s report: its figures as the text it prints without --json."""

from __future__ import annotations

from typing import Any


def report(figures: dict[str, Any]) -> str:
    bench = ", ".join(f"{v / 1e6:.2f}" for v in figures["bench_evaluate_robot_steps_per_s"])
    per_cpu = ", ".join(f"{v / 1e6:.2f}" for v in figures["bench_evaluate_robot_steps_per_cpu_s"])
    lines = [
        f"study throughput: {figures['runs']} experiments of the {figures['budget']} budget at "
        f"once, {figures['generations']} generations each, {figures['workers']} workers; load "
        "average " + ", ".join(f"{v:.1f}" for v in figures["load_average"]),
        f"reference: 2 x bench evaluate ({bench} M robot-steps/s, before and after) = "
        f"{figures['reference_robot_steps_per_s'] / 1e6:.2f} M robot-steps/s (per CPU "
        f"second: {per_cpu} M)",
    ]
    for mode, runs in figures["modes"].items():
        summary = figures["summary"][mode]
        met = "met" if figures["target_met"][mode] else "NOT met"
        lines.append(
            f"\n{mode}: ratio {summary['ratio_median']:.2f} (median of {len(runs)}; target "
            f"{figures['target_ratio']}: {met}); on the cores others left "
            f"{summary['ratio_of_available_cores_median']:.2f}; its workers never waiting "
            f"for a core {summary['ratio_without_waiting_for_a_core_median']:.2f}; the "
            f"evaluation itself runs at {summary['evaluation_speed_of_bench_median']:.2f} of "
            "bench speed per CPU second"
        )
        for run in runs:
            lines.append(
                f"  {run['wall_s']:6.1f} s, {run['robot_steps'] / 1e6:6.1f} M robot-steps, "
                f"{run['robot_steps_per_s'] / 1e6:5.2f} M/s, ratio {run['ratio']:.2f}; "
                "core-s: "
                + ", ".join(f"{name} {value:.1f}" for name, value in run["core_s"].items())
                + "; workers' s: "
                + ", ".join(f"{name} {value:.1f}" for name, value in run["workers_s"].items())
            )
            storage = list(run["coordinator_storage"].items())[:5]
            lines.append(
                "    coordinator's storage CPU per generation: "
                + ", ".join(
                    f"{name} {row['calls'] / run['generations']:.1f} calls "
                    f"{1000 * row['cpu_s'] / run['generations']:.1f} ms"
                    for name, row in storage
                )
            )
    return "\n".join(lines)
