"""benchmarks/obstacle_curvature.py: the moving obstacles' path is "slightly curved" (paper
Sect. IV-b, B2.3) under the third edition's default, and was not under the second's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.obstacle_curvature import median_radius_m, step_radii
from core.behaviours.params import BehaviourParams
from core.editions import second_edition_overrides
from core.sim.robot import KheperaParams

SEEDS = range(6)


def test_step_radii_of_a_circle_are_its_radius_and_of_a_line_infinite():
    angles = np.linspace(0.0, 1.0, 51)
    circle = np.stack([0.3 * np.sin(angles), 0.3 * (1 - np.cos(angles)), angles], axis=-1)
    line = np.stack([np.linspace(0, 1, 51), np.zeros(51), np.zeros(51)], axis=-1)
    poses = np.stack([circle, line], axis=1)  # (steps + 1, 2 obstacles, 3)
    radii = step_radii(poses)
    np.testing.assert_allclose(radii[::2], 0.3, rtol=1e-3)  # chord / angle of a 0.02 rad arc
    assert np.all(np.isinf(radii[1::2]))


def test_the_default_obstacle_path_curves_less_than_the_arena_is_wide():
    """Median radius at least the default arena's 1 m side: over a 0.5 m stretch such a path
    leaves the straight line by at most 3 cm."""
    radius = median_radius_m(BehaviourParams().grazing_bias_max, SEEDS)
    assert radius >= 1.0
    # The free path's radius is (L / 2) v / |bias| with |bias| ~ U(0, max): median 1.3 m.
    robot = KheperaParams()
    free = robot.wheel_base_m / 2 * BehaviourParams().grazing_speed / (0.004 / 2)
    assert free == pytest.approx(1.3, abs=1e-9) and radius <= free


def test_the_second_editions_obstacles_turned_on_a_ten_centimetre_radius():
    bias = second_edition_overrides()["behaviour"]["grazing_bias_max"]
    assert median_radius_m(bias, SEEDS) == pytest.approx(0.1, abs=0.02)
    assert not math.isclose(bias, BehaviourParams().grazing_bias_max)
