"""End to end: the shipped default scenario replays its schedule through the diagram."""

import math
import shutil

import numpy as np
import pytest

from twosr_drake.diagrams.report import write_report
from twosr_drake.diagrams.simulation import SimulationLog, make_simulation_diagram, simulate
from twosr_drake.scenario import Scenario, ScheduleStep, load_scenario


def test_open_floor_schedule_replay_matches_the_schedule(repo_root):
    scenario = load_scenario(repo_root / "scenarios" / "open_floor.yaml")
    log = simulate(scenario)
    assert log.termination == "schedule_complete"
    assert math.isclose(log.time[-1], scenario.schedule_duration_s(), abs_tol=1e-9)
    n = len(log.time)
    for name, width in (("configuration", 5), ("wheel_velocities", 4),
                        ("velocity_command", 5), ("stiffness", 2)):
        assert log.signals[name].shape == (n, width)
    # First step: rigid, constant body twist from q0 = 0: closed-form arc of {B}.
    step = scenario.schedule[0]
    vx, vy, omega = step.velocity_command[:3]
    t = log.time[log.time <= step.duration_s]
    theta = omega * t
    x = (vx * np.sin(theta) + vy * (np.cos(theta) - 1)) / omega
    y = (vx * (1 - np.cos(theta)) + vy * np.sin(theta)) / omega
    np.testing.assert_allclose(log.configuration[: len(t), 0], x, atol=1e-5)
    np.testing.assert_allclose(log.configuration[: len(t), 1], y, atol=1e-5)
    # The curvatures only change while their segment is commanded flexible.
    dk = np.abs(np.diff(log.configuration[:, 3:5], axis=0))
    rigid_both = (log.stiffness[:-1] == 0).all(axis=1) & (log.stiffness[1:] == 0).all(axis=1)
    assert dk[rigid_both].max() < 1e-12
    assert abs(log.configuration[-1, 3]) > 1.0 and abs(log.configuration[-1, 4]) > 1.0


def test_diagram_is_named_and_holds_the_station():
    scenario = Scenario(name="unit", schedule=[ScheduleStep(duration_s=1.0)])
    diagram, loggers = make_simulation_diagram(scenario)
    assert diagram.get_name() == "twosr_unit"
    assert diagram.GetSubsystemByName("station").get_name() == "station"
    assert set(loggers) >= {"configuration", "velocity_command", "stiffness", "wheel_velocities"}


def test_unknown_controller_and_missing_schedule_are_clear_errors():
    with pytest.raises(ValueError, match="unknown controller"):
        make_simulation_diagram(Scenario(schedule=[ScheduleStep()]), controller="nope")
    with pytest.raises(ValueError, match="no schedule"):
        make_simulation_diagram(Scenario(name="empty"))


def test_log_round_trips_through_npz(tmp_path):
    scenario = Scenario(name="rt", schedule=[ScheduleStep(duration_s=0.5, velocity_command=[0.01, 0, 0, 0, 0])])
    log = simulate(scenario)
    loaded = SimulationLog.load(log.save(tmp_path / "log.npz"))
    np.testing.assert_array_equal(loaded.time, log.time)
    np.testing.assert_array_equal(loaded.configuration, log.configuration)
    assert loaded.termination == log.termination and loaded.scenario_name == "rt"


def test_report_writes_diagram_and_plots(tmp_path, repo_root):
    scenario = load_scenario(repo_root / "scenarios" / "open_floor.yaml")
    log = simulate(scenario)
    diagram, _ = make_simulation_diagram(scenario)
    files = write_report(log, diagram, scenario, tmp_path)
    names = {f.name for f in files}
    assert {"log.npz", "configuration.png", "commands.png", "stiffness.png",
            "trajectory.png", "summary.md"} <= names
    graph = "diagram.svg" if shutil.which("dot") else "diagram.dot"
    assert graph in names
    text = (tmp_path / graph).read_text()
    assert "station" in text and "velocity_command" in text
    for f in files:
        assert f.stat().st_size > 0
