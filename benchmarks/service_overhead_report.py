"""`service_overhead.py`'s report: its figures as the lines it prints without --json."""

from __future__ import annotations

from typing import Any

from benchmarks.service_overhead_figures import TARGET_BETWEEN_MS, TARGET_EFFICIENCY


def service_source(window: dict[str, Any]) -> str:
    if window.get("evaluation_cpu_from") == "serial":
        return "measured in one process: the workers do not report it"
    return "the workers report it"


def print_report(figures: dict[str, Any]) -> None:
    print(
        f"service overhead: {figures['workers']} workers, batch size {figures['batch_size']}, "
        f"{figures['database']}, {figures['generations']} generations in "
        f"{figures['total_wall_s']:.1f} s (coordinator CPU "
        f"{100 * figures['coordinator_cpu_share_of_wall']:.0f} % of a core)"
    )
    gc_figures = figures["coordinator_gc"]
    print(
        f"coordinator garbage collection: {gc_figures['collections']} collections, "
        f"{gc_figures['total_ms']:.1f} ms in all, the longest {gc_figures['longest_ms']:.1f} ms"
    )
    for name, w in figures["workloads"].items():
        a, b = w["generations"]
        print(
            f"\n{name}: generations {a}-{b}, robots live {w['mean_robot_life_steps']:.0f} "
            "steps on average"
        )
        rows = [
            ("serial (one process)", f"{w['serial_s_per_generation']:.3f} s/generation"),
            ("through the service", f"{w['wall_s_per_generation']:.3f} s/generation"),
            ("parallel efficiency", f"{w['parallel_efficiency']:.3f}"),
            ("  inside generations", f"{w['parallel_efficiency_within_generations']:.3f}"),
            (
                "  median generation",
                f"{w['parallel_efficiency_median_generation']:.3f} (robust to a burst of noise)",
            ),
            (
                "  of the cores not taken",
                f"{w.get('parallel_efficiency_of_available_cores', float('nan')):.3f} "
                "(by other processes on the machine)",
            ),
            (
                "between generations",
                f"{w['between_generations_ms_mean']:.1f} ms mean, "
                f"{w['between_generations_ms_max']:.1f} ms max",
            ),
            ("jobs per generation", f"{w['jobs_per_generation']:.1f}"),
            ("overhead per job", f"{w['overhead_ms_per_job']:.1f} ms"),
        ]
        if "worker_cpu_beyond_serial_ms_per_job" in w:
            rows.append(
                ("  of it workers' CPU", f"{w['worker_cpu_beyond_serial_ms_per_job']:.1f} ms")
            )
        for label, value in rows:
            print(f"  {label:28s} {value}")
        for label, value in w.get("cores_ms_per_generation", {}).items():
            print(f"    {label:26s} {value:7.1f} ms/generation")
        service = w.get("service_cpu")
        if service is not None:
            print(
                f"  service CPU per evaluation CPU: {100 * service['service_share']:.1f} % "
                f"(evaluation {service['evaluation_ms_per_generation']:.1f} ms/generation, "
                f"as {service_source(w)})"
            )
            print(
                f"    (against the serial CPU in one process: "
                f"{100 * w['service_share_of_serial']:.1f} %)"
            )
            for part in ("coordinator", "workers_beyond_evaluation", "redis"):
                print(
                    f"    {part.replace('_', ' '):26s} {service[part + '_ms_per_generation']:7.2f} "
                    f"ms/generation {service[part + '_ms_per_job']:6.2f} ms/job "
                    f"{100 * service[part + '_share']:5.2f} %"
                )
        met = "met" if w["targets_met"] else "NOT met"
        print(
            f"  target: efficiency >= {TARGET_EFFICIENCY} and < {TARGET_BETWEEN_MS:.0f} ms "
            f"between generations: {met}"
        )
    print(f"\nall targets met: {'yes' if figures['targets_met'] else 'no'}")
    print(
        f"service CPU at most {100 * figures['service_target']:.0f} % of the evaluation CPU "
        f"(evolved): {'met' if figures['service_target_met'] else 'NOT met'}"
    )
