"""End to end: the shipped default scenario through the diagram, open and closed loop."""

import math
import shutil

import numpy as np
import pytest
from same_runs import assert_same_run

from twosr_drake.diagrams.report import write_report
from twosr_drake.diagrams.simulation import (
    SimulationLog,
    diagram_loggers,
    make_simulation_diagram,
    simulate,
)
from twosr_drake.geometry import wrap_angle
from twosr_drake.scenario import Scenario, ScheduleStep, load_scenario


@pytest.fixture(scope="module")
def open_floor():
    from pathlib import Path

    return load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "open_floor.yaml")


@pytest.fixture(scope="module")
def closed_loop_log(open_floor):
    return simulate(open_floor)


def test_open_floor_closed_loop_reaches_the_goal(open_floor, closed_loop_log):
    log = closed_loop_log
    assert log.termination == "goal_reached"
    assert log.time[-1] < open_floor.duration_s
    q, goal = log.configuration[-1], np.asarray(open_floor.goal.configuration)
    control = open_floor.params.control
    assert np.linalg.norm(q[:2] - goal[:2]) <= control.position_tolerance_m
    assert abs(wrap_angle(q[2] - goal[2])) <= control.angle_tolerance_rad
    assert np.all(np.abs(q[3:] - goal[3:]) <= control.dkappa_min_per_m)
    # Both segments had to change shape: each melted and solidified at least once.
    assert np.all(log.stiffness_transitions() >= 2)
    assert np.all(log.stiffness[-1] == 0)


def test_open_floor_run_matches_its_record_within_the_stepping_tolerance(
    open_floor, closed_loop_log
):
    """Issue 18 item 8: the run of 8838dda (tests/same_runs.py) within its stated tolerance,
    on fewer integrator steps: a step per control period at most, plus the transitions' and
    the witnesses' stops (8838dda took 4041 steps, 22 per simulated second)."""
    assert_same_run(closed_loop_log, "open_floor", open_floor.params.control.control_period_s)
    steps = closed_loop_log.step_counts
    per_period = steps["integrator_steps"] * open_floor.params.control.control_period_s
    assert per_period / closed_loop_log.simulated_s < 1.6
    assert (
        steps["publishes"]
        <= closed_loop_log.simulated_s / open_floor.params.control.control_period_s + 2
    )


def test_closed_loop_respects_wheel_limits_and_holds_during_transitions(
    open_floor, closed_loop_log
):
    log = closed_loop_log
    w_max = open_floor.params.robot.wheel_speed_limit_rad_s
    assert np.abs(log.wheel_velocities).max() <= w_max * (1 + 1e-6)
    moving = np.abs(log.wheel_velocities).max(axis=1) > 1e-9
    assert moving.any()
    assert not np.any(moving & (log.transition_in_progress[:, 0] > 0.5))
    # While the wheels turn, the physical phase is the mode the MPC planned for.
    np.testing.assert_array_equal(log.stiffness[moving], log.mode[moving])


def test_open_floor_schedule_replay_follows_the_schedule(open_floor):
    log = simulate(open_floor, controller="schedule")
    assert log.termination == "schedule_complete"
    assert math.isclose(log.time[-1], open_floor.schedule_duration_s(), abs_tol=1e-9)
    # First step: rigid, constant body twist from q0 = 0: closed-form arc of {B}.
    step = open_floor.schedule[0]
    vx, vy, omega = step.velocity_command[:3]
    t = log.time[log.time < step.duration_s]  # the sample at the switch sees the next step
    theta = omega * t
    x = (vx * np.sin(theta) + vy * (np.cos(theta) - 1)) / omega
    y = (vx * (1 - np.cos(theta)) + vy * np.sin(theta)) / omega
    np.testing.assert_allclose(log.configuration[: len(t), 0], x, atol=1e-5)
    np.testing.assert_allclose(log.configuration[: len(t), 1], y, atol=1e-5)
    # Curvatures change only while their segment is physically flexible.
    dk = np.abs(np.diff(log.configuration[:, 3:5], axis=0))
    rigid = (log.stiffness[:-1] == 0) & (log.stiffness[1:] == 0)
    assert dk[rigid].max() < 1e-12
    assert log.configuration[-1, 3] > 1.0 and log.configuration[-1, 4] == 0.0


def test_diagram_is_named_and_holds_the_named_systems(open_floor):
    diagram = make_simulation_diagram(open_floor)
    assert diagram.get_name() == "twosr_open_floor"
    for name in ("station", "stiffness_fsm", "mm_controller", "mpc", "goal"):
        assert diagram.GetSubsystemByName(name).get_name() == name
    assert diagram.HasOutputPort("goal_reached")
    assert {
        "configuration",
        "stiffness",
        "believed_stiffness",
        "sensor_temperature",
        "velocity_command",
        "wheel_velocities",
        "target_reached",
        "solver_stats",
    } <= set(diagram_loggers(diagram))


def test_unknown_controller_and_missing_schedule_are_clear_errors():
    with pytest.raises(ValueError, match="unknown controller"):
        make_simulation_diagram(Scenario(schedule=[ScheduleStep()]), controller="nope")
    with pytest.raises(ValueError, match="no schedule"):
        make_simulation_diagram(Scenario(name="empty"), controller="schedule")


def test_a_run_that_cannot_finish_stops_at_its_time_budget():
    scenario = Scenario(name="budget")
    scenario.goal.configuration = [0.3, 0.0, 0.0, 0.0, 0.0]
    log = simulate(scenario, duration_s=1.0)
    assert log.termination == "time_budget"
    assert math.isclose(log.time[-1], 1.0)


def test_initial_temperatures_are_applied():
    scenario = Scenario(name="warm", initial_temperatures_degC=[50.0, 30.0])
    scenario.goal.configuration = [0.0] * 5
    log = simulate(scenario, duration_s=0.5)
    np.testing.assert_allclose(log.sensor_temperature[0], [50.0, 30.0])


def test_log_round_trips_through_npz(tmp_path, closed_loop_log):
    log = closed_loop_log
    loaded = SimulationLog.load(log.save(tmp_path / "log.npz"))
    np.testing.assert_array_equal(loaded.time, log.time)
    np.testing.assert_array_equal(loaded.configuration, log.configuration)
    np.testing.assert_array_equal(loaded.solve_times_s, log.solve_times_s)
    assert loaded.termination == log.termination and loaded.scenario_name == log.scenario_name


def test_report_writes_diagram_and_plots(tmp_path, open_floor, closed_loop_log):
    diagram = make_simulation_diagram(open_floor)
    files = write_report(closed_loop_log, diagram, open_floor, tmp_path)
    names = {f.name for f in files}
    assert {
        "log.npz",
        "configuration.png",
        "commands.png",
        "thermal.png",
        "overview.png",
        "trajectory.png",
        "summary.md",
    } <= names
    graph = "diagram.svg" if shutil.which("dot") else "diagram.dot"
    assert graph in names
    text = (tmp_path / graph).read_text()
    assert "station" in text and "mpc" in text
    for f in files:
        assert f.stat().st_size > 0
    assert "goal_reached" in (tmp_path / "summary.md").read_text()
