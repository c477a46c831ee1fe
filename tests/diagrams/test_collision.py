"""A touch ends the run: the footprint_clearance signal and SimulationLog.min_clearance_m
against an independent shapely computation, the collision termination, exit status 5 of
``twosr simulate`` and the sweep's failure class."""

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from twosr_drake.cli import COLLISION_EXIT, main
from twosr_drake.diagrams.simulation import simulate
from twosr_drake.diagrams.sweep import FAILURE_CLASSES, _metrics, failure_class
from twosr_drake.diagrams.sweep_report import worst_runs
from twosr_drake.geometry import footprint_polygon
from twosr_drake.scenario import load_scenario

# The robot replays a straight drive at 0.05 m/s into a wall 0.2 m ahead of {B}: its head LU
# (0.16 m out) meets it after about 0.7 s, well before the 10 s schedule ends.
INTO_THE_WALL = """
name: into_the_wall
workspace: {x_min: -0.5, x_max: 0.5, y_min: -0.5, y_max: 0.5}
obstacles:
  - vertices: [[0.2, -0.3], [0.3, -0.3], [0.3, 0.3], [0.2, 0.3]]
initial_configuration: [0.0, 0.0, 0.0, 0.0, 0.0]
goal: {configuration: [-0.2, 0.0, 0.0, 0.0, 0.0]}
schedule:
  - {duration_s: 10.0, velocity_command: [0.05, 0.0, 0.0, 0.0, 0.0], stiffness: [0, 0]}
"""


@pytest.fixture(scope="module")
def wall_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("collision") / "into_the_wall.yaml"
    path.write_text(INTO_THE_WALL)
    return path


@pytest.fixture(scope="module")
def wall_run(wall_file):
    scenario = load_scenario(wall_file)
    return scenario, simulate(scenario, controller="schedule")


def exact_clearances(scenario, configurations) -> np.ndarray:
    """shapely's distance of each exact footprint (geometry.footprint_polygon) to the obstacles
    and to the walls (0 once outside them), independent of the vectorised check."""
    ws = scenario.workspace
    room = box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    union = shapely.union_all(scenario.obstacle_polygons())
    out = []
    for q in configurations:
        fp = footprint_polygon(q, scenario.params.robot)
        walls = fp.distance(room.exterior) if room.contains(fp) else 0.0
        out.append(min(fp.distance(union), walls))
    return np.array(out)


def test_a_drive_into_a_wall_ends_at_the_touch_with_collision(wall_run):
    scenario, log = wall_run
    assert log.termination == "collision"
    assert log.time[-1] < 2.0  # at the touch, not at the schedule's end (10 s)
    exact = exact_clearances(scenario, log.configuration)
    # The last sample is the touching configuration: the exact footprint is within the bridge
    # bound's 1 mm of the wall; every sample before it is clear.
    assert exact[-1] <= 1e-3
    assert (exact[:-1] > 0.0).all()
    # It stopped at once: the robot moved at most one log period's drive past clear space.
    assert exact[-2] <= 0.05 * 0.05 + 1e-3


def test_min_clearance_against_shapely_on_the_logged_configurations(wall_run):
    scenario, log = wall_run
    exact = exact_clearances(scenario, log.configuration)
    logged = log.footprint_clearance[:, 0]
    # A lower bound of the exact distance, by under 1 mm (the bridge's round ends).
    assert (logged <= exact + 1e-9).all()
    assert (logged >= exact - 1e-3).all()
    assert log.min_clearance_m == pytest.approx(logged.min()) and log.min_clearance_m == 0.0
    assert log.min_clearance_m == pytest.approx(exact.min(), abs=1e-3)


def test_simulate_exits_5_on_a_collision(wall_file, tmp_path, capsys):
    assert COLLISION_EXIT == 5
    assert (
        main(["simulate", str(wall_file), "--controller", "schedule", "--out", str(tmp_path)]) == 5
    )
    summary = (tmp_path / "summary.md").read_text()
    assert "collision" in summary and "exit status 5" in summary


def test_help_documents_the_collision_exit(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "5 the robot's footprint met an obstacle" in out


def test_a_touch_is_a_failure_class_of_the_sweep(wall_run):
    scenario, log = wall_run
    row = _metrics(log, scenario)
    assert row["termination"] == "collision" and not row["success"]
    assert row["min_clearance_m"] == 0.0
    assert failure_class(row) == "collision"
    # A run that reached its goal but touched on the way (a start in contact, which the
    # witness cannot see cross) is a failure of the same class.
    touched = dict(row, termination="goal_reached", success=False)
    assert failure_class(touched) == "collision"
    reached = dict(
        row, termination="goal_reached", success=True, min_clearance_m=0.01, time_to_goal_s=5.0
    )
    slow = dict(
        reached, time_budget=True, termination="time_budget", success=False, time_to_goal_s=math.nan
    )
    assert failure_class(reached) is None and failure_class(slow) == "time_budget"
    error = dict(slow, termination="error")
    assert [r["termination"] for r in worst_runs([reached, slow, row, error])] == [
        "error",
        "collision",
        "time_budget",
        "goal_reached",
    ]
    assert FAILURE_CLASSES == ("error", "collision", "time_budget")
