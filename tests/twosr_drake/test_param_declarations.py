"""Every parameter field is declared once (twosr_drake.bounds.param): a unit, a bound and a
description beside its default, and the BOUNDS tables and docstrings built from them."""

from __future__ import annotations

import dataclasses as dc
import math
import typing

import pytest

from twosr_drake import params as params_module
from twosr_drake.bounds import (
    ANGLE_DEG,
    DISTANCE,
    DURATION,
    FLOOR_HALF_SIZE_M,
    FRACTION,
    MAX_ACCELERATION,
    MAX_AGENT_ID,
    MAX_ANGULAR_SPEED_RAD_S,
    MAX_CALIBRATION_RUNS,
    MAX_CONDUCTANCE_W_PER_K,
    MAX_CONTACT_STIFFNESS_N_PER_M,
    MAX_CURVATURE_INPUT_PER_M,
    MAX_DRAG_N_S_PER_M,
    MAX_EDGE_SAMPLES,
    MAX_FORCE_N,
    MAX_FOURIER_ORDER,
    MAX_FRICTION,
    MAX_HEATER_MODULES,
    MAX_HORIZON_STEPS,
    MAX_LATENT_HEAT_J,
    MAX_LINEAR_SPEED_M_S,
    MAX_OBJECT_MASS_KG,
    MAX_PATH_CHARS,
    MAX_PERIOD_S,
    MAX_PLANNER_ITERATIONS,
    MAX_RESISTANCE_OHM,
    MAX_ROBOT_DIMENSION_M,
    MAX_SAMPLE_COUNT,
    MAX_SEARCH_WIDTH,
    MAX_SEED,
    MAX_SOLVER_ITERATIONS,
    MAX_SUPPLY_VOLTAGE_V,
    MAX_THERMAL_CAPACITY_J_PER_K,
    MAX_WEIGHT,
    MAX_WHEEL_SPEED_RAD_S,
    MIN_CONTROL_PERIOD_S,
    MIN_PLANT_TIME_STEP_S,
    MIN_TOLERANCE_M,
    MIN_VORONOI_CURVE_STEP_M,
    MIN_VORONOI_RESOLUTION_M,
    MIN_WAYPOINT_STEP_PER_M,
    MIN_WAYPOINT_STEP_RAD,
    PERIOD,
    TEMPERATURE,
    TEMPERATURE_RANGE_DEGC,
    WEIGHT,
    Bound,
    ListBound,
    describe,
    non_negative,
    one_of,
    positive,
    symmetric,
    text,
    vector,
    vectors,
)
from twosr_drake.params import LENGTH, SPACING, TEMPERATURE_DIFFERENCE, Params

# The hand-written BOUNDS tables of params.py before the fields were declared once (issue 18),
# copied verbatim: the tables built from the declarations must equal them.
HAND_WRITTEN_BOUNDS = {
    "CardioidParams": {
        "r_m": LENGTH,
        "phi_min_rad": Bound(0.0, 2 * math.pi),
        "phi_max_rad": Bound(0.0, 2 * math.pi),
        "x_offset_m": symmetric(MAX_ROBOT_DIMENSION_M),
    },
    "ActuatorEfficiency": {
        "rigid": vectors(FRACTION, 3),
        "soft": vectors(FRACTION, 2),
    },
    "RobotParams": {
        "segment_length_m": LENGTH,
        "connector_length_m": LENGTH,
        "lu_side_m": LENGTH,
        "bridge_width_m": LENGTH,
        "wheel_radius_m": LENGTH,
        "wheel_thickness_m": LENGTH,
        "wheel_speed_limit_rad_s": positive(MAX_WHEEL_SPEED_RAD_S),
        "wheel_speed_clip_rad_s": positive(MAX_WHEEL_SPEED_RAD_S),
        "robot_width_m": LENGTH,
        "cardioids": ListBound(size=3),
        "head_wheels_m": ListBound(vectors(symmetric(MAX_ROBOT_DIMENSION_M), 2), size=2),
        "tail_wheels_m": ListBound(vectors(symmetric(MAX_ROBOT_DIMENSION_M), 2), size=2),
        "drive_angle_offsets_rad": vectors(symmetric(2 * math.pi), 4),
    },
    "VoronoiParams": {
        "obstacle_inflation_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "resolution_m": Bound(MIN_VORONOI_RESOLUTION_M, 0.01),
        "curve_step_m": Bound(MIN_VORONOI_CURVE_STEP_M, MAX_ROBOT_DIMENSION_M),
    },
    "TraversableParams": {
        "safety_margin_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "edge_samples": Bound(2, MAX_EDGE_SAMPLES),
        "trim_tolerance_m": Bound(MIN_TOLERANCE_M, MAX_ROBOT_DIMENSION_M),
    },
    "RouteParams": {
        "merge_angle_deg": ANGLE_DEG,
        "zigzag_angle_deg": ANGLE_DEG,
        "section_split_deg": ANGLE_DEG,
        "rear_sample_spacing_m": SPACING,
        "front_tie_ratio": FRACTION,
        "entry_max_turn_deg": ANGLE_DEG,
        "corner_radius_m": LENGTH,
        "corner_simplify_tolerance_m": Bound(MIN_TOLERANCE_M, MAX_ROBOT_DIMENSION_M),
        "leave_search_robot_lengths": positive(MAX_SEARCH_WIDTH),
    },
    "FitParams": {
        "weights": vectors(WEIGHT, 3),
        "lambda_theta": WEIGHT,
        "lambda_kappa": WEIGHT,
        "smoothness_diag": vectors(positive(MAX_WEIGHT), 5),
        "position_bound_m": LENGTH,
        "heading_bound_rad": positive(math.pi),
        "smoothing_position_m": LENGTH,
        "smoothing_heading_rad": positive(math.pi),
        "smoothing_curvature_per_m": positive(MAX_CURVATURE_INPUT_PER_M),
        "max_iterations": Bound(1, MAX_SOLVER_ITERATIONS),
        "tolerance": positive(1.0),
        "solver": one_of("slsqp", "snopt"),
        "residual_limit_m": LENGTH,
    },
    "KeyConfigParams": {
        "curvature_eta_per_m": non_negative(MAX_CURVATURE_INPUT_PER_M),
        "flat_epsilon_per_m": non_negative(MAX_CURVATURE_INPUT_PER_M),
        "flat_min_samples": Bound(2, MAX_SAMPLE_COUNT),
        "min_distance_m": DISTANCE,
    },
    "WaypointParams": {
        "step_m": SPACING,
        "step_rad": Bound(MIN_WAYPOINT_STEP_RAD, math.pi),
        "step_per_m": Bound(MIN_WAYPOINT_STEP_PER_M, MAX_CURVATURE_INPUT_PER_M),
    },
    "MarginParams": {
        "safety_allowance_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "envelope_fractions": ListBound(item=FRACTION, max_items=MAX_SEARCH_WIDTH),
        "ompl_iterations": Bound(1, MAX_PLANNER_ITERATIONS),
        "time_ratio": non_negative(100.0),
    },
    "ExecutionParams": {
        "reshape_swing": FRACTION,
        "clearance_cap_m": LENGTH,
        "check_step_m": SPACING,
        "duration_margin": Bound(1.0, 100.0),
    },
    "RigidParams": {
        "corridor_iterations": Bound(0, MAX_PLANNER_ITERATIONS),
        "free_iterations": Bound(1, MAX_PLANNER_ITERATIONS),
        "ompl_range_m": LENGTH,
        "ompl_seed": Bound(0, MAX_SEED),
        "corridor_half_width_m": LENGTH,
        "push_rounds": Bound(0, MAX_SEARCH_WIDTH),
        "push_step_m": SPACING,
        "push_target_m": non_negative(MAX_ROBOT_DIMENSION_M),
    },
    "SearchParams": {
        "max_anchors": Bound(1, MAX_SEARCH_WIDTH),
        "max_shapes": Bound(1, MAX_SEARCH_WIDTH),
        "ompl_neighbours": Bound(1, MAX_SEARCH_WIDTH),
        "suboptimality": non_negative(100.0),
        "max_ompl_iterations": Bound(1, MAX_PLANNER_ITERATIONS),
    },
    "PassageParams": {
        "anchor_step_m": SPACING,
        "max_radius_m": DISTANCE,
        "station_reach_m": DISTANCE,
        "station_headings": Bound(1, MAX_SEARCH_WIDTH),
        "entry_reach_m": DISTANCE,
        "entry_turn_rad": Bound(0.0, math.pi),
        "retreat_directions": Bound(1, MAX_SEARCH_WIDTH),
    },
    "TrajectorySourceParams": {
        "update_period_s": PERIOD,
        "settle_s": DURATION,
    },
    "PlanningParams": {},
    "SegmentThermalParams": {
        "heat_capacity_J_per_K": positive(MAX_THERMAL_CAPACITY_J_PER_K),
        "latent_heat_J": positive(MAX_LATENT_HEAT_J),
        "loss_conductance_W_per_K": positive(MAX_CONDUCTANCE_W_PER_K),
        "sensor_time_constant_s": DURATION,
    },
    "ThermalParams": {
        "segments": ListBound(size=2),
        "ambient_degC": TEMPERATURE,
        "melting_point_degC": TEMPERATURE,
        "supply_voltage_V": positive(MAX_SUPPLY_VOLTAGE_V),
        "heater_module_resistance_ohm": positive(MAX_RESISTANCE_OHM),
        "heater_modules": Bound(1, MAX_HEATER_MODULES),
        "flexible_liquid_fraction": FRACTION,
        "rigid_liquid_fraction": FRACTION,
    },
    "StiffnessFSMParams": {
        "control_period_s": PERIOD,
        "melt_threshold_degC": TEMPERATURE,
        "solidify_threshold_degC": TEMPERATURE,
        "hold_setpoint_degC": TEMPERATURE,
        "thermostat_gain_per_K": positive(1e3),
        "melt_duty": positive(1.0),
        "max_temperature_degC": TEMPERATURE,
        "sensor_min_degC": TEMPERATURE,
        "sensor_max_degC": TEMPERATURE,
        "melt_timeout_s": DURATION,
        "solidify_timeout_s": DURATION,
        "observer_gain_per_s": non_negative(1.0 / MIN_CONTROL_PERIOD_S),
        "observer_residual_bound_K": TEMPERATURE_DIFFERENCE,
        "observer_gate_K": TEMPERATURE_DIFFERENCE,
        "observer_substep_s": PERIOD,
        "stuck_rise_K": TEMPERATURE_DIFFERENCE,
        "melt_max_heating_s": DURATION,
        "flexible_max_full_heating_s": DURATION,
        "flexible_max_unheated_s": DURATION,
        "still_band_K": TEMPERATURE_DIFFERENCE,
        "still_window_s": DURATION,
        "model_error_fraction": Bound(0.0, 0.5),
        "ambient_error_K": non_negative(TEMPERATURE_RANGE_DEGC[1] - TEMPERATURE_RANGE_DEGC[0]),
        "sensor_resolution_K": TEMPERATURE_DIFFERENCE,
        "telemetry_jitter_s": non_negative(MAX_PERIOD_S),
    },
    "ControlParams": {
        "horizon_steps": Bound(1, MAX_HORIZON_STEPS),
        "horizon_dt_s": PERIOD,
        "control_period_s": PERIOD,
        "solver": one_of("osqp", "snopt"),
        "linearization": one_of("trajectory", "initial"),
        "rigid_state_weights": vectors(WEIGHT, 5),
        "rigid_input_weights": vectors(positive(MAX_WEIGHT), 3),
        "soft_state_weights": vectors(WEIGHT, 5),
        "soft_input_weights": vectors(positive(MAX_WEIGHT), 2),
        "rigid_velocity_limits": vector(
            positive(MAX_LINEAR_SPEED_M_S),
            positive(MAX_LINEAR_SPEED_M_S),
            positive(MAX_ANGULAR_SPEED_RAD_S),
        ),
        "soft_velocity_limit_m_s": positive(MAX_LINEAR_SPEED_M_S),
        "rigid_rate_limits": vectors(positive(MAX_ACCELERATION), 3),
        "soft_rate_limit_m_s2": positive(MAX_ACCELERATION),
        "wheel_speed_margin": Bound(0.0, 0.99),
        "snopt_major_iterations": Bound(1, MAX_SOLVER_ITERATIONS),
        "dkappa_min_per_m": positive(MAX_CURVATURE_INPUT_PER_M),
        "shape_tolerance_per_m": positive(MAX_CURVATURE_INPUT_PER_M),
        "shape_stall_s": DURATION,
        "shape_progress_per_m": positive(MAX_CURVATURE_INPUT_PER_M),
        "position_tolerance_m": LENGTH,
        "angle_tolerance_rad": positive(math.pi),
        "min_tolerance_fraction": Bound(0.01, 1.0),
        "min_speed_fraction": Bound(0.01, 1.0),
        "curvature_measurement_std_per_m": non_negative(MAX_CURVATURE_INPUT_PER_M),
        "shape_strategy": one_of("sequential", "pipelined", "simultaneous", "auto"),
    },
    "HardwareParams": {
        "serial_port": text(MAX_PATH_CHARS),
        "baudrate": Bound(300, 4_000_000),
        "framing": one_of("legacy", "checked"),
        "agent_id": Bound(0, MAX_AGENT_ID),
        "control_period_s": PERIOD,
        "link_timeout_s": DURATION,
        "mocap_timeout_s": DURATION,
        "write_timeout_s": DURATION,
        "mocap_spline_samples": Bound(3, MAX_SAMPLE_COUNT),
        "mocap_min_bridge_markers": Bound(4, MAX_SAMPLE_COUNT),
        "watchdog_timeout_s": DURATION,
        "update_offset_s": positive(1.0),
        "mocap_speed_margin": positive(100.0),
        "mocap_jump_tolerance_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "mocap_jump_tolerance_rad": non_negative(2 * math.pi),
        "natnet_head_body_id": Bound(0, 2**31 - 1),
        "natnet_object_body_id": Bound(0, 2**31 - 1),
        "natnet_bridge_markers": Bound(4, MAX_SAMPLE_COUNT),
        "mocap_fit_iterations": Bound(1, 1000),
        "mocap_fit_tolerance_m": positive(0.01),
    },
    "AnimationParams": {
        "frames_per_second": positive(120.0),
        "links_per_segment": Bound(1, 100),
        "body_height_m": LENGTH,
        "obstacle_height_m": LENGTH,
        "line_lift_m": LENGTH,
        "camera_height_m": positive(2 * FLOOR_HALF_SIZE_M),
        "view_margin_m": DISTANCE,
        "still_tolerance": non_negative(1.0),
        "motion_speed": positive(1000.0),
        "wait_speed": positive(1000.0),
        "wait_min_s": DURATION,
        "lu_rgba": vectors(FRACTION, 4),
        "wheel_rgba": vectors(FRACTION, 4),
        "rigid_rgba": vectors(FRACTION, 4),
        "soft_rgba": vectors(FRACTION, 4),
        "obstacle_rgba": vectors(FRACTION, 4),
        "manipulandum_rgba": vectors(FRACTION, 4),
        "goal_rgba": vectors(FRACTION, 4),
        "workspace_rgba": vectors(FRACTION, 4),
        "plan_rgba": vectors(FRACTION, 4),
    },
    "ObjectParams": {
        "mass_kg": positive(MAX_OBJECT_MASS_KG),
        "height_m": LENGTH,
        "caster_drag_n_s_per_m": non_negative(MAX_DRAG_N_S_PER_M),
        "caster_radius_m": LENGTH,
        "robot_friction": non_negative(MAX_FRICTION),
        "obstacle_friction": non_negative(MAX_FRICTION),
        "contact_stiffness_n_per_m": positive(MAX_CONTACT_STIFFNESS_N_PER_M),
        "contact_relaxation_time_s": positive(1.0),
        "time_step_s": Bound(MIN_PLANT_TIME_STEP_S, MAX_PERIOD_S),
        "update_period_s": PERIOD,
        "robot_body_mass_kg": positive(1e6),
        "robot_height_m": LENGTH,
        "bridge_links_per_segment": Bound(1, 100),
        "wake_margin_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "rest_speed_m_s": non_negative(MAX_LINEAR_SPEED_M_S),
    },
    "GraspParams": {
        "fourier_order": Bound(1, MAX_FOURIER_ORDER),
        "grasp_point_samples": Bound(8, MAX_SAMPLE_COUNT),
        "arc_curvature_samples": Bound(2, MAX_SAMPLE_COUNT),
        "curvature_relaxation_per_m": non_negative(MAX_CURVATURE_INPUT_PER_M),
        "final_contact_offset_m": LENGTH,
        "pregrasp_offset_m": LENGTH,
        "approach_offset_m": LENGTH,
        "tangent_offset_m": symmetric(MAX_ROBOT_DIMENSION_M),
        "final_contact_tolerance_m": LENGTH,
        "contact_force_threshold_n": positive(MAX_FORCE_N),
        "reshape_clearance_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "approach_backoff_step_m": SPACING,
        "approach_max_offset_m": LENGTH,
    },
    "TransportParams": {
        "path_samples": Bound(3, MAX_SAMPLE_COUNT),
        "horizon_steps": Bound(1, MAX_HORIZON_STEPS),
        "horizon_dt_s": PERIOD,
        "control_period_s": PERIOD,
        "lookahead_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "state_weights": vectors(WEIGHT, 3),
        "terminal_weights": vectors(WEIGHT, 3),
        "input_weights": vectors(positive(MAX_WEIGHT), 3),
        "rate_weights": vectors(WEIGHT, 3),
        "goal_tolerance_m": LENGTH,
    },
    "TrackingEnvelopeParams": {
        "position_moving_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "heading_moving_rad": non_negative(math.pi),
        "curvature_moving_per_m": non_negative(MAX_CURVATURE_INPUT_PER_M),
        "position_rest_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "heading_rest_rad": non_negative(math.pi),
        "curvature_rest_per_m": non_negative(MAX_CURVATURE_INPUT_PER_M),
    },
    "CalibrationParams": {
        "runs": ListBound(item=text(MAX_PATH_CHARS), max_items=MAX_CALIBRATION_RUNS),
        "rigid_gains": vectors(positive(1.0), 3),
        "soft_gains": vectors(positive(1.0), 2),
        "mocap_position_std_m": non_negative(MAX_ROBOT_DIMENSION_M),
        "mocap_heading_std_rad": non_negative(math.pi),
        "mocap_curvature_std_per_m": non_negative(MAX_CURVATURE_INPUT_PER_M),
    },
    "Params": {},
}

# A unit the name's suffix spells (issue 18: units in names) must be the declared unit.
SUFFIX_UNITS = [
    ("_J_per_K", "J/K"),
    ("_W_per_K", "W/K"),
    ("_N_s_per_m", "N s/m"),
    ("_N_per_m", "N/m"),
    ("_per_K", "1/K"),
    ("_per_s", "1/s"),
    ("_per_m", "1/m"),
    ("_m_s2", "m/s^2"),
    ("_rad_s", "rad/s"),
    ("_m_s", "m/s"),
    ("_degC", "degC"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_ohm", "ohm"),
    ("_kg", "kg"),
    ("_K", "K"),
    ("_V", "V"),
    ("_J", "J"),
    ("_m", "m"),
    ("_s", "s"),
    ("_n", "N"),
]


def _parameter_classes(cls=Params, seen=None) -> list:
    seen = [] if seen is None else seen
    if cls in seen:
        return seen
    seen.append(cls)
    hints = typing.get_type_hints(cls)
    for field in dc.fields(cls):
        stack = [hints[field.name]]
        while stack:
            t = stack.pop()
            stack.extend(typing.get_args(t))
            if dc.is_dataclass(t):
                _parameter_classes(t, seen)
    return seen


CLASSES = _parameter_classes()


def test_the_hand_written_tables_cover_every_parameter_class():
    assert {c.__name__ for c in CLASSES} == set(HAND_WRITTEN_BOUNDS)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_field_declares_a_unit_a_bound_and_a_description(cls):
    hints = typing.get_type_hints(cls)
    for field in dc.fields(cls):
        meta, hint = field.metadata, hints[field.name]
        assert meta.get("doc", "").strip(), f"{cls.__name__}.{field.name} has no description"
        if dc.is_dataclass(hint):
            assert "unit" not in meta, f"{cls.__name__}.{field.name}: a section has no unit"
            continue
        assert meta.get("unit"), f"{cls.__name__}.{field.name} has no unit"
        if hint is bool:
            assert meta["bound"] is None
        else:
            assert isinstance(meta["bound"], (Bound, ListBound)), (
                f"{cls.__name__}.{field.name} has no bound"
            )
        suffix = next((u for s, u in SUFFIX_UNITS if field.name.endswith(s)), None)
        if suffix is not None:
            assert meta["unit"] == suffix, f"{cls.__name__}.{field.name}: unit {meta['unit']!r}"


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_the_built_bounds_equal_the_hand_written_table(cls):
    assert cls.BOUNDS == HAND_WRITTEN_BOUNDS[cls.__name__]


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_the_docstring_lists_every_field_with_its_unit_and_bound(cls):
    doc = cls.__doc__
    args = doc[doc.index("\nArgs:\n") :]
    for field in dc.fields(cls):
        if "unit" in field.metadata:
            head = (
                f"    {field.name} ({field.metadata['unit']}; "
                f"{describe(field.metadata['bound'])}): "
            )
        else:
            head = f"    {field.name}: "
        assert "\n" + head in args, f"{cls.__name__}.{field.name} is not in the docstring"
    assert "\n    segment_length_m (m; (0, 1]): length L" in params_module.RobotParams.__doc__


def test_a_list_default_is_not_shared_between_instances():
    a, b = Params(), Params()
    a.planning.fit.weights[0] = 0.0
    a.robot.cardioids[0].r_m = 0.0
    assert b.planning.fit.weights[0] == 5.0 and b.robot.cardioids[0].r_m == 0.021
