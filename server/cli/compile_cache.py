"""Whether numba's compile cache holds the simulator's kernels, for `umevo run`'s estimate.

A process whose cache is cold compiles the kernels before its first evaluation: measured
once (24 Dec 2026, this 2-core VM at load 2-6, a fresh ``NUMBA_CACHE_DIR``, ``python -c
'from worker.jobs import warm_up; warm_up()'``) 19.5 s of CPU, 41 s of wall time; the README's
cold-start figures (``benchmarks/cold_start.py``) agree: 17-18 s of CPU on a quiet machine.
Each local process compiles its own copy at once, so on a machine with a core per process the
first generation waits about that long; on a busy machine longer.
"""

from __future__ import annotations

COLD_COMPILE_CPU_S = 20.0


def kernels_compiled(kernel: int) -> bool | None:
    """True when the cache holds a valid compiled entry for every kernel an evaluation on
    simulator kernel `kernel` (the spec's ``evaluation.kernel``) calls from Python: its
    rollout and the moving obstacles' trajectory. False when one is missing or stale (its
    source changed), None when numba's cache cannot be inspected."""
    try:
        from core.evaluation.rollout import rollout
        from core.evaluation.rollout2 import rollout_v2
        from core.sim.obstacles import _trajectory

        kernels = (rollout if kernel == 1 else rollout_v2, _trajectory)
        return all(bool(compiled._cache._cache_file._load_index()) for compiled in kernels)
    except Exception:  # numba's cache internals are not public API; unknown, not an error
        return None


def compile_note(processes: int, cores: int) -> str:
    """What the cold cache adds to the first run, in the estimate line's words."""
    waves = -(-max(1, processes) // max(1, cores))  # processes beyond the cores compile later
    return (
        f"plus about {COLD_COMPILE_CPU_S * waves:.0f} s first to compile the simulator, "
        f"whose numba cache is cold ({COLD_COMPILE_CPU_S:.0f} s of CPU per process, measured; "
        "longer on a busy machine; later runs load it)"
    )
