"""The drive's step response and the fixed figures of the documentation, as PNG bytes.

The caller decides where they go (`core` does no file I/O): the keys are file names.
"""

from __future__ import annotations

import numpy as np

from core.render.arena import new_figure, png_bytes, render_arena, render_robot
from core.sim.arena import Arena
from core.sim.env import KheperaVectorEnv
from core.sim.world import World
from core.spec import ExperimentSpec

STEP_RESPONSE_SIZE_IN = (6.0, 3.5)


def render_step_response(
    times_s: np.ndarray, rim_speed: np.ndarray, reference: float | np.ndarray
) -> bytes:
    """PNG of a wheel's rim speed (m/s) against time (s) with its reference (scalar or per time)."""
    times = np.asarray(times_s, dtype=np.float64)
    speed = np.asarray(rim_speed, dtype=np.float64)
    ref = np.broadcast_to(np.asarray(reference, dtype=np.float64), times.shape)
    fig = new_figure(STEP_RESPONSE_SIZE_IN)
    ax = fig.add_subplot()
    ax.step(times, ref, where="post", color="#888888", ls="--", lw=1.2, label="reference")
    ax.plot(times, speed, color="#1f77b4", marker="o", ms=3, lw=1.5, label="rim speed")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("rim speed (m/s)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("step response of the wheel speed controllers", fontsize=10)
    return png_bytes(fig)


def step_response(
    reference: float = 0.5, duration_s: float = 0.5, dt_s: float | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """Simulate both wheels stepping from rest to a normalised reference at t = 0.

    Returns times (s), the rim speed (m/s, the path length of each step over dt) and the
    reference rim speed (m/s); the first sample is the robot at rest at t = 0.
    """
    dt = ExperimentSpec().evaluation.dt_s if dt_s is None else dt_s
    arena = Arena(width_m=3.0, height_m=3.0, robot_starts=((1.5, 1.5, 0.0),))
    world = World.build(arena=arena, dt_s=dt)
    steps = round(duration_s / dt)
    env = KheperaVectorEnv(world, 1, 1, steps, battery_life_s=1e6, n_moving=0)
    env.reset(seed=0)
    refs = np.full((1, 2), reference)
    speed = np.zeros(steps + 1)
    for t in range(steps):
        speed[t + 1] = env.step(refs).distance_m[0] / dt
    times = np.arange(steps + 1) * dt
    return times, speed, reference * world.robot.top_speed_m_s


def docs_figure_bytes() -> dict[str, bytes]:
    """{"arena.png", "robot.png", "step_response.png"}: PNGs for docs/, default arena and robot."""
    world = World.build(dt_s=ExperimentSpec().evaluation.dt_s)
    times, speed, ref = step_response()
    return {
        "arena.png": render_arena(world, title="default arena with start poses and IR fields"),
        "robot.png": render_robot(world),
        "step_response.png": render_step_response(times, speed, ref),
    }
