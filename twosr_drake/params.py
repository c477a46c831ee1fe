"""Typed parameters of the 2SR robot, with the defaults of reference_facts.

Every number a system or function uses lives here. The dataclasses load from YAML through
Drake's ``yaml_load_typed`` (unknown keys are rejected), so a lab can keep its own robot file
and override any field:

    params = load_params("my_robot.yaml")                 # a file
    params = load_params(data="robot: {lu_side_m: 0.047}")  # an inline override

Sources: paper sections 2-3 and the authors' public implementation (reference_facts sections
1-3). Angles in rad, lengths in m, curvatures in 1/m.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path
from typing import List

from twosr_drake.errors import ConfigError


@dc.dataclass
class CardioidParams:
    """One cardioid of the flexible-state rate law (paper eq. 2-4, Table 1).

    Args:
        r_m: radius of the two generating circles.
        phi_min_rad: rolling angle at the positive curvature limit.
        phi_max_rad: rolling angle at the negative curvature limit.
        x_offset_m: shift of the cardioid origin along the bridge axis in the public code
            (with it the cardioid traces the moving segment end). Kept for reference; the
            pose rows here come from the exact arc geometry instead.
    """

    r_m: float = 0.0
    phi_min_rad: float = 0.0
    phi_max_rad: float = 0.0
    x_offset_m: float = 0.0

    @property
    def delta_phi_rad(self) -> float:
        return self.phi_max_rad - self.phi_min_rad


def _default_cardioids() -> List[CardioidParams]:
    return [
        CardioidParams(r_m=0.021, phi_min_rad=2.42, phi_max_rad=3.87, x_offset_m=0.006),
        CardioidParams(r_m=0.049, phi_min_rad=2.19, phi_max_rad=4.09, x_offset_m=0.042),
        CardioidParams(r_m=0.043, phi_min_rad=1.73, phi_max_rad=4.56, x_offset_m=0.015),
    ]


@dc.dataclass
class ActuatorEfficiency:
    """Ratio of achieved to commanded velocity, for a digital twin of the real robot.

    The logged runs reached 0.42 (v_x), 0.54 (v_y), 0.59 (omega) of the commanded rigid
    velocities and 0.13-0.38 of the predicted curvature rates; the default 1.0 is the ideal
    kinematic model.

    Args:
        rigid: factors on [v_x, v_y, omega].
        soft: factors on [v1, v2].
    """

    rigid: List[float] = dc.field(default_factory=lambda: [1.0, 1.0, 1.0])
    soft: List[float] = dc.field(default_factory=lambda: [1.0, 1.0])


@dc.dataclass
class RobotParams:
    """Geometry, wheels and limits of one 2SR robot.

    Args:
        segment_length_m: length L of each variable-stiffness segment (77 mm in the code; the
            paper's 4 modules x 20 mm).
        connector_length_m: straight connector from a segment end to its LU.
        lu_side_m: LU side a (0.042 in the code the data were taken with; 47 mm in the paper).
        bridge_width_m: width of the cable chain, for the footprint (modules are 7 mm across).
        wheel_radius_m: omni-wheel radius r_w.
        wheel_speed_limit_rad_s: w_max used by the MPC constraint |w_i| <= w_max.
        wheel_speed_clip_rad_s: hard clip applied to commands sent to the LUs.
        robot_width_m: width used by the planner.
        cardioids: the three cardioids of Table 1 (index 0 is cardioid 1).
        head_wheels_m: wheel positions [w1, w2] in the head LU's own frame.
        tail_wheels_m: wheel positions [w1, w2] in the tail LU's own frame.
        drive_angle_offsets_rad: drive directions of [head w1, head w2, tail w1, tail w2]
            relative to the orientation of their LU.
        efficiency: actuator-efficiency factors of the simulated plant.
    """

    segment_length_m: float = 0.077
    connector_length_m: float = 0.032
    lu_side_m: float = 0.042
    bridge_width_m: float = 0.010
    wheel_radius_m: float = 0.010
    wheel_speed_limit_rad_s: float = 10.0
    wheel_speed_clip_rad_s: float = 15.0
    robot_width_m: float = 0.07
    cardioids: List[CardioidParams] = dc.field(default_factory=_default_cardioids)
    head_wheels_m: List[List[float]] = dc.field(
        default_factory=lambda: [[-0.0275, 0.0], [0.0105, -0.0275]])
    tail_wheels_m: List[List[float]] = dc.field(
        default_factory=lambda: [[0.0275, 0.0], [-0.0105, -0.027]])
    drive_angle_offsets_rad: List[float] = dc.field(
        default_factory=lambda: [math.pi / 2, math.pi, -math.pi / 2, math.pi])
    efficiency: ActuatorEfficiency = dc.field(default_factory=ActuatorEfficiency)

    @property
    def curvature_limit_per_m(self) -> float:
        """The cable chain allows at most pi/2 of bending per segment: |kappa| <= pi/(2L)."""
        return math.pi / (2.0 * self.segment_length_m)

    @property
    def tip_to_tip_m(self) -> float:
        """Length of the straight robot from the far edge of one LU to the other's."""
        return 2.0 * (self.segment_length_m + self.connector_length_m + self.lu_side_m)

    def validate(self, where: str = "robot") -> None:
        """Raise ConfigError naming the field when a value is not physical."""
        positive = ["segment_length_m", "connector_length_m", "lu_side_m", "bridge_width_m",
                    "wheel_radius_m", "wheel_speed_limit_rad_s", "wheel_speed_clip_rad_s",
                    "robot_width_m"]
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"{where}.{name}", f"must be a positive finite number, got {value!r}")
        if len(self.cardioids) != 3:
            raise ConfigError(f"{where}.cardioids", f"needs 3 cardioids, got {len(self.cardioids)}")
        for i, c in enumerate(self.cardioids):
            if not (c.r_m > 0 and c.delta_phi_rad > 0):
                raise ConfigError(f"{where}.cardioids[{i}]", "needs r_m > 0 and phi_max_rad > phi_min_rad")
            # rho = 2r(1 - cos(phi)) must stay away from 0 over the range, else K_n blows up.
            if min(1 - math.cos(c.phi_min_rad), 1 - math.cos(c.phi_max_rad)) <= 0.05 or (
                    c.phi_min_rad <= 0 or c.phi_max_rad >= 2 * math.pi):
                raise ConfigError(f"{where}.cardioids[{i}]",
                                  "the phi range must stay inside (0, 2 pi) away from the cusp")
        for name, n in (("head_wheels_m", 2), ("tail_wheels_m", 2)):
            rows = getattr(self, name)
            if len(rows) != n or any(len(r) != 2 for r in rows):
                raise ConfigError(f"{where}.{name}", "needs two [x, y] wheel positions")
        if len(self.drive_angle_offsets_rad) != 4:
            raise ConfigError(f"{where}.drive_angle_offsets_rad", "needs 4 angles")
        if len(self.efficiency.rigid) != 3 or len(self.efficiency.soft) != 2:
            raise ConfigError(f"{where}.efficiency", "needs 3 rigid and 2 soft factors")
        if self.wheel_speed_clip_rad_s < self.wheel_speed_limit_rad_s:
            raise ConfigError(f"{where}.wheel_speed_clip_rad_s", "must be >= wheel_speed_limit_rad_s")


@dc.dataclass
class PlanningParams:
    """VMMP planner settings (paper section 4, reference_facts section 6).

    Args:
        obstacle_inflation_m: obstacles are grown by this much before the Voronoi analysis
            (0.02 m in the experiments).
        safety_margin_m: delta in the clearance threshold tau = a + delta (Lemma 1).
        edge_samples: k, clearance samples per Voronoi edge (Lemma 1).
        merge_angle_deg: beta_max, adjacent sections closer than this in direction merge
            (eq. 18).
        zigzag_angle_deg: Delta beta_max of the zigzag test (eq. 19).
        section_split_deg: direction change that starts a new straight section.
        rear_sample_spacing_m: spacing of the rear control point's samples along its path.
        fit_weights: (w_m, w_f, w_r) of eq. 20 for the middle, front and rear points.
        fit_lambda_theta: lambda_theta of eq. 20.
        fit_lambda_kappa: lambda_kappa of eq. 20.
        fit_smoothness_diag: diagonal of W in eq. 20 (per unit squared of x, y, theta, k1, k2).
        fit_position_bound_m: |x, y - S_m(n)| bound of the fit.
        fit_heading_bound_rad: |theta - gamma_n| bound of the fit.
        key_curvature_eta_per_m: eta, curvature extrema count only where |kappa| > eta (eq. 21).
        key_flat_epsilon_per_m: epsilon, mean |dkappa/dn| below which a region is flat (eq. 22).
        key_flat_min_samples: minimum length of a flat region, in samples.
        key_min_distance_m: d_min of the proximity filter (eq. 23).
    """

    obstacle_inflation_m: float = 0.02
    safety_margin_m: float = 0.005
    edge_samples: int = 10
    merge_angle_deg: float = 15.0
    zigzag_angle_deg: float = 15.0
    section_split_deg: float = 2.0
    rear_sample_spacing_m: float = 0.02
    fit_weights: List[float] = dc.field(default_factory=lambda: [5.0, 1.0, 1.0])
    fit_lambda_theta: float = 0.001
    fit_lambda_kappa: float = 0.005
    fit_smoothness_diag: List[float] = dc.field(default_factory=lambda: [
        0.01 / 0.06**2, 0.01 / 0.06**2, 0.01 / math.pi**2, 0.01 / 40.8**2, 0.01 / 40.8**2])
    fit_position_bound_m: float = 0.03
    fit_heading_bound_rad: float = math.pi / 2
    key_curvature_eta_per_m: float = 5.0
    key_flat_epsilon_per_m: float = 0.5
    key_flat_min_samples: int = 5
    key_min_distance_m: float = 0.08

    def validate(self, where: str = "planning") -> None:
        for name in ("obstacle_inflation_m", "safety_margin_m", "fit_lambda_theta",
                     "fit_lambda_kappa", "key_curvature_eta_per_m", "key_flat_epsilon_per_m",
                     "key_min_distance_m"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{where}.{name}", "must be >= 0")
        for name in ("rear_sample_spacing_m", "fit_position_bound_m", "fit_heading_bound_rad",
                     "merge_angle_deg", "zigzag_angle_deg", "section_split_deg"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{where}.{name}", "must be > 0")
        if self.edge_samples < 2:
            raise ConfigError(f"{where}.edge_samples", "needs at least 2 samples per edge")
        if len(self.fit_weights) != 3 or min(self.fit_weights) < 0:
            raise ConfigError(f"{where}.fit_weights", "needs 3 non-negative weights (w_m, w_f, w_r)")
        if len(self.fit_smoothness_diag) != 5 or min(self.fit_smoothness_diag) <= 0:
            raise ConfigError(f"{where}.fit_smoothness_diag", "needs 5 positive entries")
        if self.key_flat_min_samples < 2:
            raise ConfigError(f"{where}.key_flat_min_samples", "must be >= 2")


@dc.dataclass
class Params:
    """All parameters of the project, one section per room.

    Args:
        robot: geometry, wheels and limits.
        planning: VMMP planner settings.
    """

    robot: RobotParams = dc.field(default_factory=RobotParams)
    planning: PlanningParams = dc.field(default_factory=PlanningParams)

    def validate(self) -> None:
        self.robot.validate("robot")
        self.planning.validate("planning")


def load_params(filename: str | Path | None = None, *, data: str | None = None,
                defaults: Params | None = None) -> Params:
    """Load parameters from a YAML file and/or an inline YAML string on top of defaults.

    Raises ConfigError naming the file, the field and the reason.
    """
    from twosr_drake.yaml_io import load_typed

    result = defaults if defaults is not None else Params()
    if filename is not None:
        result = load_typed(Params, filename=filename, defaults=result)
    if data is not None:
        result = load_typed(Params, data=data, defaults=result)
    try:
        result.validate()
    except ConfigError as e:
        raise e.with_source(str(filename) if filename is not None else "<inline>") from None
    return result
