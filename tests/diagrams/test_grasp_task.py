"""End to end: the whole A -> B -> C task on the shipped open-floor scenarios.

Each run is the full diagram (station with the object's MultibodyPlant, FSM, M&M controller,
MPC, VMMP source, task supervisor, transport controller). The checks read only the log and the
scenario file: the path end from the transport block, w_max from the parameters, overlaps from
shapely outlines of the robot footprint and of the object at its logged poses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from independent_checks import object_outline
from same_runs import assert_same_run

from twosr_drake.diagrams.simulation import simulate
from twosr_drake.geometry import robot_geometry
from twosr_drake.scenario import load_scenario
from twosr_drake.task import TaskPhase

OPEN_FLOOR = ["grasp_heart", "grasp_bean", "grasp_ellipse"]
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in OPEN_FLOOR:
        scenario = load_scenario(SCENARIOS / f"{name}.yaml")
        out[name] = (scenario, simulate(scenario))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", OPEN_FLOOR)
def test_task_completes_with_the_object_at_the_path_end(runs, name):
    scenario, log = runs[name]
    assert log.termination == "task_complete"
    end = np.asarray(scenario.transport.control_points[-1])
    assert np.hypot(*(log.object_pose[-1, :2] - end)) <= 0.018
    phases = np.round(log.task_phase[:, 0]).astype(int)
    assert np.all(np.diff(phases) >= 0)  # the phases come in order
    assert set(phases) == {int(p) for p in TaskPhase}
    # the object moved only once the robot was in contact: not before the final contact
    before = phases < TaskPhase.FINAL_CONTACT
    assert np.hypot(*(log.object_pose[before, :2] - log.object_pose[0, :2]).T).max() <= 0.005
    # and the robot carried it most of the way along the path
    assert np.hypot(*(log.object_pose[-1, :2] - log.object_pose[0, :2])) > 0.5


@pytest.mark.slow
@pytest.mark.parametrize("name", OPEN_FLOOR)
def test_pre_grasp_shape_and_limits(runs, name):
    scenario, log = runs[name]
    phases = np.round(log.task_phase[:, 0]).astype(int)
    w_max = scenario.params.robot.wheel_speed_limit_rad_s
    assert np.abs(log.wheel_velocities).max() <= w_max * (1 + 1e-6)
    # both segments rigid again from the final contact on, bent toward the object
    grasped = phases >= TaskPhase.FINAL_CONTACT
    assert np.all(log.stiffness[grasped] == 0)
    assert np.all(log.configuration[grasped][:, 3:] > 0)
    # the bridge never passes through the object: at every controller instant (the object
    # updates one plant step before it) the robot's footprint overlaps the object's outline by
    # less than a contact's penetration
    period = scenario.params.object.update_period_s
    at_update = np.abs(log.time / period - np.round(log.time / period)) < 1e-6
    for q, pose in zip(log.configuration[at_update], log.object_pose[at_update]):
        overlap = (
            robot_geometry(q, scenario.params.robot)
            .footprint()
            .intersection(object_outline(scenario, pose))
            .area
        )
        assert overlap < 5e-5, f"{name}: overlap {overlap:.2e} m^2"


@pytest.mark.slow
def test_report_has_the_task_figures_and_metrics_match_an_independent_path(runs, tmp_path):
    """task_metrics' tracking error against shapely distances to the Bezier curve written out
    from its Bernstein form here; the report writes grasp.png, transport.png and the lines."""
    from shapely.geometry import LineString, Point

    from twosr_drake.diagrams.report import write_report
    from twosr_drake.diagrams.simulation import make_simulation_diagram
    from twosr_drake.diagrams.task_report import task_metrics

    scenario, log = runs["grasp_heart"]
    p = np.asarray(scenario.transport.control_points, dtype=float)
    s = np.linspace(0, 1, 2001)[:, None]
    curve = LineString(
        (1 - s) ** 3 * p[0] + 3 * (1 - s) ** 2 * s * p[1] + 3 * (1 - s) * s**2 * p[2] + s**3 * p[3]
    )
    transport = np.round(log.task_phase[:, 0]) == TaskPhase.TRANSPORT
    errors = [curve.distance(Point(xy)) for xy in log.object_pose[transport, :2]]
    metrics = task_metrics(log, scenario)
    # the metric uses the 100-point polyline: within its chord error of the curve
    assert metrics.tracking_error_mean_m == pytest.approx(np.mean(errors), abs=5e-4)
    assert metrics.tracking_error_max_m == pytest.approx(np.max(errors), abs=5e-4)
    files = write_report(log, make_simulation_diagram(scenario), scenario, tmp_path)
    names = {f.name for f in files}
    assert {"grasp.png", "transport.png", "trajectory.png"} <= names
    summary = (tmp_path / "summary.md").read_text()
    assert "task completed: yes" in summary and "tracking error" in summary


@pytest.mark.slow
@pytest.mark.parametrize("name", OPEN_FLOOR)
def test_the_run_matches_its_record_within_the_stepping_tolerance(runs, name):
    """Issue 18 item 8: the run of 8838dda (tests/same_runs.py) within its stated tolerance."""
    scenario, log = runs[name]
    assert_same_run(log, name, scenario.params.control.control_period_s)


@pytest.mark.slow
def test_the_bend_into_the_grasp_shape_leaves_a_held_out_heart_alone():
    """Tuning case 1005 (the head segment used to swing into the heart while bending: 7.6 mm
    moved before contact): from the log alone, the wheel-inclusive footprint never touches the
    object before the final contact and the object stays put until then."""
    from independent_checks import assert_task_log_clear

    from twosr_drake.task_cases import grasp_task_case

    scenario = grasp_task_case(1005)
    log = simulate(scenario)
    assert log.termination == "task_complete"
    assert assert_task_log_clear(log, scenario)["object"] > 0.0
    before = np.round(log.task_phase[:, 0]) < TaskPhase.FINAL_CONTACT
    assert np.hypot(*(log.object_pose[before, :2] - log.object_pose[0, :2]).T).max() <= 0.005
