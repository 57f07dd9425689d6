"""Tunable constants of the behaviours, validated, and packed for the compiled kernels.

The paper names most of these constants without values; docs/MODEL.md gives each choice.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import ConfigDict, Field, model_validator

from core.fields import SpecModel

# Indices into the packed vector read by core.behaviours.kernels.
WANDER_SPEED = 0
RUN_MIN_S = 1
RUN_MAX_S = 2
TURN_SPEED = 3
NOMINAL_TURN_RATE = 4  # rad/s of in-place rotation at TURN_SPEED, filled in by pack()
AVOID_THRESHOLD = 5
RECEDE_THRESHOLD = 6
GRAZING_SPEED = 7
GRAZING_BIAS_MAX = 8
GRAZING_BIAS_CHANGE_PROBABILITY = 9
GRAZING_THRESHOLD = 10
GRAZING_FORWARD = 11
GRAZING_TURN = 12
CHARGE_EXPONENTIAL_RATE = 13
CHARGE_LINEAR_RATE = 14
CHARGE_DELAY_STEPS = 15
SCOUT_SPEED = 16
SEEK_C1 = 17
SEEK_C2 = 18
DRUNKARD_CUMULATIVE = 19  # 1.0: B1.2's phase clock runs on across activations
N_PARAMS = 20


class BehaviourParams(SpecModel):
    """Wheel speeds normalised to [-1, 1]; rates per second; thresholds on readings in [0, 1]."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    wander_speed: float = Field(default=0.3, ge=0.0, le=1.0)
    drunkard_run_min_s: float = Field(default=0.5, gt=0.0, le=60.0)
    drunkard_run_max_s: float = Field(default=2.0, gt=0.0, le=60.0)
    drunkard_clock: Literal["cumulative", "per_activation"] = Field(
        default="cumulative",
        description="B1.2's runs and turns are timed by the time spent in B1.2 so far "
        "(cumulative) or by the time since its last activation, each activation starting a "
        "new run (per_activation, first edition)",
    )
    turn_speed: float = Field(default=0.3, gt=0.0, le=1.0)
    avoid_threshold: float = Field(default=0.05, ge=0.0, le=1.0)
    recede_threshold: float = Field(default=0.3, ge=0.0, le=1.0)
    grazing_speed: float = Field(default=0.1, ge=0.0, le=1.0)
    grazing_bias_max: float = Field(
        default=0.004,
        ge=0.0,
        le=0.5,
        description="B2.3 (the moving obstacles): the wheels run at grazing_speed -/+ a bias "
        "redrawn U(-max, max), a path of radius (wheel base / 2) grazing_speed / |bias|; "
        "0.004 gives a median radius of 1.3 m, a slightly curved path (third edition; 0.05, "
        "a median radius of 10 cm, first and second editions)",
    )
    grazing_bias_change_probability: float = Field(default=0.02, ge=0.0, le=1.0)
    grazing_threshold: float = Field(default=0.02, ge=0.0, le=1.0)
    grazing_forward: float = Field(default=0.05, ge=0.0, le=1.0)
    grazing_turn: float = Field(default=0.35, ge=0.0, le=1.0)
    charge_exponential_rate_per_s: float = Field(default=0.5, gt=0.0, le=10.0)
    charge_linear_rate_per_s: float = Field(default=0.25, gt=0.0, le=10.0)
    charge_delay_steps: int = Field(default=10, ge=0, le=10_000)
    scout_speed: float = Field(default=0.3, gt=0.0, le=1.0)
    seek_c1_rad_s: float = Field(default=2.0, gt=0.0, le=100.0)
    seek_c2_rad_s: float = Field(default=1.0, gt=0.0, le=100.0)

    @model_validator(mode="after")
    def _run_range_ordered(self) -> BehaviourParams:
        if self.drunkard_run_min_s > self.drunkard_run_max_s:
            raise ValueError(
                f"drunkard_run_min_s={self.drunkard_run_min_s} exceeds "
                f"drunkard_run_max_s={self.drunkard_run_max_s}; swap them"
            )
        return self

    def pack(self, top_speed_m_s: float, wheel_base_m: float) -> np.ndarray:
        """The float64 vector the kernels read; needs the robot's geometry for turn timing."""
        out = np.zeros(N_PARAMS)
        out[WANDER_SPEED] = self.wander_speed
        out[RUN_MIN_S] = self.drunkard_run_min_s
        out[RUN_MAX_S] = self.drunkard_run_max_s
        out[TURN_SPEED] = self.turn_speed
        out[NOMINAL_TURN_RATE] = 2.0 * self.turn_speed * top_speed_m_s / wheel_base_m
        out[AVOID_THRESHOLD] = self.avoid_threshold
        out[RECEDE_THRESHOLD] = self.recede_threshold
        out[GRAZING_SPEED] = self.grazing_speed
        out[GRAZING_BIAS_MAX] = self.grazing_bias_max
        out[GRAZING_BIAS_CHANGE_PROBABILITY] = self.grazing_bias_change_probability
        out[GRAZING_THRESHOLD] = self.grazing_threshold
        out[GRAZING_FORWARD] = self.grazing_forward
        out[GRAZING_TURN] = self.grazing_turn
        out[CHARGE_EXPONENTIAL_RATE] = self.charge_exponential_rate_per_s
        out[CHARGE_LINEAR_RATE] = self.charge_linear_rate_per_s
        out[CHARGE_DELAY_STEPS] = self.charge_delay_steps
        out[SCOUT_SPEED] = self.scout_speed
        out[SEEK_C1] = self.seek_c1_rad_s
        out[SEEK_C2] = self.seek_c2_rad_s
        out[DRUNKARD_CUMULATIVE] = 1.0 if self.drunkard_clock == "cumulative" else 0.0
        return out
