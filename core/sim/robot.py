"""The simulated Khepera I: geometry, drive constants and IR sensor layout (paper Sect. III-A).

Every physical constant is in SI units; `docs/MODEL.md` gives each value's source or reason.
`KheperaParams.drive_vector()` packs the derived constants into the flat float64 array that the
compiled kernels read (see `DRIVE_*` indices).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# Player's Khepera IR poses: (x mm, y mm, heading deg) in the robot frame, x forward, y left.
KHEPERA_IR_POSES_MM_DEG: tuple[tuple[float, float, float], ...] = (
    (10.0, 24.0, 90.0),
    (19.0, 17.0, 45.0),
    (25.0, 6.0, 0.0),
    (25.0, -6.0, 0.0),
    (19.0, -17.0, -45.0),
    (10.0, -24.0, -90.0),
    (-24.0, -10.0, 180.0),
    (-24.0, 10.0, 180.0),
)

# Indices into the drive vector read by `core.sim.drive.drive_step`.
DRIVE_DT = 0
DRIVE_HALF_WHEEL_BASE = 1
DRIVE_WHEEL_RADIUS = 2
DRIVE_KP = 3
DRIVE_KI = 4
DRIVE_DECAY_V = 5  # exp(-a_v dt)
DRIVE_GAIN_V = 6  # g_v / a_v: steady-state v per unit of (u_L + u_R)
DRIVE_MEAN_V = 7  # (1 - exp(-a_v dt)) / (a_v dt): mean-over-step weight of the transient
DRIVE_DECAY_W = 8
DRIVE_GAIN_W = 9
DRIVE_MEAN_W = 10
DRIVE_REF_SCALE = 11  # rad/s of wheel speed per unit of normalised reference
DRIVE_VECTOR_LENGTH = 12


@dataclass(frozen=True)
class KheperaParams:
    """Khepera I body, drive and sensors; defaults give a ~100 ms speed step response."""

    body_radius_m: float = 0.0275
    wheel_radius_m: float = 0.0075
    wheel_base_m: float = 0.052
    mass_kg: float = 0.07
    top_speed_m_s: float = 1.0
    linear_friction_n_s_m: float = 0.05
    angular_friction_n_m_s: float = 1e-5
    motor_torque_constant_n_m_a: float = 7.0e-3
    motor_back_emf_a_s: float = 7.03e-3
    motor_resistance_ohm: float = 5.0
    controller_kp: float = -0.016
    controller_ki: float = -0.6
    sensor_range_m: float = 0.05
    sensor_aperture_rad: float = math.radians(45.0)
    sensor_rays: int = 5
    sensor_poses_mm_deg: tuple[tuple[float, float, float], ...] = field(
        default=KHEPERA_IR_POSES_MM_DEG
    )

    @property
    def moment_of_inertia_kg_m2(self) -> float:
        """A uniform disc of the body's mass and radius."""
        return self.mass_kg * self.body_radius_m**2 / 2.0

    @property
    def force_scale_a(self) -> float:
        """A in eq. (1): wheel torque to body force, 1 / wheel radius."""
        return 1.0 / self.wheel_radius_m

    @property
    def torque_scale_b(self) -> float:
        """B in eq. (2): wheel torque to body torque, half the wheel base / wheel radius."""
        return self.wheel_base_m / (2.0 * self.wheel_radius_m)

    @property
    def n_sensors(self) -> int:
        return len(self.sensor_poses_mm_deg)

    def linear_pole_per_s(self) -> float:
        """a_v: the open-loop decay rate of the curvilinear speed, eq. (1) with eq. (3)."""
        k = self.motor_torque_constant_n_m_a * self.motor_back_emf_a_s
        return (
            self.linear_friction_n_s_m + 2.0 * self.force_scale_a * k / self.wheel_radius_m
        ) / self.mass_kg

    def angular_pole_per_s(self) -> float:
        """a_w: the open-loop decay rate of the rotational speed, eq. (2) with eq. (3)."""
        k = self.motor_torque_constant_n_m_a * self.motor_back_emf_a_s
        lever = self.wheel_base_m / self.wheel_radius_m
        return (
            self.angular_friction_n_m_s + self.torque_scale_b * k * lever
        ) / self.moment_of_inertia_kg_m2

    def drive_vector(self, dt_s: float) -> np.ndarray:
        """Constants of the exact zero-order-hold solution of eqs. (1)-(3) over one step."""
        km_over_r = self.motor_torque_constant_n_m_a / self.motor_resistance_ohm
        a_v = self.linear_pole_per_s()
        a_w = self.angular_pole_per_s()
        g_v = self.force_scale_a * km_over_r / self.mass_kg
        g_w = self.torque_scale_b * km_over_r / self.moment_of_inertia_kg_m2
        out = np.zeros(DRIVE_VECTOR_LENGTH)
        out[DRIVE_DT] = dt_s
        out[DRIVE_HALF_WHEEL_BASE] = self.wheel_base_m / 2.0
        out[DRIVE_WHEEL_RADIUS] = self.wheel_radius_m
        out[DRIVE_KP] = self.controller_kp
        out[DRIVE_KI] = self.controller_ki
        out[DRIVE_DECAY_V] = math.exp(-a_v * dt_s)
        out[DRIVE_GAIN_V] = g_v / a_v
        out[DRIVE_MEAN_V] = -math.expm1(-a_v * dt_s) / (a_v * dt_s)
        out[DRIVE_DECAY_W] = math.exp(-a_w * dt_s)
        out[DRIVE_GAIN_W] = g_w / a_w
        out[DRIVE_MEAN_W] = -math.expm1(-a_w * dt_s) / (a_w * dt_s)
        out[DRIVE_REF_SCALE] = self.top_speed_m_s / self.wheel_radius_m
        return out

    def sensor_array(self) -> np.ndarray:
        """Sensor poses as float64 (n_sensors, 3): x_m, y_m, heading_rad in the robot frame."""
        poses = np.array(self.sensor_poses_mm_deg, dtype=np.float64)
        return np.column_stack(
            [poses[:, 0] / 1000.0, poses[:, 1] / 1000.0, np.radians(poses[:, 2])]
        )

    def ray_offsets_rad(self) -> np.ndarray:
        """Centre angles of the equal angular parts a sensor's aperture is divided into."""
        k = self.sensor_rays
        width = self.sensor_aperture_rad / k
        return (np.arange(k) + 0.5) * width - self.sensor_aperture_rad / 2.0

    def sensor_reach_m(self) -> float:
        """Farthest distance from the body centre at which any sensor can see anything."""
        poses = self.sensor_array()
        offset = float(np.max(np.hypot(poses[:, 0], poses[:, 1])))
        return offset + self.sensor_range_m / math.cos(self.sensor_aperture_rad / 2.0)
