"""Scenario loading: the shipped default, selection by name, overrides, and every error path,
each of which must name the file (or "overrides"), the field and the reason."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon

from twosr_drake.errors import ConfigError
from twosr_drake.scenario import Scenario, load_scenario
from twosr_drake.yaml_io import dump_typed, load_typed, to_plain

REPO = Path(__file__).resolve().parents[2]
LIMIT = math.pi / (2 * 0.077)

GOOD = """\
random_seed: 3
workspace: {x_min: -0.7, x_max: 0.4, y_min: -1.0, y_max: 0.55}
obstacles:
  - vertices: [[0.0, 0.1], [0.16, 0.1], [0.16, 0.2], [0.0, 0.2]]
initial_configuration: [-0.3, -0.4, 0.0, 0.0, 0.0]
goal: {configuration: [0.2, 0.3, 0.5, 10.0, -8.0]}
"""


def write(tmp_path, text, name="scenario.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def expect_error(path, *fragments, **kwargs):
    """Load and expect a ConfigError whose message contains the source and every fragment."""
    with pytest.raises(ConfigError) as info:
        load_scenario(path, **kwargs)
    message = str(info.value)
    source = "overrides" if kwargs.get("overrides") else str(path)
    assert source in message, message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    return info.value


def expect_grasp_error(path, tmp_path, capsys, *fragments):
    """load_scenario accepts the file (it plans nothing); preparing its run (``twosr plan``:
    the grasp plan first) is bad input, one line naming the file, the field and the reason."""
    from twosr_drake.cli import EXIT_BAD_INPUT, main

    load_scenario(path)
    capsys.readouterr()
    assert main(["plan", str(path), "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    message = capsys.readouterr().err
    assert str(path) in message, message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"


def replace(text, old, new):
    assert old in text
    return text.replace(old, new)


# --- good input ------------------------------------------------------------------------------


def test_open_floor_default_scenario():
    s = load_scenario(REPO / "scenarios" / "open_floor.yaml")
    assert s.name == "open_floor"
    assert s.obstacles == []
    assert s.random_seed == 0
    q0 = np.array(s.initial_configuration)
    goal = np.array(s.goal.configuration)
    assert len(goal) == 5 and np.all(np.abs(goal[3:]) <= LIMIT)
    # the target needs a shape change
    assert np.max(np.abs(goal[3:] - q0[3:])) > 4.0
    assert s.workspace.polygon().area > 0


def test_good_file_loads_typed(tmp_path):
    s = load_scenario(write(tmp_path, GOOD))
    assert s.name == "scenario"  # the file's stem
    assert s.random_seed == 3
    assert s.workspace.x_max == 0.4 and isinstance(s.workspace.x_min, float)
    assert s.obstacles[0].vertices[1] == [0.16, 0.1]
    poly = s.obstacle_polygons()[0]
    assert isinstance(poly, Polygon) and poly.area == pytest.approx(0.016)
    assert s.goal.configuration == [0.2, 0.3, 0.5, 10.0, -8.0] and s.goal.grasp is False
    assert s.manipulandum is None and s.transport is None
    assert s.simulator_config.integration_scheme  # Drake's SimulatorConfig is there


def test_manipulandum_pose_places_outline(tmp_path):
    text = (
        GOOD
        + "manipulandum: {outline: [[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], [-0.02, 0.02]], pose: [0.2, -0.5, 0.785398]}\n"
    )
    s = load_scenario(write(tmp_path, text))
    poly = s.manipulandum_polygon()
    assert poly.area == pytest.approx(0.0016)
    assert poly.centroid.x == pytest.approx(0.2) and poly.centroid.y == pytest.approx(-0.5)
    # rotated by 45 deg: a corner lies on the x axis of the object at 0.02 sqrt(2)
    assert poly.bounds[2] == pytest.approx(0.2 + 0.02 * math.sqrt(2), abs=1e-6)


DISC = [
    [round(0.08 * math.cos(a), 5), round(0.08 * math.sin(a), 5)]
    for a in np.linspace(0, 2 * math.pi, 48, endpoint=False)
]
GRASP = replace(
    GOOD, "goal: {configuration: [0.2, 0.3, 0.5, 10.0, -8.0]}", "goal: {grasp: true}"
) + (
    f"manipulandum: {{outline: {DISC}, pose: [0.2, -0.5, 0.0]}}\n"
    "transport: {control_points: [[0.2, -0.5], [0.2, -0.3], [0.25, -0.2], [0.25, -0.1]], speed_m_s: 0.05}\n"
)


def test_grasp_goal_with_manipulandum_and_transport(tmp_path):
    s = load_scenario(write(tmp_path, GRASP))
    assert s.goal.grasp and s.goal.configuration is None
    assert s.transport.control_points[3] == [0.25, -0.1] and s.transport.speed_m_s == 0.05


@pytest.mark.parametrize(
    "old, new, fragments",
    [
        ("speed_m_s: 0.05", "speed_m_s: 0.0", ["transport.speed_m_s", "must be in (0, 2]"]),
        (
            "[[0.2, -0.5], [0.2, -0.3],",
            "[[0.3, -0.5], [0.2, -0.3],",
            ["transport.control_points[0]", "object's position"],
        ),
        (
            "[[0.2, -0.5], [0.2, -0.3],",
            "[[0.2, -0.5], [0.2, -0.5],",
            ["transport.control_points[1]"],
        ),
        (
            "[0.25, -0.1]]",
            "[0.25, -0.1], [0.3, 0.0]]",
            ["transport.control_points", "needs 4 values, got 5"],
        ),
        ("[0.25, -0.1]]", "[0.25, 0.9]]", ["transport.control_points[3]", "outside the workspace"]),
        (
            "goal: {grasp: true}",
            "goal: {grasp: true, configuration: [0, 0, 0, 0, 0]}",
            ["goal", "not both"],
        ),
    ],
    ids=lambda v: v if isinstance(v, str) and len(v) < 25 else None,
)
def test_transport_errors(tmp_path, old, new, fragments):
    expect_error(write(tmp_path, replace(GRASP, old, new)), *fragments)


def test_a_grasp_into_an_obstacle_is_refused_when_the_run_is_prepared(tmp_path, capsys):
    # pushing toward -y puts the robot above the object, where the obstacle box is
    text = replace(
        GRASP,
        "[[0.2, -0.5], [0.2, -0.3], [0.25, -0.2], [0.25, -0.1]]",
        "[[0.2, -0.5], [0.2, -0.7], [0.25, -0.8], [0.25, -0.9]]",
    )
    # an obstacle right behind the object's top, where the grasp would put the robot
    text = replace(
        text,
        "[[0.0, 0.1], [0.16, 0.1], [0.16, 0.2], [0.0, 0.2]]",
        "[[0.15, -0.37], [0.25, -0.37], [0.25, -0.33], [0.15, -0.33]]",
    )
    expect_grasp_error(
        write(tmp_path, text), tmp_path, capsys, "goal.grasp", "collides with an obstacle"
    )


def test_transport_needs_grasp_and_grasp_needs_transport(tmp_path):
    no_transport = GRASP.split("transport:")[0]
    expect_error(write(tmp_path, no_transport), "transport", "grasp goal needs a transport")
    text = GOOD + "transport: {control_points: [[0, 0], [0, 1], [1, 1], [1, 0]]}\n"
    expect_error(write(tmp_path, text, "t.yaml"), "transport", "needs goal: {grasp: true}")


def test_outline_the_bridge_cannot_wrap(tmp_path, capsys):
    small = [
        [round(0.03 * math.cos(a), 5), round(0.03 * math.sin(a), 5)]
        for a in np.linspace(0, 2 * math.pi, 48, endpoint=False)
    ]
    text = replace(GRASP, str(DISC), str(small))
    expect_grasp_error(write(tmp_path, text), tmp_path, capsys, "goal.grasp", "cannot wrap")


def test_named_scenarios_and_selection(tmp_path):
    indented = "".join("  " + line + "\n" for line in GOOD.splitlines())
    text = "fast:\n" + indented + "  duration_s: 30\nslow:\n" + indented + "  duration_s: 600\n"
    path = write(tmp_path, text, "runs.yaml")
    fast = load_scenario(path, scenario_name="fast")
    slow = load_scenario(path, scenario_name="slow")
    assert fast.duration_s == 30.0 and slow.duration_s == 600.0
    assert fast.name == "fast"
    err = expect_error(
        path, "medium", "no such scenario name", "fast", "slow", scenario_name="medium"
    )
    assert err.field == "medium"
    # without a name the two entries are unknown top-level keys
    expect_error(path, "unknown keys", "fast")


def test_inline_overrides(tmp_path):
    path = write(tmp_path, GOOD)
    s = load_scenario(path, overrides="duration_s: 30\nworkspace: {x_max: 0.5}\nrandom_seed: 9")
    assert s.duration_s == 30.0 and s.random_seed == 9
    assert s.workspace.x_max == 0.5 and s.workspace.x_min == -0.7  # merged field by field
    assert s.goal.configuration == [0.2, 0.3, 0.5, 10.0, -8.0]
    s = load_scenario(path, overrides="simulator_config: {accuracy: 0.001}")
    assert s.simulator_config.accuracy == 0.001
    s = load_scenario(path, overrides="params: {robot: {lu_side_m: 0.047}}")
    assert s.params.robot.lu_side_m == 0.047 and s.params.robot.segment_length_m == 0.077


@pytest.mark.parametrize(
    "overrides",
    [
        "duration_s: 30\nworkspace: {x_max: 0.5}",
        "params: {robot: {lu_side_m: 0.047}, control: {control_period_s: 0.1}}",
        "simulator_config: {accuracy: 0.001}\nrandom_seed: 3",
        "obstacles: []\ngoal: {configuration: [0.1, 0.2, 0.0, 0.0, 0.0]}",
        "workspace: {x_min: -0.8}\nname: renamed",
        "noise: {preset: measured}\ninitial_temperatures_degC: [30.0, 30.0]",
    ],
)
def test_overrides_converted_with_the_file_give_what_loading_them_onto_it_gives(
    tmp_path, overrides
):
    """The overrides are YAML on top of the file's, converted with it once: the scenario is the
    one the typed loader makes of them on top of the file's loaded scenario (Drake
    hardware_sim's two loads), field for field."""
    path = write(tmp_path, GOOD)
    file_only = load_scenario(path)
    two_loads = load_typed(Scenario, data=overrides, defaults=file_only)
    assert to_plain(load_scenario(path, overrides=overrides)) == to_plain(two_loads)


def test_override_errors_name_overrides(tmp_path):
    path = write(tmp_path, GOOD)
    expect_error(path, "bogus", "unknown keys", overrides="bogus: 1")
    expect_error(path, "duration_s", "must be a number", overrides="duration_s: fast")
    # an override that makes the scenario invalid
    expect_error(
        path,
        "goal.configuration[3]",
        "past the cable-chain limit",
        overrides="goal: {configuration: [0, 0, 0, 30.0, 0]}",
    )
    with pytest.raises(ConfigError, match="overrides"):
        load_scenario(overrides="obstacles: [{vertices: [[0, 0], [1, 0]]}]")


def test_yaml_round_trip(tmp_path):
    s = load_scenario(write(tmp_path, "name: good_run\n" + GOOD))
    again = load_typed(Scenario, data=dump_typed(s))
    assert to_plain(again) == to_plain(s)
    path = write(tmp_path, dump_typed(s), "dumped.yaml")
    assert to_plain(load_scenario(path)) == to_plain(s)


# --- every error path ------------------------------------------------------------------------


START_Q = "[-0.3, -0.4, 0.0, 0.0, 0.0]"  # GOOD's initial_configuration
GOAL_Q = "[0.2, 0.3, 0.5, 10.0, -8.0]"  # GOOD's goal configuration
GOAL = f"goal: {{configuration: {GOAL_Q}}}"
BOX = "[[0.0, 0.1], [0.16, 0.1], [0.16, 0.2], [0.0, 0.2]]"  # GOOD's obstacle


def _added(text: str, *fragments: str) -> tuple[str, str, list[str]]:
    """An error case of test_error_names_file_field_and_reason whose file is GOOD with
    ``text`` added (after its random_seed line)."""
    return ("random_seed: 3", f"random_seed: 3\n{text}", list(fragments))


@pytest.mark.parametrize(
    "old,new,fragments",
    [
        # unknown keys, top level and nested
        _added("speed: 2", "speed", "unknown keys"),
        ("x_min: -0.7,", "x_mn: -0.7,", ["workspace", "x_mn", "unknown keys"]),
        ("  - vertices:", "  - vertex:", ["obstacles[0]", "vertex", "unknown keys"]),
        ("goal: {configuration:", "goal: {target:", ["goal", "target", "unknown keys"]),
        # wrong types
        ("random_seed: 3", "random_seed: three", ["random_seed", "integer"]),
        ("random_seed: 3", "random_seed: 3.5", ["random_seed", "integer"]),
        ("x_max: 0.4", "x_max: wide", ["workspace.x_max", "number"]),
        (
            "workspace: {x_min: -0.7, x_max: 0.4, y_min: -1.0, y_max: 0.55}",
            "workspace: 5",
            ["workspace", "mapping"],
        ),
        (
            "initial_configuration: [-0.3, -0.4, 0.0, 0.0, 0.0]",
            "initial_configuration: 0.3",
            ["initial_configuration", "list"],
        ),
        (START_Q, "[-0.3, -0.4, zero, 0.0, 0.0]", ["initial_configuration[2]", "number"]),
        (
            "obstacles:\n  - vertices: [[0.0, 0.1], [0.16, 0.1], [0.16, 0.2], [0.0, 0.2]]",
            "obstacles: {vertices: 1}",
            ["obstacles", "list"],
        ),
        # wrong lengths
        (START_Q, "[-0.3, -0.4, 0.0, 0.0]", ["initial_configuration", "needs 5 values", "4"]),
        (GOAL_Q, "[0.2, 0.3, 0.5, 10.0, -8.0, 1.0]", ["goal.configuration", "needs 5 values", "6"]),
        # polygons: open (too few / degenerate), self-intersecting, repeated closing vertex
        (BOX, "[[0.0, 0.1], [0.16, 0.1]]", ["obstacles[0].vertices", "at least 3"]),
        (BOX, "[[0.0, 0.1], [0.08, 0.1], [0.16, 0.1]]", ["obstacles[0].vertices", "not simple"]),
        (
            BOX,
            "[[0.0, 0.1], [0.16, 0.2], [0.16, 0.1], [0.0, 0.2]]",
            ["obstacles[0].vertices", "not simple", "Self-intersection"],
        ),
        (
            BOX,
            "[[0.0, 0.1], [0.16, 0.1], [0.16, 0.2], [0.0, 0.2], [0.0, 0.1]]",
            ["obstacles[0].vertices", "do not repeat the first vertex"],
        ),
        (
            BOX,
            "[[0.0, 0.1, 0.0], [0.16, 0.1], [0.16, 0.2]]",
            ["obstacles[0].vertices[0]", "needs 2 values, got 3"],
        ),
        # start in collision / outside the workspace
        (
            START_Q,
            "[0.08, 0.15, 0.0, 0.0, 0.0]",
            ["initial_configuration", "collision", "obstacles[0]"],
        ),
        (
            START_Q,
            "[0.0, 0.23, 0.0, 0.0, 0.0]",  # only the tail LU clips the box
            ["initial_configuration", "collision", "obstacles[0]"],
        ),
        (START_Q, "[2.0, 0.0, 0.0, 0.0, 0.0]", ["initial_configuration", "outside the workspace"]),
        (
            START_Q,
            "[0.3, -0.4, 0.0, 0.0, 0.0]",  # the tail LU pokes out
            ["initial_configuration", "outside the workspace"],
        ),
        # curvature past the limit, initial and goal
        (
            START_Q,
            "[-0.3, -0.4, 0.0, 20.5, 0.0]",
            ["initial_configuration[3]", "past the cable-chain limit"],
        ),
        (
            START_Q,
            "[-0.3, -0.4, 0.0, 0.0, -20.5]",
            ["initial_configuration[4]", "past the cable-chain limit"],
        ),
        (
            GOAL_Q,
            "[0.2, 0.3, 0.5, 10.0, -25.0]",
            ["goal.configuration[4]", "past the cable-chain limit"],
        ),
        # goal missing / grasp without manipulandum
        (GOAL, "", ["goal", "needs a configuration"]),
        (GOAL, "goal: {}", ["goal", "needs a configuration"]),
        (GOAL, "goal: {grasp: true}", ["goal.grasp", "manipulandum"]),
        (GOAL, "goal: {grasp: yes please}", ["goal.grasp", "true or false"]),
        # other validations
        ("x_max: 0.4", "x_max: -0.8", ["workspace", "x_max > x_min"]),
        ("random_seed: 3", "random_seed: -1", ["random_seed", "must be in [0, 4294967295]"]),
        _added("duration_s: 0", "duration_s", "must be in (0, 3600]"),
        _added("transport_path: [[0, 0]]", "transport_path", "unknown keys"),
        _added(
            "schedule: [{duration_s: 1, stiffness: [1]}]", "schedule[0].stiffness", "needs 2 values"
        ),
        _added(
            "schedule: [{duration_s: 1, stiffness: [0.5, 0]}]",
            "schedule[0].stiffness[0]",
            "must be one of [0, 1]",
        ),
        _added("schedule: [{duration_s: -1}]", "schedule[0].duration_s", "must be in (0, 3600]"),
        _added(
            "schedule: [{velocity_command: [0, 0, 0]}]",
            "schedule[0].velocity_command",
            "needs 5 values",
        ),
        _added(
            "params: {robot: {lu_side_m: -0.04}}", "params.robot.lu_side_m", "must be in (0, 1]"
        ),
        _added("params: {robot: {lu_sid_m: 0.04}}", "params.robot", "lu_sid_m", "unknown keys"),
        _added("simulator_config: {acuracy: 0.1}", "simulator_config", "acuracy", "unknown keys"),
        _added(
            "params: {control: {horizon_steps: 0}}",
            "params.control.horizon_steps",
            "must be in [1, 100]",
        ),
        _added(
            "simulator_config: {integration_scheme: rk4}",
            "simulator_config.integration_scheme",
            "must be one of",
            "runge_kutta3",
        ),
        _added(
            "simulator_config: {accuracy: -1.0}",
            "simulator_config.accuracy",
            "must be in [1e-08, 1]",
        ),
        _added(
            "simulator_config: {max_step_size: 0.0}",
            "simulator_config.max_step_size",
            "must be in [0.0001, 3600]",
        ),
        _added(
            "simulator_config: {target_realtime_rate: -1.0}",
            "simulator_config.target_realtime_rate",
            "must be in [0, 1000]",
        ),
    ],
    ids=lambda v: v if isinstance(v, str) and len(v) < 25 else None,
)
def test_error_names_file_field_and_reason(tmp_path, old, new, fragments):
    path = write(tmp_path, replace(GOOD, old, new))
    expect_error(path, *fragments)


def test_manipulandum_errors(tmp_path):
    base = GOOD + "manipulandum: {outline: OUTLINE, pose: POSE}\n"
    square = "[[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], [-0.02, 0.02]]"
    path = write(
        tmp_path,
        base.replace("OUTLINE", "[[0, 0], [0.1, 0.1], [0.1, 0], [0, 0.1]]").replace(
            "POSE", "[0.2, -0.5, 0.0]"
        ),
    )
    expect_error(path, "manipulandum.outline", "not simple")
    path = write(tmp_path, base.replace("OUTLINE", square).replace("POSE", "[0.2, -0.5]"))
    expect_error(path, "manipulandum.pose", "needs 3 values")
    # the robot starting on top of the object
    path = write(tmp_path, base.replace("OUTLINE", square).replace("POSE", "[-0.3, -0.4, 0.0]"))
    expect_error(path, "initial_configuration", "collision", "manipulandum")
    path = write(
        tmp_path,
        replace(GOOD, "goal:", "manipulandum: {outline: " + square + ", colour: red}\ngoal:"),
    )
    expect_error(path, "manipulandum", "colour", "unknown keys")


def test_bent_start_collision_uses_the_real_footprint(tmp_path, ref):
    """A small box where the head LU is when segment 1 is bent to 20 1/m (independent geometry):
    the straight robot clears it, the bent one starts in collision."""
    centre = ref.geometry([0.0, 0.0, 0.0, 20.0, 0.0])["centers"][0]
    x, y = centre
    box = f"[[{x - 0.005}, {y - 0.005}], [{x + 0.005}, {y - 0.005}], [{x + 0.005}, {y + 0.005}], [{x - 0.005}, {y + 0.005}]]"
    text = replace(GOOD, "[[0.0, 0.1], [0.16, 0.1], [0.16, 0.2], [0.0, 0.2]]", box)
    text = replace(text, "[-0.3, -0.4, 0.0, 0.0, 0.0]", "[0.0, 0.0, 0.0, 0.0, 0.0]")
    load_scenario(write(tmp_path, text))
    bent = replace(text, "[0.0, 0.0, 0.0, 0.0, 0.0]", "[0.0, 0.0, 0.0, 20.0, 0.0]")
    expect_error(write(tmp_path, bent, "bent.yaml"), "collision", "obstacles[0]")


def test_invalid_yaml_syntax(tmp_path):
    path = write(tmp_path, "random_seed: 3\nworkspace: {x_min: -0.7, x_max: [\n")
    err = expect_error(path, "invalid YAML", "line")
    assert "line" in err.field


def test_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    expect_error(path, "cannot read", "No such file")


def test_empty_file_needs_a_goal(tmp_path):
    expect_error(write(tmp_path, ""), "goal", "needs a configuration")
