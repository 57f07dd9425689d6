"""Renderers return deterministic PNGs of the configured size for arenas, robots and replays."""

import math
import struct

import numpy as np
import pytest

from core.behaviours.registry import BEHAVIOUR_CODES
from core.evaluation.evaluate import replay, world_for
from core.evaluation.organiser import genome_layout
from core.render import (
    docs_figure_bytes,
    render_arena,
    render_replay,
    render_robot,
    render_step_response,
    render_timeline,
    step_response,
)
from core.render.arena import ARENA_SIZE_IN, ROBOT_SIZE_IN, sensor_triangles, size_px
from core.render.colours import BEHAVIOUR_COLOURS
from core.render.figures import STEP_RESPONSE_SIZE_IN
from core.render.replay import REPLAY_SIZE_IN
from core.render.timeline import TIMELINE_SIZE_IN
from core.sim.world import World
from core.spec import ExperimentSpec


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


@pytest.fixture(scope="module")
def world():
    return World.build()


@pytest.fixture(scope="module")
def tiny_replay():
    spec = ExperimentSpec(evaluation={"steps": 50, "copies": 2})
    n_genes = genome_layout(spec.organiser).n_genes
    chromosome = np.random.default_rng(7).uniform(-1.0, 1.0, n_genes)
    return world_for(spec), replay(spec, chromosome, generation_seed=3)


def test_arena_png_has_configured_size_and_is_deterministic(world):
    first = render_arena(world)
    assert png_size(first) == size_px(ARENA_SIZE_IN)
    assert render_arena(world) == first


def test_arena_accepts_explicit_poses_and_no_cones(world):
    robots = np.array([[0.5, 0.5, 0.0], [0.2, 0.9, math.pi]])
    data = render_arena(world, robots, np.zeros((0, 3)), show_sensor_cones=False, title="t")
    assert png_size(data) == size_px(ARENA_SIZE_IN)
    assert data != render_arena(world)


def test_robot_close_up_png(world):
    data = render_robot(world)
    assert png_size(data) == size_px(ROBOT_SIZE_IN)
    assert render_robot(world) == data


def test_sensor_triangle_apex_is_the_sensor_and_far_edge_is_at_range(world):
    pose = np.array([0.3, 0.4, math.radians(30.0)])
    triangles = sensor_triangles(world, pose)
    assert triangles.shape == (world.robot.n_sensors, 3, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    for (lx, ly, lh), tri in zip(world.sensor_poses, triangles, strict=True):
        apex = pose[:2] + np.array([c * lx - s * ly, s * lx + c * ly])
        np.testing.assert_allclose(tri[0], apex)
        axis = np.array([math.cos(pose[2] + lh), math.sin(pose[2] + lh)])
        # Both far corners lie sensor_range_m ahead along the sensor's axis.
        np.testing.assert_allclose((tri[1:] - apex) @ axis, world.robot.sensor_range_m)


def test_replay_of_a_tiny_evaluation_renders_deterministically(tiny_replay):
    world, trace = tiny_replay
    data = render_replay(world, trace)
    assert png_size(data) == size_px(REPLAY_SIZE_IN)
    assert render_replay(world, trace) == data


def test_timeline_renders_each_copy(tiny_replay):
    _, trace = tiny_replay
    first = render_timeline(trace, copy=0)
    assert png_size(first) == size_px(TIMELINE_SIZE_IN)
    assert render_timeline(trace, copy=0) == first
    assert png_size(render_timeline(trace, copy=1)) == size_px(TIMELINE_SIZE_IN)


def test_timeline_refuses_a_missing_copy_and_wrong_abstract_behaviours(tiny_replay):
    _, trace = tiny_replay
    with pytest.raises(ValueError, match="copy=2"):
        render_timeline(trace, copy=2)
    with pytest.raises(ValueError, match="abstract_behaviours has 4 codes for 3"):
        render_timeline(trace, abstract_behaviours=["B1.1", "B2.1", "B3.1", "B4.1"])


def test_step_response_rises_to_its_reference():
    times, speed, reference = step_response(reference=0.5, duration_s=0.5)
    assert times[0] == 0.0 and speed[0] == 0.0
    assert times[-1] == pytest.approx(0.5)
    assert reference == pytest.approx(0.5)
    assert speed[-1] == pytest.approx(reference, rel=0.02)
    data = render_step_response(times, speed, reference)
    assert png_size(data) == size_px(STEP_RESPONSE_SIZE_IN)


def test_docs_figures_are_named_pngs():
    figures = docs_figure_bytes()
    assert sorted(figures) == ["arena.png", "robot.png", "step_response.png"]
    assert png_size(figures["arena.png"]) == size_px(ARENA_SIZE_IN)
    assert png_size(figures["robot.png"]) == size_px(ROBOT_SIZE_IN)
    assert png_size(figures["step_response.png"]) == size_px(STEP_RESPONSE_SIZE_IN)


def test_every_behaviour_has_its_own_colour():
    assert set(BEHAVIOUR_COLOURS) == set(BEHAVIOUR_CODES)
    assert len(set(BEHAVIOUR_COLOURS.values())) == len(BEHAVIOUR_CODES)
