"""The bend into the grasp shape, rolled out with the closed loop's Drake systems
(diagrams/grasp_rollout.py), checked against the object, the obstacles and the walls.

The case is task_cases' tuning case 1005: a heart whose grasp bends segment 1 to 17.6 1/m,
whose head segment swings into the object while bending at the spec's approach offset. The
bend is simulated once for the module; every clearance here is measured independently, on
geometry.footprint_polygon with shapely.
"""

from __future__ import annotations

import copy
import dataclasses as dc

import numpy as np
import pytest
from shapely.geometry import Polygon, box

from twosr_drake.geometry import footprint_polygon
from twosr_drake.grasping import GraspError, plan_grasp


@pytest.fixture(scope="module")
def held_out_heart():
    """(scenario, plan_grasp's plan with the approach at the spec's offset, the rolled-out bend)."""
    from twosr_drake.diagrams.grasp_rollout import roll_out_bend
    from twosr_drake.task import transport_heading_rad
    from twosr_drake.task_cases import grasp_task_case

    scenario = grasp_task_case(1005)
    m, p = scenario.manipulandum, scenario.params
    plan = plan_grasp(
        m.outline,
        m.pose,
        transport_heading_rad(scenario.transport.control_points),
        robot=p.robot,
        grasp=p.grasp,
        obstacles=scenario.obstacle_polygons(),
    )
    return scenario, plan, roll_out_bend(plan, p, scenario.simulator_config)


def _clear_bend(scenario, plan, bend):
    """grasp_rollout.clear_bend against the scenario's object, obstacles and walls, with its
    parameters (what rollout_grasp_bend hands it from the run's view)."""
    from twosr_drake.diagrams.grasp_rollout import clear_bend
    from twosr_drake.grasping import object_polygon

    m, ws = scenario.manipulandum, scenario.workspace
    return clear_bend(
        plan,
        bend,
        scenario.params,
        object_polygon(m.outline, m.pose),
        scenario.obstacle_polygons(),
        (ws.x_min, ws.y_min, ws.x_max, ws.y_max),
    )


def _offset_m(plan) -> float:
    return float(np.dot(plan.approach[:2] - plan.grasp_point, plan.push_direction))


def _sweep_from(bend, approach) -> np.ndarray:
    return bend + np.r_[approach[:2] - bend[0, :2], 0.0, 0.0, 0.0]


def _closest_m(configurations, polygon, robot) -> float:
    return min(footprint_polygon(q, robot).distance(polygon) for q in configurations)


def test_the_bend_at_the_spec_approach_offset_would_touch_the_object(held_out_heart):
    from independent_checks import object_outline

    scenario, plan, bend = held_out_heart
    p = scenario.params
    obj = object_outline(scenario, scenario.manipulandum.pose)
    np.testing.assert_array_equal(bend[0], plan.approach)
    # The bend is not a bend in place: the body frame turns with it (an LU stands)...
    assert abs(bend[-1, 2] - bend[0, 2]) > 0.1
    np.testing.assert_allclose(bend[-1, 3:], plan.curvatures, atol=p.control.shape_tolerance_per_m)
    assert _closest_m(bend, obj, p.robot) < p.grasp.reshape_clearance_m
    # ...so the plan backs off along the push direction, and from its approach the same bend
    # keeps the clearance.
    accepted = _clear_bend(scenario, plan, bend)
    assert _offset_m(accepted) >= _offset_m(plan) + p.grasp.approach_backoff_step_m - 1e-9
    np.testing.assert_array_equal(accepted.pregrasp, plan.pregrasp)
    assert (
        _closest_m(_sweep_from(bend, accepted.approach), obj, p.robot)
        >= p.grasp.reshape_clearance_m
    )


def test_no_approach_offset_clears_the_bend(held_out_heart):
    scenario, plan, bend = held_out_heart
    narrow = copy.deepcopy(scenario)
    narrow.params = dc.replace(
        scenario.params,
        grasp=dc.replace(
            scenario.params.grasp, approach_max_offset_m=scenario.params.grasp.approach_offset_m
        ),
    )
    with pytest.raises(GraspError, match="bending into the grasp shape .* the object at 1 of them"):
        _clear_bend(narrow, plan, bend)


def _obstacle_in_the_sweep(scenario, accepted, bend) -> Polygon:
    """A 6 mm square that the accepted bend's sweep covers and that no grasp pose's footprint
    (approach, pre-grasp, final contact) nor the object comes near."""
    robot = scenario.params.robot
    sweep = _sweep_from(bend, accepted.approach)
    poses = [
        footprint_polygon(q, robot)
        for q in (accepted.approach, accepted.pregrasp, accepted.final_contact)
    ]
    keep_off = scenario.manipulandum_polygon().buffer(0.02)
    for pose in poses:
        keep_off = keep_off.union(pose.buffer(0.01))
    for q in sweep[::-1]:
        swept = footprint_polygon(q, robot).difference(keep_off)
        if swept.area > 0:
            point = swept.representative_point()
            square = box(point.x - 0.003, point.y - 0.003, point.x + 0.003, point.y + 0.003)
            if not square.intersects(keep_off):
                return square
    raise AssertionError("the bend sweeps nowhere outside the grasp poses")


def _with_obstacle(scenario, obstacle: Polygon, max_offset_m: float | None = None):
    from twosr_drake.scenario import Obstacle

    out = copy.deepcopy(scenario)
    out.obstacles = [
        *scenario.obstacles,
        Obstacle(vertices=[list(v) for v in obstacle.exterior.coords[:-1]]),
    ]
    if max_offset_m is not None:
        out.params = dc.replace(
            scenario.params,
            grasp=dc.replace(scenario.params.grasp, approach_max_offset_m=max_offset_m),
        )
    return out


def test_an_obstacle_where_the_bend_sweeps_rejects_the_approach(held_out_heart):
    scenario, plan, bend = held_out_heart
    p = scenario.params
    accepted = _clear_bend(scenario, plan, bend)
    obstacle = _obstacle_in_the_sweep(scenario, accepted, bend)
    # The grasp poses keep clear of it: plan_grasp's own checks pass...
    from twosr_drake.task import transport_heading_rad

    m = scenario.manipulandum
    with_obstacle = _with_obstacle(scenario, obstacle)
    replanned = plan_grasp(
        m.outline,
        m.pose,
        transport_heading_rad(scenario.transport.control_points),
        robot=p.robot,
        grasp=p.grasp,
        obstacles=with_obstacle.obstacle_polygons(),
    )
    np.testing.assert_array_equal(replanned.final_contact, plan.final_contact)
    # ...but the bend from the approach that cleared the object sweeps over it.
    assert _closest_m(_sweep_from(bend, accepted.approach), obstacle, p.robot) == 0.0
    cornered = _with_obstacle(scenario, obstacle, max_offset_m=_offset_m(accepted))
    with pytest.raises(GraspError, match="bending into the grasp shape .* an obstacle or a wall"):
        _clear_bend(cornered, plan, bend)
    # With room to back off further, the approach moves on until the bend clears both.
    further = _clear_bend(with_obstacle, plan, bend)
    assert _offset_m(further) > _offset_m(accepted)
    sweep = _sweep_from(bend, further.approach)
    assert _closest_m(sweep, obstacle, p.robot) >= p.grasp.reshape_clearance_m
    assert (
        _closest_m(sweep, scenario.manipulandum_polygon(), p.robot) >= p.grasp.reshape_clearance_m
    )


def test_the_bend_is_the_closed_loops_own(held_out_heart):
    """The rollout is the run's diagram: a grasp run bends the same way, so its melt, bend and
    solidify take what the run's do (not instantaneous transitions)."""
    from twosr_drake.diagrams.grasp_rollout import bend_budget_s, bend_diagram

    scenario, plan, bend = held_out_heart
    # The bend run: the nominal robot (the parameters as given: no noisy twin) from the
    # approach to the pre-grasp configuration, without the object (nor the obstacles it is
    # stopped by), the swept footprint measured against them afterwards.
    diagram = bend_diagram(scenario.params, plan.approach, plan.pregrasp)
    context = diagram.CreateDefaultContext()
    station = diagram.GetSubsystemByName("station")
    assert not station.HasSubsystemNamed("object_contact")
    assert not station.HasOutputPort("object_pose")
    np.testing.assert_array_equal(
        diagram.GetOutputPort("configuration").Eval(context), plan.approach
    )
    goal = diagram.GetSubsystemByName("goal")
    np.testing.assert_array_equal(
        goal.get_source_value(goal.GetMyContextFromRoot(context)).value(), plan.pregrasp
    )
    # The transitions take their time: the wheels are held while the segments melt, so
    # nothing moves before the first segment is soft (the bend keeps one sample per control
    # period of a still stretch), at the earliest the planner's melt time from ambient.
    from twosr_drake.planning.modegraph import ThermalClock

    clock = ThermalClock(scenario.params, [scenario.params.thermal.ambient_degC] * 2)
    first_move_s = (
        np.flatnonzero(np.any(bend != bend[0], axis=1))[0]
        * scenario.params.control.control_period_s
    )
    assert first_move_s >= min(clock.melt_s(j, clock.start[j - 1]) for j in (1, 2))
    assert first_move_s < bend_budget_s(plan, scenario.params)


def test_preparing_a_run_with_an_obstacle_in_the_bend_is_bad_input(held_out_heart):
    """End to end: prepare_run rolls the bend out itself and refuses the run, naming the field."""
    from twosr_drake.errors import ConfigError
    from twosr_drake.run_plan import prepare_run

    scenario, plan, bend = held_out_heart
    accepted = _clear_bend(scenario, plan, bend)
    cornered = _with_obstacle(
        scenario, _obstacle_in_the_sweep(scenario, accepted, bend), max_offset_m=_offset_m(accepted)
    )
    with pytest.raises(
        ConfigError, match="bending into the grasp shape .* an obstacle or a wall"
    ) as error:
        prepare_run(cornered)
    assert error.value.field == "goal.grasp"
