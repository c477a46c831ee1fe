"""End to end: the closed loop drives the VMMP plan of the heart scenarios to the goal.

Each run is the whole diagram (station, FSM, M&M controller, mode-switched MPC, VMMP source)
for up to the scenario's own time budget (900 s, the paper's trials took 2.5-11 min). The
checks read only the log and the scenario: the goal from the scenario file, w_max from the
parameters, collisions from ``robot_geometry`` footprints against the un-inflated obstacles
with shapely.

heart_1 crosses its sharp corner with the execution stage's rigid shortcuts (the straight robot
carried from one fitted pose to one 14 samples ahead), found only when following every fitted
sample finds no sequence.
"""

from __future__ import annotations


import numpy as np
import pytest
import shapely
from shapely.geometry import box

from twosr_drake.diagrams.simulation import simulate
from twosr_drake.geometry import robot_geometry, wrap_angle

HEARTS = ["heart_1", "heart_2", "heart_3", "heart_4"]


@pytest.fixture(scope="module")
def runs(heart_plans):
    return {name: (scenario, simulate(scenario, plan=plan))
            for name, (scenario, plan) in heart_plans.items()}


@pytest.mark.parametrize("name", HEARTS)
def test_reaches_the_goal_within_the_budget(runs, name):
    scenario, log = runs[name]
    assert log.termination == "goal_reached"
    assert log.time[-1] < scenario.duration_s
    q, goal = log.configuration[-1], np.asarray(scenario.goal.configuration)
    c = scenario.params.control
    assert np.hypot(*(q[:2] - goal[:2])) <= c.position_tolerance_m
    assert abs(wrap_angle(q[2] - goal[2])) <= c.angle_tolerance_rad
    assert np.all(np.abs(q[3:] - goal[3:]) <= c.dkappa_min_per_m)
    assert np.all(log.stiffness[-1] == 0)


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
def test_moving_robot_never_touches_an_obstacle(runs, name):
    scenario, log = runs[name]
    ws = scenario.workspace
    room = box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    union = shapely.union_all(scenario.obstacle_polygons() + [scenario.manipulandum_polygon()])
    moving = np.abs(log.wheel_velocities).max(axis=1) > 1e-9
    clearances = []
    for q in log.configuration[moving]:
        footprint = robot_geometry(q, scenario.params.robot).footprint()
        assert room.contains(footprint)
        clearances.append(footprint.distance(union))
    assert min(clearances) > 0.0, f"{name}: the moving robot touches an obstacle"
