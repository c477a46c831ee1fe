"""End to end: the whole task (traverse, grasp, transport) in the four heart fields.

heart_1..4 are the paper's Fig. 6 kind of clutter with the heart as the manipulandum and a
transport path out of the field (issue 9). Each run is the whole diagram (station with the
object's MultibodyPlant, FSM, M&M controller, MPC, VMMP source of the traverse's plan, task
supervisor, transport controller) for up to the scenario's own time budget. The checks read
only the log and the scenario file: the path end from the transport block, w_max from the
parameters, the wheel-inclusive footprint and the object's outline at its logged poses with
shapely against the un-inflated obstacles and the walls (tests/independent_checks.py, not the
planner's clearance code).

What "never touches" means for a grasp (issue 8's clearance check carried over to the task):
while the wheels turn the robot keeps clearance > 0 to every obstacle and wall all the way,
and to the object until the final-contact phase begins (the traverse and the pre-grasp must
not disturb it; from then on the bridge presses on it by design, which the contact model's
own tests and test_grasp_task.py's overlap bound cover). The pushed object keeps clearance > 0
to the obstacles too. The traverse alone (to the approach configuration) is the planner's case:
tests/twosr_drake/planning plans it through the heart_plans fixture.
"""

from __future__ import annotations

import numpy as np
import pytest
from independent_checks import assert_task_log_clear
from same_runs import assert_same_run

from twosr_drake.diagrams.simulation import simulate
from twosr_drake.task import TaskPhase

HEARTS = ["heart_1", "heart_2", "heart_3", "heart_4"]
PATH_END_TOLERANCE_M = 0.018
"""Issue 9 / the spec: the task stops when the object is within 0.018 m of the path end."""
DISPLACEMENT_BEFORE_CONTACT_M = 0.005
"""Issue 9: the approach must not move the object by more than 5 mm."""

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def runs(heart_tasks):
    return {name: (run.scenario, simulate(run)) for name, run in heart_tasks.items()}


@pytest.mark.parametrize("name", HEARTS)
def test_task_completes_with_the_object_at_the_path_end(runs, name):
    scenario, log = runs[name]
    assert log.termination == "task_complete", f"{name}: {log.termination}"
    assert log.time[-1] < scenario.duration_s
    end = np.asarray(scenario.transport.control_points[-1], dtype=float)
    assert np.hypot(*(log.object_pose[-1, :2] - end)) <= PATH_END_TOLERANCE_M
    phases = np.round(log.task_phase[:, 0]).astype(int)
    assert np.all(np.diff(phases) >= 0) and set(phases) == {int(p) for p in TaskPhase}
    before = phases < TaskPhase.FINAL_CONTACT
    start = np.asarray(scenario.manipulandum.pose[:2], dtype=float)
    assert np.hypot(*(log.object_pose[before, :2] - start).T).max() <= DISPLACEMENT_BEFORE_CONTACT_M


@pytest.mark.parametrize("name", HEARTS)
def test_wheels_within_limits_and_still_during_transitions(runs, name):
    scenario, log = runs[name]
    w_max = scenario.params.robot.wheel_speed_limit_rad_s
    assert np.abs(log.wheel_velocities).max() <= w_max * (1 + 1e-6)
    moving = np.abs(log.wheel_velocities).max(axis=1) > 1e-9
    assert moving.any()
    assert not np.any(moving & (log.transition_in_progress[:, 0] > 0.5))
    # Few transitions: the paper's trials needed 2-10 phase changes per segment.
    assert np.all(log.stiffness_transitions() <= 12)


@pytest.mark.parametrize("name", HEARTS)
def test_moving_robot_touches_nothing_but_the_grasped_object(runs, name):
    scenario, log = runs[name]
    clear = assert_task_log_clear(log, scenario)
    assert min(clear.values()) > 0.0


@pytest.mark.parametrize("name", HEARTS)
def test_the_run_matches_its_record_within_the_stepping_tolerance(runs, name):
    """Issue 18 item 8: the run of 8838dda (tests/same_runs.py) within its stated tolerance."""
    scenario, log = runs[name]
    assert_same_run(log, name, scenario.params.control.control_period_s)
