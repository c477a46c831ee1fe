"""Parameters: the defaults of paper §2 and the authors' public code, YAML loading and overrides, validation, and the
typed YAML round trip."""

from __future__ import annotations

import dataclasses as dc
import math

import pytest

from twosr_drake.errors import ConfigError
from twosr_drake.params import CardioidParams, Params, PlanningParams, RobotParams, load_params
from twosr_drake.yaml_io import dump_typed, load_typed, to_plain


def test_defaults_are_the_published_values():
    r = RobotParams()
    assert r.segment_length_m == 0.077
    assert r.connector_length_m == 0.032
    assert r.lu_side_m == 0.042
    assert r.wheel_radius_m == 0.010
    assert r.wheel_speed_limit_rad_s == 10.0 and r.wheel_speed_clip_rad_s == 15.0
    assert r.robot_width_m == 0.07
    table = [(0.021, 2.42, 3.87, 0.006), (0.049, 2.19, 4.09, 0.042), (0.043, 1.73, 4.56, 0.015)]
    assert [(c.r_m, c.phi_min_rad, c.phi_max_rad, c.x_offset_m) for c in r.cardioids] == table
    assert r.head_wheels_m == [[-0.0275, 0.0], [0.0105, -0.0275]]
    assert r.tail_wheels_m == [[0.0275, 0.0], [-0.0105, -0.027]]
    assert r.drive_angle_offsets_rad == [math.pi / 2, math.pi, -math.pi / 2, math.pi]
    assert r.efficiency.rigid == [1.0, 1.0, 1.0] and r.efficiency.soft == [1.0, 1.0]
    assert r.curvature_limit_per_m == pytest.approx(20.40, abs=0.005)
    assert r.tip_to_tip_m == pytest.approx(0.302, abs=1e-12)
    assert CardioidParams(r_m=1, phi_min_rad=2.0, phi_max_rad=3.5).delta_phi_rad == 1.5
    p = PlanningParams()
    assert p.voronoi.obstacle_inflation_m == 0.02
    assert p.route.merge_angle_deg == 15.0 and p.route.zigzag_angle_deg == 15.0
    assert p.fit.weights == [5.0, 1.0, 1.0]
    assert p.key.curvature_eta_per_m == 15.0 and p.key.min_distance_m == 0.15
    Params().validate()


def test_instances_do_not_share_mutable_defaults():
    a, b = RobotParams(), RobotParams()
    a.cardioids[0].r_m = 1.0
    a.head_wheels_m[0][0] = 5.0
    assert b.cardioids[0].r_m == 0.021 and b.head_wheels_m[0][0] == -0.0275


def test_inline_override_keeps_other_defaults():
    p = load_params(data="robot: {lu_side_m: 0.047, efficiency: {rigid: [0.42, 0.54, 0.59]}}")
    assert p.robot.lu_side_m == 0.047
    assert p.robot.efficiency.rigid == [0.42, 0.54, 0.59] and p.robot.efficiency.soft == [1.0, 1.0]
    assert p.robot.segment_length_m == 0.077
    assert p.planning == PlanningParams()
    assert p.robot.tip_to_tip_m == pytest.approx(2 * (0.077 + 0.032 + 0.047))


def test_file_then_inline_override(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(
        "robot:\n  segment_length_m: 0.080\n  lu_side_m: 0.047\nplanning: {traversable: {edge_samples: 7}}\n"
    )
    p = load_params(path)
    assert p.robot.segment_length_m == 0.080 and p.robot.lu_side_m == 0.047
    assert p.planning.traversable.edge_samples == 7
    assert p.robot.curvature_limit_per_m == pytest.approx(math.pi / 0.16)
    p = load_params(path, data="robot: {lu_side_m: 0.050}")
    assert p.robot.lu_side_m == 0.050 and p.robot.segment_length_m == 0.080
    # a list replaces the default whole
    p = load_params(
        data="robot: {cardioids: [{r_m: 0.02, phi_min_rad: 2.4, phi_max_rad: 3.9}, "
        "{r_m: 0.05, phi_min_rad: 2.2, phi_max_rad: 4.1}, "
        "{r_m: 0.04, phi_min_rad: 1.7, phi_max_rad: 4.5}]}"
    )
    assert [c.r_m for c in p.robot.cardioids] == [0.02, 0.05, 0.04]
    assert p.robot.cardioids[0].x_offset_m == 0.0


def test_defaults_argument_is_not_mutated():
    base = Params()
    load_params(data="robot: {lu_side_m: 0.047}", defaults=base)
    assert base.robot.lu_side_m == 0.042


@pytest.mark.parametrize(
    "data,fragments",
    [
        ("robot: {lu_sid_m: 0.047}", ["robot", "lu_sid_m", "unknown keys"]),
        ("robt: {}", ["<top>", "robt", "unknown keys"]),
        ("robot: {efficiency: {hard: [1]}}", ["robot.efficiency", "hard", "unknown keys"]),
        ("robot: {cardioids: [{radius: 1}]}", ["robot.cardioids[0]", "radius", "unknown keys"]),
        ("robot: {lu_side_m: big}", ["robot.lu_side_m", "must be a number"]),
        ("robot: {lu_side_m: true}", ["robot.lu_side_m", "must be a number"]),
        ("robot: {lu_side_m: .nan}", ["robot.lu_side_m", "finite"]),
        (
            "planning: {traversable: {edge_samples: 2.5}}",
            ["planning.traversable.edge_samples", "integer"],
        ),
        ("robot: {head_wheels_m: 3}", ["robot.head_wheels_m", "list"]),
        ("robot: 3", ["robot", "mapping"]),
        ("3", ["<top>", "mapping"]),
    ],
)
def test_load_errors_name_source_field_and_reason(data, fragments):
    with pytest.raises(ConfigError) as info:
        load_params(data=data)
    message = str(info.value)
    assert "<inline>" in message
    for f in fragments:
        assert f in message, (f, message)


@pytest.mark.parametrize(
    "data,field,reason",
    [
        ("robot: {segment_length_m: 0.0}", "robot.segment_length_m", "must be in (0, 1], got 0.0"),
        ("robot: {lu_side_m: -0.04}", "robot.lu_side_m", "must be in (0, 1]"),
        ("robot: {wheel_radius_m: -1}", "robot.wheel_radius_m", "must be in (0, 1]"),
        ("robot: {lu_side_m: 2.0}", "robot.lu_side_m", "must be in (0, 1], got 2.0"),
        (
            "robot: {cardioids: [{r_m: 0.02, phi_min_rad: 2.4, phi_max_rad: 3.9}]}",
            "robot.cardioids",
            "needs 3 values",
        ),
        (
            "robot: {cardioids: [{r_m: 0.02, phi_min_rad: 3.9, phi_max_rad: 2.4}, "
            "{r_m: 0.05, phi_min_rad: 2.2, phi_max_rad: 4.1}, {r_m: 0.04, phi_min_rad: 1.7, phi_max_rad: 4.5}]}",
            "robot.cardioids[0]",
            "phi_max_rad > phi_min_rad",
        ),
        (
            "robot: {cardioids: [{r_m: 0.02, phi_min_rad: 0.01, phi_max_rad: 3.9}, "
            "{r_m: 0.05, phi_min_rad: 2.2, phi_max_rad: 4.1}, {r_m: 0.04, phi_min_rad: 1.7, phi_max_rad: 4.5}]}",
            "robot.cardioids[0]",
            "cusp",
        ),
        (
            "robot: {cardioids: [{r_m: 0.0, phi_min_rad: 2.4, phi_max_rad: 3.9}, "
            "{r_m: 0.05, phi_min_rad: 2.2, phi_max_rad: 4.1}, {r_m: 0.04, phi_min_rad: 1.7, phi_max_rad: 4.5}]}",
            "robot.cardioids[0].r_m",
            "must be in (0, 1]",
        ),
        ("robot: {head_wheels_m: [[0, 0]]}", "robot.head_wheels_m", "needs 2 values, got 1"),
        (
            "robot: {tail_wheels_m: [[0, 0], [1, 2, 3]]}",
            "robot.tail_wheels_m[1]",
            "needs 2 values, got 3",
        ),
        (
            "robot: {drive_angle_offsets_rad: [0, 1]}",
            "robot.drive_angle_offsets_rad",
            "needs 4 values",
        ),
        ("robot: {efficiency: {soft: [1.0]}}", "robot.efficiency.soft", "needs 2 values"),
        (
            "robot: {wheel_speed_clip_rad_s: 5.0}",
            "robot.wheel_speed_clip_rad_s",
            ">= wheel_speed_limit",
        ),
        (
            "planning: {voronoi: {obstacle_inflation_m: -0.01}}",
            "planning.voronoi.obstacle_inflation_m",
            "must be in [0, 1]",
        ),
        (
            "planning: {route: {merge_angle_deg: 0}}",
            "planning.route.merge_angle_deg",
            "must be in (0, 180]",
        ),
        (
            "planning: {traversable: {edge_samples: 1}}",
            "planning.traversable.edge_samples",
            "must be in [2, 1000]",
        ),
        (
            "planning: {traversable: {edge_samples: 10000000}}",
            "planning.traversable.edge_samples",
            "must be in [2, 1000]",
        ),
        (
            "planning: {voronoi: {curve_step_m: 1.0e-9}}",
            "planning.voronoi.curve_step_m",
            "must be in [0.0001, 1]",
        ),
        ("planning: {fit: {weights: [1, 1]}}", "planning.fit.weights", "needs 3 values"),
        (
            "planning: {fit: {weights: [1, -1, 1]}}",
            "planning.fit.weights[1]",
            "must be in [0, 1000000]",
        ),
        (
            "planning: {fit: {smoothness_diag: [1, 1, 1, 1, 0]}}",
            "planning.fit.smoothness_diag[4]",
            "must be in (0, 1000000]",
        ),
        (
            "planning: {key: {flat_min_samples: 1}}",
            "planning.key.flat_min_samples",
            "must be in [2, 10000]",
        ),
        (
            "planning: {fit: {solver: ipopt}}",
            "planning.fit.solver",
            "must be one of ['slsqp', 'snopt']",
        ),
        ("control: {horizon_steps: 1000000}", "control.horizon_steps", "must be in [1, 100]"),
        (
            "control: {control_period_s: 1.0e-9}",
            "control.control_period_s",
            "must be in [0.001, 10]",
        ),
        (
            "tracking: {position_moving_m: -0.001}",
            "tracking.position_moving_m",
            "must be in [0, 1]",
        ),
        ("tracking: {heading_rest_rad: 4.0}", "tracking.heading_rest_rad", "must be in [0, 3.14"),
        (
            "planning: {margin: {envelope_fractions: [0.5, 1.0]}}",
            "planning.margin.envelope_fractions",
            "descending",
        ),
        (
            "planning: {margin: {envelope_fractions: []}}",
            "planning.margin.envelope_fractions",
            "non-empty",
        ),
        (
            "planning: {margin: {envelope_fractions: [1.5]}}",
            "planning.margin.envelope_fractions[0]",
            "must be in [0, 1]",
        ),
    ],
)
def test_validation_errors(data, field, reason):
    with pytest.raises(ConfigError) as info:
        load_params(data=data)
    assert info.value.field == field
    assert reason in info.value.reason
    assert info.value.source == "<inline>"
    assert field in str(info.value) and reason in str(info.value)


def test_the_removed_execution_clearance_key_names_what_replaces_it(tmp_path):
    # issue 16: the fixed 5 mm is gone; an old file learns where the margin comes from now.
    path = tmp_path / "old_planning.yaml"
    path.write_text("planning: {execution_clearance_m: 0.005}\n")
    with pytest.raises(ConfigError) as info:
        load_params(path)
    assert info.value.field == "planning.execution_clearance_m"
    assert info.value.source == str(path)
    for name in ("planning.margin.safety_allowance_m", "tracking", "planning_margin_m"):
        assert name in info.value.reason


# The flat PlanningParams of before issue 18 grouped it by stage: key -> its default then.
FLAT_PLANNING_DEFAULTS = {
    "obstacle_inflation_m": 0.02,
    "safety_margin_m": 0.005,
    "edge_samples": 10,
    "merge_angle_deg": 15.0,
    "zigzag_angle_deg": 15.0,
    "section_split_deg": 2.0,
    "rear_sample_spacing_m": 0.02,
    "fit_weights": [5.0, 1.0, 1.0],
    "fit_lambda_theta": 0.001,
    "fit_lambda_kappa": 5e-5,
    "fit_smoothness_diag": [
        0.01 / 0.06**2,
        0.01 / 0.06**2,
        0.01 / math.pi**2,
        0.01 / 40.8**2,
        0.01 / 40.8**2,
    ],
    "fit_position_bound_m": 0.03,
    "fit_heading_bound_rad": math.pi / 2,
    "fit_smoothing_position_m": 1e-3,
    "fit_smoothing_heading_rad": 1e-3,
    "fit_smoothing_curvature_per_m": 0.01,
    "fit_max_iterations": 100,
    "fit_tolerance": 1e-9,
    "fit_solver": "slsqp",
    "key_curvature_eta_per_m": 15.0,
    "key_flat_epsilon_per_m": 0.5,
    "key_flat_min_samples": 5,
    "key_min_distance_m": 0.15,
    "waypoint_step_m": 0.05,
    "waypoint_step_rad": 0.25,
    "waypoint_step_per_m": 4.0,
    "source_update_period_s": 0.1,
    "source_settle_s": 0.3,
    "voronoi_resolution_m": 1e-5,
    "voronoi_curve_step_m": 0.005,
    "front_tie_ratio": 0.1,
    "fit_residual_limit_m": 0.02,
    "entry_max_turn_deg": 45.0,
    "trim_tolerance_m": 1e-4,
    "corner_radius_m": 0.1,
    "corner_simplify_tolerance_m": 0.003,
    "leave_search_robot_lengths": 1.0,
    "safety_allowance_m": 0.002,
    "margin_envelope_fractions": [1.0, 0.5, 0.0],
    "margin_ompl_iterations": 3000,
    "margin_time_ratio": 0.15,
    "execution_reshape_swing": 0.4,
    "execution_clearance_cap_m": 0.05,
    "execution_check_step_m": 0.008,
    "rigid_corridor_iterations": 300,
    "rigid_free_iterations": 1500,
    "rigid_ompl_range_m": 0.1,
    "rigid_ompl_seed": 1,
    "rigid_corridor_half_width_m": 0.15,
    "rigid_push_rounds": 10,
    "rigid_push_step_m": 0.003,
    "rigid_push_target_m": 0.02,
    "search_max_anchors": 24,
    "search_max_shapes": 8,
    "search_ompl_neighbours": 2,
    "search_suboptimality": 1.0,
    "search_max_ompl_iterations": 20000,
    "duration_margin": 2.0,
    "passage_anchor_step_m": 0.03,
    "passage_max_radius_m": 1.0,
    "passage_station_reach_m": 0.3,
    "passage_station_headings": 4,
    "passage_retreat_directions": 24,
}


@pytest.mark.parametrize("key", sorted(FLAT_PLANNING_DEFAULTS))
def test_a_flat_planning_key_names_its_new_dotted_key_with_the_same_default(tmp_path, key):
    # issue 18: a file written for the flat schema learns where each key went; the key it is
    # sent to exists and holds the default the flat key had, so no plan changed with the move.
    path = tmp_path / "flat_planning.yaml"
    path.write_text(f"planning: {{{key}: 1}}\n")
    with pytest.raises(ConfigError) as info:
        load_params(path)
    assert info.value.field == f"planning.{key}"
    assert info.value.source == str(path)
    new_key = info.value.reason.split("moved to planning.")[1].split()[0]
    stage, name = new_key.split(".")
    assert getattr(getattr(Params().planning, stage), name) == FLAT_PLANNING_DEFAULTS[key]


def test_a_flat_planning_key_in_a_scenario_names_the_dotted_key():
    from twosr_drake.scenario import load_scenario

    with pytest.raises(ConfigError) as info:
        load_scenario("open_floor", overrides="params: {planning: {fit_weights: [1, 1, 1]}}")
    assert info.value.field == "params.planning.fit_weights"
    assert "planning.fit.weights" in info.value.reason


@pytest.mark.parametrize("key", ["hold_duty_factor", "plateau_margin_K"])
def test_the_removed_fsm_keys_name_what_replaces_them(tmp_path, key):
    # issue 17 replaced the still-reading check's two constants by the accepted robot bounds:
    # a report folder's scenario.yaml from before says what to set instead of "unknown keys".
    path = tmp_path / "old_fsm.yaml"
    path.write_text(f"fsm: {{{key}: 1.0}}\n")
    with pytest.raises(ConfigError) as info:
        load_params(path)
    assert info.value.field == f"fsm.{key}"
    assert "fsm.model_error_fraction" in info.value.reason


def test_validation_error_names_the_file(tmp_path):
    path = tmp_path / "bad_robot.yaml"
    path.write_text("robot: {segment_length_m: -0.077}\n")
    with pytest.raises(ConfigError) as info:
        load_params(path)
    assert str(path) in str(info.value) and "robot.segment_length_m" in str(info.value)


def test_missing_file_and_bad_syntax(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_params(tmp_path / "none.yaml")
    path = tmp_path / "broken.yaml"
    path.write_text("robot: {lu_side_m: [0.04\n")
    with pytest.raises(ConfigError) as info:
        load_params(path)
    assert str(path) in str(info.value) and "invalid YAML" in str(info.value)
    assert "line" in info.value.field


def test_binary_file_is_a_config_error(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_bytes(b"robot: {lu_side_m: \x8e\xff}\n")
    with pytest.raises(ConfigError) as info:
        load_params(path)
    assert str(path) in str(info.value) and "UTF-8" in info.value.reason


def test_yaml_round_trip_of_params():
    original = load_params(
        data="robot: {lu_side_m: 0.047, efficiency: {soft: [0.2, 0.3]}}\n"
        "planning: {traversable: {edge_samples: 12}}"
    )
    text = dump_typed(original)
    again = load_typed(Params, data=text)
    assert again == original
    assert dump_typed(again) == text
    assert to_plain(again)["robot"]["cardioids"][2]["r_m"] == 0.043


def test_scientific_notation_numbers_load():
    """YAML 1.2 (and Drake's own YAML reader) read 1e-3 as a number; PyYAML's safe_load (YAML
    1.1) reads it as a string, so a robot or scenario file written in scientific notation is
    rejected unless the loader handles it."""
    p = load_params(data="planning: {fit: {lambda_theta: 2e-5}}\nrobot: {lu_side_m: 4.7e-2}")
    assert p.planning.fit.lambda_theta == 2e-5
    assert p.robot.lu_side_m == 0.047


def test_tracking_envelope_loads_from_a_scenario():
    from twosr_drake.scenario import load_scenario

    scenario = load_scenario(
        overrides="goal: {configuration: [0.2, 0, 0, 0, 0]}\n"
        "params: {tracking: {position_rest_m: 0.012, "
        "curvature_moving_per_m: 0.5}}"
    )
    tracking = scenario.params.tracking
    assert tracking.position_rest_m == 0.012 and tracking.curvature_moving_per_m == 0.5
    # The rest keep the measured defaults, every one of them >= 0.
    assert tracking.heading_rest_rad == Params().tracking.heading_rest_rad
    assert all(getattr(Params().tracking, f.name) >= 0.0 for f in dc.fields(Params().tracking))
