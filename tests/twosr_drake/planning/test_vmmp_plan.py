"""The whole VMMP pipeline on the shipped scenarios (paper 4, 5.1).

Checks are independent of the planner: footprints from the geometry against the un-inflated
obstacles with shapely, curvature limits from the robot parameters, control-point residuals
recomputed from the configurations.

Residual bound: every control point of every fitted configuration lies within 20 mm of its
path sample (params.planning.fit_residual_limit_m, the bound the planner itself enforces), and
within 2 mm at the final sample, so the plan ends on the scenario's goal.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from twosr_drake.geometry import control_points, robot_geometry
from twosr_drake.planning import PlanningError, pipeline, plan_vmmp
from twosr_drake.planning.execution import ExecutionPlan
from twosr_drake.planning.keyconfigs import interpolate_key_configurations
from twosr_drake.planning.plotting import write_plan_figures
from twosr_drake.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
HEARTS = [f"heart_{i}" for i in range(1, 5)]
RESIDUAL_BOUND_M = 0.020
FINAL_RESIDUAL_BOUND_M = 0.002


@pytest.fixture(scope="module")
def plans(heart_plans):
    return heart_plans


def obstacles_of(scenario):
    return scenario.obstacle_polygons() + [scenario.manipulandum_polygon()]


def assert_collision_free(configurations, scenario, what):
    params = scenario.params
    ws = scenario.workspace
    room = box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    union = shapely.union_all(obstacles_of(scenario))
    for i, q in enumerate(configurations):
        footprint = robot_geometry(q, params.robot).footprint()
        assert not footprint.intersects(union), f"{scenario.name}: {what} {i} collides"
        assert room.contains(footprint), f"{scenario.name}: {what} {i} leaves the workspace"


@pytest.mark.parametrize("name", HEARTS)
def test_fitted_and_interpolated_configurations_are_collision_free(plans, name):
    scenario, plan = plans[name]
    assert_collision_free(plan.configurations, scenario, "fitted configuration")
    waypoints = interpolate_key_configurations(plan.key_configurations, params=scenario.params)
    assert_collision_free(waypoints, scenario, "interpolated configuration")


@pytest.mark.parametrize("name", HEARTS)
def test_curvatures_within_limits_and_residuals_bounded(plans, name):
    scenario, plan = plans[name]
    limit = np.pi / (2 * scenario.params.robot.segment_length_m)
    assert np.all(np.abs(plan.configurations[:, 3:]) <= limit + 1e-9)
    assert np.all(np.abs(plan.key_configurations[:, 3:]) <= limit + 1e-9)
    order = [0, 1, 2] if plan.front == "head" else [2, 1, 0]
    targets = np.stack([plan.smoothed.front, plan.smoothed.middle, plan.smoothed.rear], axis=1)
    residuals = np.array([np.linalg.norm(control_points(q, scenario.params.robot)[order] - t, axis=1)
                          for q, t in zip(plan.configurations, targets)])
    assert np.allclose(residuals, plan.fit_residuals_m, atol=1e-9)
    assert residuals.max() <= RESIDUAL_BOUND_M, residuals.max()
    assert residuals[-1].max() <= FINAL_RESIDUAL_BOUND_M
    # the last sample is the goal's own control points
    goal_points = control_points(np.asarray(scenario.goal.configuration), scenario.params.robot)
    assert np.allclose(targets[-1], goal_points[order], atol=1e-9)


@pytest.mark.parametrize("name", HEARTS)
def test_scenarios_need_a_shape_change(plans, name):
    # A straight robot laid along the planned middle path, tangent to it, collides somewhere:
    # the passage is narrower than the straight body's swept width, so the plan must bend.
    scenario, plan = plans[name]
    union = shapely.union_all(obstacles_of(scenario))
    middle = plan.smoothed.middle
    heading = np.arctan2(*np.gradient(middle, axis=0).T[::-1])
    if plan.front == "head":
        heading = heading + np.pi
    straight = [np.array([p[0], p[1], h, 0.0, 0.0]) for p, h in zip(middle, heading)]
    assert any(robot_geometry(q, scenario.params.robot).footprint().intersects(union)
               for q in straight)
    assert np.max(np.abs(plan.configurations[:, 3:])) > scenario.params.planning.key_curvature_eta_per_m


def test_plan_starts_straight_and_keeps_stage_outputs(plans, tmp_path):
    scenario, plan = plans["heart_1"]
    assert np.allclose(plan.key_configurations[0][3:], 0.0)
    assert np.allclose(plan.key_configurations[0][:3], scenario.initial_configuration[:3])
    assert set(plan.timings_s) == {"voronoi", "traversable", "paths", "coordination",
                                   "smoothing", "fitting", "keyconfigs", "execution"}
    assert plan.graph.number_of_edges() > plan.traversable.number_of_edges() > 0
    files = write_plan_figures(plan, scenario, tmp_path)
    assert len(files) == 3 and all(f.stat().st_size > 0 for f in files)


def test_no_passage_raises_planning_error_naming_the_stage():
    scenario = load_scenario(SCENARIOS / "no_passage.yaml")
    with pytest.raises(PlanningError) as info:
        plan_vmmp(scenario)
    assert info.value.stage == "paths"
    assert str(info.value).startswith("paths: ") and "reachable" in str(info.value)


def test_colliding_fallback_waypoints_raise_planning_error_naming_execution(monkeypatch):
    """The last-resort interpolation of Q* is refused when its waypoints touch an obstacle."""
    def colliding(configurations, *args, **kwargs):
        return ExecutionPlan(waypoints=np.asarray(configurations), blocks=[], reshape_waypoints=[],
                             min_clearance_m=0.0, fallback=True)

    monkeypatch.setattr(pipeline, "plan_execution", colliding)
    with pytest.raises(PlanningError) as raised:
        plan_vmmp(load_scenario(SCENARIOS / "heart_4.yaml"))
    assert raised.value.stage == "execution"
