"""The closed loop follows the planned path between waypoints, not only the waypoints."""

import dataclasses as dc

import numpy as np
import shapely

from twosr_drake.control.supervisor import Phase
from twosr_drake.diagrams.simulation import simulate
from twosr_drake.noise import NoiseParams
from twosr_drake.run_plan import plan_scenario
from twosr_drake.scenario import Goal, Obstacle, Scenario, Workspace


def test_the_moving_robot_stays_on_a_straight_multi_waypoint_plan():
    # A straight diagonal move with a turn (the planner splits it into 7 legs); the measured
    # noisy twin's slip differs between v_x, v_y and omega, so a robot that only aims at
    # each waypoint drifts off the line between them (3.9 mm on this case with the whole
    # horizon aimed at the waypoint). An obstacle far off makes the loop follow a VMMP plan.
    scenario = Scenario(
        name="straight_plan",
        workspace=Workspace(-0.5, 0.7, -0.5, 0.5),
        random_seed=3,
        obstacles=[Obstacle(vertices=[[0.0, 0.35], [0.1, 0.35], [0.1, 0.45], [0.0, 0.45]])],
        goal=Goal(configuration=[0.3, 0.15, 0.6, 0.0, 0.0]),
        noise=NoiseParams(preset="measured"),
        duration_s=40.0,
    )
    plan = plan_scenario(dc.replace(scenario, noise=NoiseParams()))
    waypoints = plan.waypoints
    assert len(waypoints) >= 5
    # The plan is one straight line: every waypoint on the start-goal segment.
    line = shapely.LineString(waypoints[[0, -1], :2])
    assert max(line.distance(shapely.Point(p)) for p in waypoints[:, :2]) < 1e-9
    log = simulate(scenario, plan=plan)
    assert log.termination == "goal_reached"
    moving = np.round(log.phase[:, 0]) == int(Phase.MOVE)
    off_path = np.array([line.distance(shapely.Point(p)) for p in log.configuration[moving, :2]])
    envelope = scenario.params.tracking.position_moving_m
    assert off_path.max() <= envelope
    assert off_path.max() <= 2.5e-3, off_path.max()
