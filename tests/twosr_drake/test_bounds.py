"""Bounds on every input field (twosr_drake.bounds) and the YAML parser's own limits.

The tables are checked for completeness against the dataclasses themselves, so a field added
without a bound fails here; each kind of violation is checked to surface as a ConfigError that
names the field, and the shipped scenarios and defaults to pass.
"""

from __future__ import annotations

import dataclasses as dc
import typing
from pathlib import Path

import pytest

from twosr_drake import bounds
from twosr_drake.bounds import Bound, ListBound, check_bounds
from twosr_drake.errors import ConfigError
from twosr_drake.params import Params
from twosr_drake.scenario import SIMULATOR_CONFIG_BOUNDS, Scenario, load_scenario
from twosr_drake.yaml_io import read_yaml

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((REPO / "scenarios").glob("*.yaml"))


def _dataclasses_under(cls, seen=None):
    """Every dataclass reachable through the fields of cls (lists and Optionals included)."""
    seen = set() if seen is None else seen
    if cls in seen:
        return seen
    seen.add(cls)
    hints = typing.get_type_hints(cls)
    for field in dc.fields(cls):
        stack = [hints[field.name]]
        while stack:
            t = stack.pop()
            stack.extend(typing.get_args(t))
            if dc.is_dataclass(t):
                _dataclasses_under(t, seen)
    return seen


def _leaf_types(hint):
    stack, leaves = [hint], set()
    while stack:
        t = stack.pop()
        args = typing.get_args(t)
        if args:
            stack.extend(a for a in args if a is not type(None))
        else:
            leaves.add(t)
    return leaves


@pytest.mark.parametrize(
    "cls", sorted(_dataclasses_under(Scenario), key=lambda c: c.__name__), ids=lambda c: c.__name__
)
def test_every_field_has_a_bound(cls):
    table = getattr(cls, "BOUNDS", {})
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dc.fields(cls)]
    assert set(table) <= set(names), (
        f"{cls.__name__}.BOUNDS names no field {set(table) - set(names)}"
    )
    for name in names:
        leaves = _leaf_types(hints[name])
        if leaves <= {bool} or (len(leaves) == 1 and dc.is_dataclass(next(iter(leaves)))):
            continue  # bools need no bound; nested dataclasses carry their own tables
        if name == "simulator_config":
            continue
        assert name in table, f"{cls.__name__}.{name} has no entry in {cls.__name__}.BOUNDS"
        assert isinstance(table[name], (Bound, ListBound))


def test_simulator_config_table_covers_drake_struct():
    from pydrake.systems.analysis import SimulatorConfig

    names = {f.name for f in SimulatorConfig.__fields__}
    numeric = {n for n in names if not isinstance(getattr(SimulatorConfig(), n), bool)}
    assert numeric == set(SIMULATOR_CONFIG_BOUNDS)


def test_defaults_and_shipped_scenarios_are_within_bounds():
    check_bounds(Params())
    check_bounds(Scenario())
    assert SCENARIOS
    for path in SCENARIOS:
        load_scenario(path)  # raises on any violation


def test_a_forgotten_bound_fails_loudly():
    @dc.dataclass
    class Section:
        gain: float = 1.0

    with pytest.raises(TypeError, match="no bound declared"):
        check_bounds(Section(), "section")


def test_every_bound_constant_is_documented():
    source = (REPO / "twosr_drake" / "bounds.py").read_text()
    constants = [
        n
        for n in vars(bounds)
        if n.isupper() and isinstance(getattr(bounds, n), (int, float, tuple))
    ]
    assert len(constants) > 30
    for name in constants:
        # a docstring right below the assignment says where the number comes from
        assignment = source.index(f"\n{name} = ")
        after = source[assignment:].split("\n", 2)[2]
        assert after.lstrip().startswith('"""'), (
            f"{name} has no docstring saying where it comes from"
        )


@pytest.mark.parametrize(
    "override,field,reason",
    [
        ("params: {robot: {lu_side_m: 1.0e+300}}", "params.robot.lu_side_m", "must be in (0, 1]"),
        ("workspace: {x_min: -1.0e+6}", "workspace.x_min", "must be in [-25, 25]"),
        (
            "goal: {configuration: [-1.0e+308, 0, 0, 0, 0]}",
            "goal.configuration[0]",
            "must be in [-25, 25]",
        ),
        ("initial_configuration: [0, 0, 1.0e+20, 0, 0]", "initial_configuration[2]", "must be in"),
        ("name: " + "n" * 201, "name", "at most 200"),
        ("random_seed: 4294967296", "random_seed", "must be in [0, 4294967295]"),
        (
            "obstacles: [" + ", ".join(["{vertices: [[0, 0], [0.01, 0], [0, 0.01]]}"] * 501) + "]",
            "obstacles",
            "at most 500",
        ),
        (
            "params: {control: {control_period_s: 1.0e-9}}",
            "params.control.control_period_s",
            "must be in [0.001, 10]",
        ),
        (
            "params: {planning: {traversable: {edge_samples: 10000000}}}",
            "params.planning.traversable.edge_samples",
            "must be in [2, 1000]",
        ),
        (
            "params: {planning: {voronoi: {curve_step_m: 1.0e-9}}}",
            "params.planning.voronoi.curve_step_m",
            "[0.0001, 1]",
        ),
        (
            "params: {planning: {voronoi: {resolution_m: 1.0e-12}}}",
            "params.planning.voronoi.resolution_m",
            "[1e-06, 0.01]",
        ),
        (
            "simulator_config: {target_realtime_rate: 1.0e-6}",
            "simulator_config.target_realtime_rate",
            "0 (unpaced) or at least 0.1",
        ),
        (
            "simulator_config: {integration_scheme: radau3}",
            "simulator_config.integration_scheme",
            "must be one of",
        ),
        (
            "simulator_config: {max_step_size: 1.0e-9}",
            "simulator_config.max_step_size",
            "[0.0001, 3600]",
        ),
        ("schedule: [{duration_s: 3000}, {duration_s: 3000}]", "schedule", "at most 3600 s"),
    ],
)
def test_bound_violations_name_the_field(override, field, reason):
    with pytest.raises(ConfigError) as info:
        load_scenario(REPO / "scenarios" / "open_floor.yaml", overrides=override)
    assert info.value.field == field, str(info.value)
    assert reason in info.value.reason, str(info.value)


@pytest.mark.parametrize(
    "override,field,reason",
    [
        # each legal alone, too much work together
        (
            "duration_s: 3000\nparams: {control: {control_period_s: 0.01}}",
            "duration_s",
            "at most 40000",
        ),
        (
            "duration_s: 3000\nparams: {control: {horizon_steps: 50}}",
            "duration_s",
            "at most 400000",
        ),
        (
            "duration_s: 3000\nsimulator_config: {max_step_size: 0.001}",
            "duration_s",
            "at most 200000",
        ),
        (
            "workspace: {x_min: -20, x_max: 20, y_min: -20, y_max: 20}\n"
            "params: {planning: {voronoi: {curve_step_m: 0.0001}}}",
            "params.planning.voronoi.curve_step_m",
            "coarser step",
        ),
        (
            "workspace: {x_min: -20, x_max: 20, y_min: -20, y_max: 20}\n"
            "params: {planning: {route: {rear_sample_spacing_m: 0.001}}}",
            "params.planning.route.rear_sample_spacing_m",
            "coarser step",
        ),
    ],
)
def test_relations_bound_the_work_of_a_run(override, field, reason):
    with pytest.raises(ConfigError) as info:
        load_scenario(REPO / "scenarios" / "open_floor.yaml", overrides=override)
    assert info.value.field == field, str(info.value)
    assert reason in info.value.reason, str(info.value)


def test_total_vertices_are_bounded():
    # The count is checked before the polygons themselves: 5 x 900 vertices > 4000.
    ring = "[" + ", ".join(["[0.3, 0.3]"] * 900) + "]"
    obstacles = "obstacles: [" + ", ".join([f"{{vertices: {ring}}}"] * 5) + "]"
    with pytest.raises(ConfigError) as info:
        load_scenario(REPO / "scenarios" / "open_floor.yaml", overrides=obstacles)
    assert info.value.field == "obstacles" and "at most 4000" in info.value.reason, str(info.value)


@pytest.mark.parametrize(
    "goal,reason",
    [
        ("[5.0, 5.0, 0, 0, 0]", "at the goal the robot is outside the workspace"),
        ("[1.0e+6, -1.0e+6, 0, 0, 0]", "must be in [-25, 25]"),
    ],
)
def test_goal_outside_the_workspace_is_refused(goal, reason):
    with pytest.raises(ConfigError) as info:
        load_scenario(
            REPO / "scenarios" / "open_floor.yaml", overrides=f"goal: {{configuration: {goal}}}"
        )
    assert info.value.field.startswith("goal.configuration") and reason in info.value.reason


def test_goal_in_collision_is_refused():
    field = load_scenario(REPO / "scenarios" / "pocket_1.yaml")
    x0, y0 = field.obstacles[0].vertices[0]
    x1, y1 = field.obstacles[0].vertices[2]
    centre = [(x0 + x1) / 2, (y0 + y1) / 2]
    with pytest.raises(ConfigError) as info:
        load_scenario(
            REPO / "scenarios" / "pocket_1.yaml",
            overrides=f"goal: {{configuration: [{centre[0]}, {centre[1]}, 0, 0, 0]}}",
        )
    assert info.value.field == "goal.configuration"
    assert "in collision with obstacles[0]" in info.value.reason


# --- the parser's limits ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "text,reason",
    [
        ("a: " + "[" * 5000 + "]" * 5000, "nested more than 20 deep"),
        (
            "".join("  " * i + f"k{i}:\n" for i in range(60)) + "  " * 60 + "x: 1",
            "nested more than 20 deep",
        ),
        (
            "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n"
            + "".join(
                f"{chr(98 + i)}: &{chr(98 + i)} [" + ", ".join([f"*{chr(97 + i)}"] * 10) + "]\n"
                for i in range(5)
            ),
            "expands to more than 200000 values",
        ),
        ("a: &a [1, *a]", "refers to the collection that contains it"),
        ("a: " + "1" * 100_000, "a number of 100000 characters"),
        ("a: 1" + "0" * 400, "a number of 401 characters"),
        ("a: 1" + "0" * 400 + ".5", "a number of 403 characters"),
    ],
)
def test_yaml_bombs_are_config_errors(text, reason):
    with pytest.raises(ConfigError) as info:
        read_yaml(data=text)
    assert reason in info.value.reason
    assert info.value.field.startswith("line ")


def test_oversized_file_is_refused(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("name: x\n" + "# padding\n" * (bounds.MAX_YAML_BYTES // 10 + 1))
    with pytest.raises(ConfigError, match="larger than"):
        load_scenario(path)


def test_non_string_keys_are_unknown_keys_not_a_crash():
    with pytest.raises(ConfigError, match="unknown keys"):
        load_scenario(None, overrides="1: 2\nduration_s: 3")
