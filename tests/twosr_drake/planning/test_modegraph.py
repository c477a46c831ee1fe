"""The execution stage's (pose, shape) mode-graph search and its rigid moves.

Plans are judged by independent geometry (conftest.check_waypoints: robot_geometry footprints
against the un-inflated obstacles with shapely, densely along every rigid move), reshape
counts are recounted from the waypoints with the supervisor's rule (|dkappa| > dkappa_min),
and time figures against bounds computed here from the velocity limits and the thermal model.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from twosr_drake import thermal
from twosr_drake.geometry import robot_geometry, wrap_angle
from twosr_drake.params import Params
from twosr_drake.planning import plan_vmmp
from twosr_drake.planning.modegraph import achieved_duration_s, plan_mode_graph
from twosr_drake.planning.rigid import RigidMove, RigidQueryStats, ShapeCheck, push_from_obstacles
from twosr_drake.scenario import load_scenario

HEARTS = [f"heart_{i}" for i in range(1, 5)]
SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def reshapes_of(waypoints, params):
    dk = np.abs(np.diff(waypoints[:, 3:5], axis=0)).max(axis=1)
    return np.flatnonzero(dk > params.control.dkappa_min_per_m) + 1


@pytest.mark.parametrize("name", HEARTS)
def test_heart_waypoints_clear_the_obstacles_along_every_move(heart_plans, check_waypoints, name):
    scenario, plan = heart_plans[name]
    check_waypoints(plan.waypoints, scenario)


@pytest.mark.parametrize("name", HEARTS)
def test_shapes_change_in_place_and_waypoints_are_apart(heart_plans, name):
    scenario, plan = heart_plans[name]
    params, w = scenario.params, plan.waypoints
    for k in reshapes_of(w, params):
        np.testing.assert_allclose(w[k, :3], w[k - 1, :3], atol=1e-9)
    c = params.control
    for a, b in zip(w[:-1], w[1:]):
        assert (
            np.hypot(*(b[:2] - a[:2])) > c.position_tolerance_m
            or abs(wrap_angle(b[2] - a[2])) > c.angle_tolerance_rad
            or np.abs(b[3:5] - a[3:5]).max() > c.dkappa_min_per_m
        )


@pytest.mark.parametrize("name", HEARTS)
def test_expected_duration_is_at_least_the_straight_line_at_full_speed(heart_plans, name):
    scenario, plan = heart_plans[name]
    c = scenario.params.control
    start, goal = (
        np.asarray(scenario.initial_configuration),
        np.asarray(scenario.goal.configuration),
    )
    bound = np.hypot(*(goal[:2] - start[:2])) / math.hypot(*c.rigid_velocity_limits[:2])
    assert bound < plan.expected_duration_s < 20 * bound


def test_a_bend_the_fit_made_in_an_open_room_is_no_reshape():
    params = Params()
    guide = np.column_stack(
        [
            np.zeros(11),
            np.linspace(0.0, 0.5, 11),
            np.full(11, np.pi / 2),
            np.zeros(11),
            np.zeros(11),
        ]
    )
    guide[5, 3:5] = [8.0, -8.0]
    plan = plan_mode_graph(
        guide[0],
        guide[-1],
        [],
        (-1.0, -1.0, 1.0, 1.0),
        params,
        guide_configurations=guide,
        key_indices=[5],
    )
    assert len(reshapes_of(plan.waypoints, params)) == 0
    assert np.all(plan.waypoints[:, 3:5] == 0.0)


def test_a_bent_goal_costs_the_melt_and_solidify_times_from_the_start_temperature():
    # open_floor's goal bends both segments: one reshape, whose time is at least each bent
    # segment's melt from the start temperature plus its solidify from the melt threshold.
    scenario = load_scenario(SCENARIOS / "open_floor.yaml")
    params = scenario.params
    goal = np.asarray(scenario.goal.configuration)

    def plan_from(start_degC):
        return plan_mode_graph(
            scenario.initial_configuration,
            goal,
            [],
            (
                scenario.workspace.x_min,
                scenario.workspace.y_min,
                scenario.workspace.x_max,
                scenario.workspace.y_max,
            ),
            params,
            start_temperatures_degC=[start_degC, start_degC],
        )

    cold, warm = plan_from(20.0), plan_from(55.0)
    assert len(reshapes_of(cold.waypoints, params)) == 1
    lower = max(
        thermal.transition_duration_s(j, 20.0, True, params)
        + thermal.transition_duration_s(j, params.fsm.melt_threshold_degC, False, params)
        for j in (1, 2)
    )
    assert cold.expected_duration_s > lower
    assert warm.expected_duration_s < cold.expected_duration_s


def test_shape_check_agrees_with_shapely_distances():
    params = Params()
    rng = np.random.default_rng(3)
    obstacles = [box(-0.1, -0.1, 0.05, 0.0), box(0.1, 0.1, 0.2, 0.3)]
    workspace = (-0.5, -0.5, 0.5, 0.5)
    margin = 0.01
    union, room = shapely.union_all(obstacles), box(*workspace)
    shape = (6.0, -3.0)
    check = ShapeCheck(shape, shapely.STRtree(obstacles), workspace, params, margin)
    poses = np.column_stack([rng.uniform(-0.35, 0.35, (300, 2)), rng.uniform(-np.pi, np.pi, 300)])
    free = check.free(poses)
    for pose, ok in zip(poses, free):
        footprint = robot_geometry(np.r_[pose, shape], params.robot).footprint()
        d = (
            min(footprint.distance(union), footprint.distance(room.exterior))
            if room.contains(footprint)
            else 0.0
        )
        # the grown outline's chords cut its round corners by under 8 % of the margin
        if d >= margin:
            assert ok, (pose, d)
        if d < 0.92 * margin:
            assert not ok, (pose, d)
    assert 0 < free.sum() < len(free)


def test_a_rigid_move_turns_the_body_to_pass_a_gap_shorter_than_it():
    # A wall across the room with a 0.12 m gap: the 0.33 m straight robot, lying across the
    # gap at the start, must turn to pass it lengthwise. (A narrow passage for a sampling
    # planner: the iteration limit is generous, the query returns once it has a path; the
    # query is seeded, so the verdict is the same on any machine at any load.)
    params = Params()
    params.planning.rigid.free_iterations = 20000
    workspace = (-0.5, -0.5, 0.5, 0.5)
    wall = [box(-0.5, -0.02, -0.06, 0.02), box(0.06, -0.02, 0.5, 0.02)]
    check = ShapeCheck((0.0, 0.0), shapely.STRtree(wall), workspace, params, 0.005)
    start, goal = np.array([0.0, -0.3, 0.0]), np.array([0.0, 0.3, 0.0])
    poses = RigidMove(check, start, goal, params).plan(params.planning.rigid.free_iterations)
    assert poses is not None
    np.testing.assert_allclose(poses[[0, -1]], [start, goal])
    union = shapely.union_all(wall)
    for a, b in zip(poses[:-1], poses[1:]):
        delta = b - a
        delta[2] = wrap_angle(delta[2])
        for t in np.linspace(0.0, 1.0, 41):
            q = np.r_[a + t * delta, 0.0, 0.0]
            assert not robot_geometry(q, params.robot).footprint().intersects(union)
    crossing = poses[np.argmin(np.abs(poses[:, 1]))]
    assert abs(math.cos(crossing[2])) < 0.5  # lengthwise through the gap


def test_a_move_not_found_in_few_iterations_is_found_when_asked_again():
    # The same 0.12 m gap; a handful of iterations cannot find the lengthwise turn, and the
    # move asked again resumes its query (the work adds up) until it has a path, which an
    # independent shapely check finds clear.
    params = Params()
    workspace = (-0.5, -0.5, 0.5, 0.5)
    wall = [box(-0.5, -0.02, -0.06, 0.02), box(0.06, -0.02, 0.5, 0.02)]
    check = ShapeCheck((0.0, 0.0), shapely.STRtree(wall), workspace, params, 0.005)
    move = RigidMove(check, [0.0, -0.3, 0.0], [0.0, 0.3, 0.0], params)
    stats = RigidQueryStats()
    assert move.plan(5, stats) is None and not move.impossible
    asked = 1
    while move.poses is None and asked < 400:
        move.plan(100, stats)
        asked += 1
    assert move.poses is not None and asked > 1
    assert stats.queries == 1 and 5 < stats.iterations <= 5 + 100 * (asked - 1)
    union = shapely.union_all(wall)
    for a, b in zip(move.poses[:-1], move.poses[1:]):
        delta = b - a
        delta[2] = wrap_angle(delta[2])
        for t in np.linspace(0.0, 1.0, 41):
            q = np.r_[a + t * delta, 0.0, 0.0]
            assert not robot_geometry(q, params.robot).footprint().intersects(union)


def test_a_move_whose_end_collides_is_impossible():
    params = Params()
    check = ShapeCheck(
        (0.0, 0.0),
        shapely.STRtree([box(-0.05, 0.25, 0.05, 0.35)]),
        (-0.5, -0.5, 0.5, 0.5),
        params,
        0.005,
    )
    move = RigidMove(check, [0.0, -0.3, 0.0], [0.0, 0.3, 0.0], params)
    assert move.impossible and move.plan(1000) is None


def test_pushing_raises_the_clearance_of_a_path_and_keeps_it_free():
    params = Params()
    workspace = (-0.5, -0.5, 0.5, 0.5)
    right = (
        robot_geometry(np.array([0.0, 0.0, np.pi / 2, 0.0, 0.0]), params.robot)
        .footprint()
        .bounds[2]
    )
    obstacle = [box(right + 0.010, -0.1, 0.3, 0.1)]  # 10 mm from the straight robot along y
    tree = shapely.STRtree(obstacle)
    check = ShapeCheck((0.0, 0.0), tree, workspace, params, 0.005)
    poses = np.column_stack([np.zeros(9), np.linspace(-0.3, 0.3, 9), np.full(9, np.pi / 2)])

    def clearance(p):
        return np.array(
            [
                robot_geometry(np.r_[q, 0.0, 0.0], params.robot).footprint().distance(obstacle[0])
                for q in p
            ]
        )

    before = clearance(poses).min()
    pushed = push_from_obstacles(check, poses, clearance, params)
    assert clearance(pushed).min() > before + 0.002
    np.testing.assert_allclose(pushed[[0, -1]], poses[[0, -1]])
    assert check.free(pushed).all()


def test_plan_of_a_scenario_records_its_expected_duration():
    scenario = load_scenario(SCENARIOS / "open_floor.yaml")
    plan = plan_vmmp(scenario)
    assert plan.expected_duration_s == plan.execution.expected_duration_s > 0


_PLAN_IN_A_FRESH_PROCESS = """
import json, sys, threading, time
from twosr_drake.planning import fields, pipeline
from twosr_drake.planning.modegraph import achieved_duration_s, plan_mode_graph


def plan(seed, heading):
    # The search alone, from the start straight to the goal (no guide poses): the field's
    # obstacles block that move, so it is planned with OMPL whatever the guide stages do.
    scenario = fields.real_field(seed, heading)
    ws = scenario.workspace
    return plan_mode_graph(scenario.initial_configuration, scenario.goal.configuration,
                           pipeline.scenario_obstacles(scenario),
                           (ws.x_min, ws.y_min, ws.x_max, ws.y_max), scenario.params)


if sys.argv[1] == "loaded":
    # A busy thread takes the interpreter half of the time, and another field planned
    # first draws from OMPL's generators: neither may change the plan.
    stop = time.monotonic() + 600.0
    threading.Thread(target=lambda: [None for _ in iter(lambda: time.monotonic() > stop, True)],
                     daemon=True).start()
    plan(3, 0.0)
result = plan(2, 0.0)
print(json.dumps({"waypoints": [[float.hex(float(v)) for v in row] for row in result.waypoints],
                  "ompl_iterations": result.ompl_iterations}))
"""


@pytest.mark.slow
def test_a_cluttered_field_gets_the_same_plan_in_any_process_at_any_load():
    # field_2_0's start-to-goal move needs OMPL; plans from two fresh interpreters, one of
    # them busy and with another plan made before, must be equal to the last bit.
    env = {**os.environ, "PYTHONHASHSEED": "random"}
    runs = [
        subprocess.run(
            [sys.executable, "-c", _PLAN_IN_A_FRESH_PROCESS, mode],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
            check=True,
        )
        for mode in ("quiet", "loaded")
    ]
    quiet, loaded = (json.loads(r.stdout.strip().splitlines()[-1]) for r in runs)
    assert quiet["ompl_iterations"] > 0
    assert loaded == quiet


def test_the_search_budget_decides_whether_a_query_runs_not_how_far():
    # The 0.12 m gap again, with a search budget of one RRTConnect iteration: the one query
    # the search starts within its budget runs whole (free_iterations), where a query cut
    # to the budget's remainder got one iteration and the search gave up on the move it
    # needed (real_field 20 at pi/2 ran out so). The plan is judged by shapely, densely.
    params = Params()
    params.planning.rigid.free_iterations = 20000
    params.planning.search.max_ompl_iterations = 1
    params.planning.margin.ompl_iterations = 1
    workspace = (-0.5, -0.5, 0.5, 0.5)
    wall = [box(-0.5, -0.02, -0.06, 0.02), box(0.06, -0.02, 0.5, 0.02)]
    start, goal = [0.0, -0.3, 0.0, 0.0, 0.0], [0.0, 0.3, 0.0, 0.0, 0.0]
    plan = plan_mode_graph(start, goal, wall, workspace, params)
    assert 1 < plan.ompl_iterations <= params.planning.rigid.free_iterations
    np.testing.assert_allclose(plan.waypoints[[0, -1]], [start, goal])
    union = shapely.union_all(wall)
    for a, b in zip(plan.waypoints[:-1], plan.waypoints[1:]):
        delta = b - a
        delta[2] = wrap_angle(delta[2])
        for t in np.linspace(0.0, 1.0, 41):
            assert not robot_geometry(a + t * delta, params.robot).footprint().intersects(union)


def test_a_robot_achieving_part_of_its_commands_takes_longer_along_the_same_waypoints():
    # A 0.3 m slide along {B}'s x, timed by hand: trapezoidal from rest to rest at the
    # achieved limits (efficiency x the MPC's velocity and rate limits), plus the source's
    # two update periods; the ideal robot's time is the plan's own estimate.
    params = Params()
    waypoints = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [0.3, 0.0, 0.0, 0.0, 0.0]])
    latency_s = 2.0 * params.planning.source.update_period_s

    def by_hand(gain):
        v = params.control.rigid_velocity_limits[0] * gain
        a = params.control.rigid_rate_limits[0] * gain
        assert 0.3 > v * v / a  # the move reaches its cruise speed
        return 0.3 / v + v / a + latency_s

    assert achieved_duration_s(waypoints, params) == pytest.approx(by_hand(1.0))
    params.robot.efficiency.rigid = [0.42, 0.54, 0.59]
    assert achieved_duration_s(waypoints, params) == pytest.approx(by_hand(0.42))
    scenario = load_scenario(SCENARIOS / "pocket_1.yaml")
    plan = plan_vmmp(scenario)
    assert achieved_duration_s(plan.waypoints, scenario.params) == pytest.approx(
        plan.expected_duration_s, rel=1e-12
    )
