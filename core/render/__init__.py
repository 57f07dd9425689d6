"""Matplotlib renderings (Agg, no display) of arenas, robots and replays, returned as PNG bytes."""

from core.render.arena import render_arena, render_robot
from core.render.figures import docs_figure_bytes, render_step_response, step_response
from core.render.replay import render_replay
from core.render.timeline import render_timeline

__all__ = [
    "docs_figure_bytes",
    "render_arena",
    "render_replay",
    "render_robot",
    "render_step_response",
    "render_timeline",
    "step_response",
]
