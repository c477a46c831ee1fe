"""The whole VMMP pipeline on the shipped scenarios (paper 4, 5.1).

Checks are independent of the planner: footprints from the geometry against the un-inflated
obstacles with shapely, curvature limits from the robot parameters, control-point residuals
recomputed from the configurations.

The fit (stage 6) is VMMP's guide, no longer a gate: its residuals are recomputed from the
configurations and must be the ones it reports, and within 2 mm at the final sample, so the
guide ends on the scenario's goal. The plan itself is its waypoints (test_modegraph.py).
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest
import shapely

from twosr_drake.geometry import control_points, robot_geometry
from twosr_drake.planning import PlanningError, plan_vmmp
from twosr_drake.planning.pipeline import plan_guide
from twosr_drake.planning.plotting import write_plan_figures
from twosr_drake.scenario import load_scenario
from twosr_drake.scenario_view import view_of

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
HEARTS = [f"heart_{i}" for i in range(1, 5)]
FINAL_RESIDUAL_BOUND_M = 0.002


@pytest.fixture(scope="module")
def plans(heart_plans):
    return heart_plans


def obstacles_of(scenario):
    return scenario.obstacle_polygons() + [scenario.manipulandum_polygon()]


@pytest.mark.parametrize("name", HEARTS)
def test_curvatures_within_limits_and_residuals_recomputed(plans, name):
    scenario, plan = plans[name]
    limit = np.pi / (2 * scenario.params.robot.segment_length_m)
    assert np.all(np.abs(plan.configurations[:, 3:]) <= limit + 1e-9)
    assert np.all(np.abs(plan.key_configurations[:, 3:]) <= limit + 1e-9)
    order = [0, 1, 2] if plan.front == "head" else [2, 1, 0]
    targets = np.stack([plan.smoothed.front, plan.smoothed.middle, plan.smoothed.rear], axis=1)
    residuals = np.array(
        [
            np.linalg.norm(control_points(q, scenario.params.robot)[order] - t, axis=1)
            for q, t in zip(plan.configurations, targets)
        ]
    )
    assert np.allclose(residuals, plan.fit_residuals_m, atol=1e-9)
    assert residuals[-1].max() <= FINAL_RESIDUAL_BOUND_M
    # the last sample is the goal's own control points
    goal_points = control_points(np.asarray(scenario.goal.configuration), scenario.params.robot)
    assert np.allclose(targets[-1], goal_points[order], atol=1e-9)


NARROW_ROUTES = ["heart_1", "heart_3", "heart_4"]
"""Heart fields whose traverse route is narrower than the straight body tangent to it. Not
heart_2: its grasp pushes the heart to the right, so the traverse ends left of the heart
heading down (the grasp's approach configuration), and its route through the chicane clears
the straight body tangent to it (its guide still bends: the second assertion)."""


@pytest.mark.parametrize("name", HEARTS)
def test_the_straight_robot_tangent_to_the_route_collides_and_the_guide_bends(plans, name):
    # A straight robot laid along the planned middle path, tangent to it, collides somewhere:
    # the passage is narrower than the straight body's swept width, so the guide fit bends
    # (the mode-graph search may still cross rigidly, turning the straight body off the route).
    scenario, plan = plans[name]
    union = shapely.union_all(obstacles_of(scenario))
    middle = plan.smoothed.middle
    heading = np.arctan2(*np.gradient(middle, axis=0).T[::-1])
    if plan.front == "head":
        heading = heading + np.pi
    straight = [np.array([p[0], p[1], h, 0.0, 0.0]) for p, h in zip(middle, heading)]
    collides = any(
        robot_geometry(q, scenario.params.robot).footprint().intersects(union) for q in straight
    )
    assert collides == (name in NARROW_ROUTES)
    # a bend the supervisor would make, not a ripple
    assert np.max(np.abs(plan.configurations[:, 3:])) > 2 * scenario.params.control.dkappa_min_per_m


def test_plan_starts_straight_and_keeps_stage_outputs(plans, tmp_path):
    scenario, plan = plans["heart_1"]
    assert np.allclose(plan.key_configurations[0][3:], 0.0)
    assert np.allclose(plan.key_configurations[0][:3], scenario.initial_configuration[:3])
    assert set(plan.timings_s) == {
        "voronoi",
        "traversable",
        "paths",
        "coordination",
        "smoothing",
        "fitting",
        "keyconfigs",
        "execution",
    }
    assert plan.graph.number_of_edges() > plan.traversable.number_of_edges() > 0
    files = write_plan_figures(plan, view_of(scenario), tmp_path)
    assert [f.name for f in files] == [
        f"{stem}.{ext}"
        for stem in ("voronoi", "paths", "key_configurations", "waypoints")
        for ext in ("png", "svg")
    ]
    assert all(f.stat().st_size > 0 for f in files)


@pytest.mark.slow
def test_no_passage_raises_planning_error_naming_the_stage_and_where():
    scenario = load_scenario(SCENARIOS / "no_passage.yaml")
    with pytest.raises(PlanningError) as info:
        plan_vmmp(scenario)
    error = info.value
    assert error.stage == "execution" and str(error).startswith("execution: ")
    # where: the pose it is stuck at, and the guide stage that found no route
    assert "stuck at" in str(error) and "paths:" in str(error) and "reachable" in str(error)
    np.testing.assert_allclose(error.pose, scenario.initial_configuration[:3])
    # the stages that ran are kept for the figures
    assert {"graph", "traversable", "params"} <= set(error.partial)


def test_a_guide_that_stops_at_stage_3_is_a_typed_result_with_the_later_stages_none():
    # pocket_4's goal pocket is entered only through gaps narrower than tau: no route (stage 3)
    guide = plan_guide(load_scenario(SCENARIOS / "pocket_4.yaml"))
    assert [e.stage for e in guide.guide_errors] == ["paths"]
    assert guide.graph.number_of_edges() > guide.traversable.number_of_edges() > 0
    later = ("control_paths", "coordinated", "smoothed", "fit", "key_indices", "key_configurations")
    assert all(getattr(guide, name) is None for name in later)
    assert set(guide.stage_outputs()) == {
        "params",
        "timings_s",
        "guide_errors",
        "space",
        "graph",
        "traversable",
    }
    assert set(guide.timings_s) == {"voronoi", "traversable"}
    with pytest.raises(dc.FrozenInstanceError):
        guide.fit = None


def test_a_planning_error_is_extended_into_a_new_one_not_changed():
    error = PlanningError(
        "execution", "stuck", pose=[0.1, 0.2, 0.3], partial={"graph": 1}, details=["searched: 3"]
    )
    longer = error.extended(["guide: paths: no route"], partial={"fit": 2})
    assert str(error) == "execution: stuck\n  searched: 3"
    assert str(longer) == "execution: stuck\n  searched: 3\n  guide: paths: no route"
    assert (longer.stage, longer.reason, longer.pose) == ("execution", "stuck", [0.1, 0.2, 0.3])
    assert dict(error.partial) == {"graph": 1} and dict(longer.partial) == {"graph": 1, "fit": 2}
    with pytest.raises(TypeError):
        error.partial["fit"] = 2  # read-only
    assert error.details == ("searched: 3",)
