"""B1.2's share of turning steps, alone and re-activated every U(0.3, 1.0) s (docs/MODEL.md,
"Second-edition model"), for both phase clocks and a few run ranges. B1.1's share is 0.

    PYTHONPATH=$PWD python benchmarks/drunkard_turns.py
"""

from __future__ import annotations

import numpy as np

from core.behaviours import memory as m
from core.behaviours.params import BehaviourParams
from core.behaviours.wander import drunkards_walk
from core.sim.robot import KheperaParams

DT_S = 0.02
STEPS = 100_000


def turning_share(clock: str, run_min_s: float, run_max_s: float, reactivate: bool) -> float:
    """Share of B1.2's steps that turn in place, over STEPS steps of B1.2 time."""
    robot = KheperaParams()
    bp = BehaviourParams(
        drunkard_clock=clock,  # type: ignore[arg-type]
        drunkard_run_min_s=run_min_s,
        drunkard_run_max_s=run_max_s,
    ).pack(robot.top_speed_m_s, robot.wheel_base_m)
    rng = np.random.default_rng(5)
    mem = np.zeros(m.N_COLUMNS)
    turning = 0
    t = 0.0
    left = rng.uniform(0.3, 1.0) if reactivate else np.inf
    for _ in range(STEPS):
        if left <= 0.0:  # the organiser switched away and back: a new activation
            t, left = 0.0, rng.uniform(0.3, 1.0)
        wheels = drunkards_walk(t, DT_S, mem, np.uint64(5), bp)
        turning += wheels[0] != wheels[1]
        t += DT_S
        left -= DT_S
    return turning / STEPS


def main() -> None:
    print("clock           runs (s)    alone   re-activated every 0.3-1 s")
    for clock in ("per_activation", "cumulative"):
        for low, high in ((1.0, 4.0), (0.5, 2.0), (0.25, 1.0)):
            alone = turning_share(clock, low, high, reactivate=False)
            again = turning_share(clock, low, high, reactivate=True)
            print(f"{clock:15s} U({low}, {high})  {alone:6.3f}   {again:6.3f}")


if __name__ == "__main__":
    main()
