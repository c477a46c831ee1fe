"""Shapes where the guide sees no passage (planning.passages, issue 16 item 3).

A narrow curved channel between two rooms, 10 mm per side for the bent robot (the tight
family's ``channel`` kind): the Voronoi guide finds no route wider than tau through it, so the
search gets poses and a bent shape proposed from the medial axis, and plans; its waypoints are
checked with shapely, independently of the planner, and one plan is driven in closed loop.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from independent_checks import assert_goal_reached, assert_log_clear, assert_waypoints_clear

from twosr_drake.geometry import footprint_polygon
from twosr_drake.params import Params
from twosr_drake.planning import fields, plan_vmmp
from twosr_drake.planning.passages import arc_fit, fit_circle

CHANNEL_SEEDS = [s for s in fields.TEST_SEEDS[:9] if fields.TIGHT_KINDS[s % 3] == "channel"]


def test_fit_circle_recovers_a_circle_from_an_arc_of_points():
    angles = np.linspace(0.3, 1.9, 17)
    points = np.array([1.0, -2.0]) + 0.25 * np.column_stack([np.cos(angles), np.sin(angles)])
    centre, radius, rms = fit_circle(points)
    np.testing.assert_allclose(centre, [1.0, -2.0], atol=1e-9)
    assert radius == pytest.approx(0.25) and rms < 1e-9


def test_arc_fit_robot_turns_about_the_centre_inside_its_annulus():
    params = Params()
    for radius in (0.12, 0.25):
        fit = arc_fit(radius, params)
        assert abs(fit.kappa_per_m) <= params.robot.curvature_limit_per_m
        assert 0.5 * (fit.inner_radius_m + fit.outer_radius_m) == pytest.approx(radius, abs=1e-5)
        for angle in (0.0, 1.0, 2.5):
            fp = footprint_polygon(fit.configuration((0.3, -0.1), angle), params.robot)
            centre = shapely.Point(0.3, -0.1)
            far = np.linalg.norm(np.asarray(fp.exterior.coords) - [0.3, -0.1], axis=1).max()
            assert fp.distance(centre) == pytest.approx(fit.inner_radius_m, abs=1e-6)
            assert far == pytest.approx(fit.outer_radius_m, abs=1e-6)
        # No wider than the straight robot is across (both are its width, bent or not).
        straight = footprint_polygon(np.zeros(5), params.robot).bounds
        assert fit.span_m <= 1.01 * (straight[3] - straight[1])


@pytest.fixture(scope="module")
def channel_plan():
    scenario = fields.tight_field(CHANNEL_SEEDS[0])
    return scenario, plan_vmmp(scenario)


def test_a_narrow_curved_channel_the_guide_cannot_see_is_planned_through_a_bent_shape(channel_plan):
    scenario, plan = channel_plan
    # The guide sees no passage: its route stops at tau.
    assert any("no traversable" in str(e) for e in plan.guide_errors)
    assert plan.passages is not None and plan.passages.stretches >= 1
    w = plan.waypoints
    bent = np.abs(w[:, 3:5]).min(axis=1) > scenario.params.control.dkappa_min_per_m
    assert bent.any() and plan.execution.reshape_count >= 2  # bend, pass, straighten
    # Independent: the whole waypoint path clears every obstacle and wall (shapely).
    clearance = assert_waypoints_clear(w, scenario)
    assert clearance > 0.0
    # The bent waypoints really are in the channel: between its two rooms' mouths.
    layout = fields.tight_layout(CHANNEL_SEEDS[0])
    rel = w[bent, :2] - layout.centre
    angles = np.arctan2(rel[:, 1], rel[:, 0])
    a0, a1 = layout.arc_rad
    assert angles.min() < 0.5 * (a0 + a1) < angles.max()


@pytest.mark.slow
def test_a_narrow_curved_channel_is_driven_to_the_goal_in_closed_loop(channel_plan):
    from twosr_drake.diagrams.simulation import simulate

    scenario, plan = channel_plan
    log = simulate(scenario, plan=plan)
    assert_goal_reached(log, scenario)
    assert assert_log_clear(log, scenario) > 0.0


ENTRY_SEED = 1005
"""A TUNING channel whose circle, run on past both mouths, crosses the rooms' walls beside
them (every anchor there touched before the run-on anchors were re-placed: no plan)."""


@pytest.fixture(scope="module")
def entry_plan():
    scenario = fields.tight_field(ENTRY_SEED, "channel")
    return scenario, plan_vmmp(scenario)


def shapely_clearance(q, scenario) -> float:
    """Wheel-inclusive footprint to the nearest obstacle or wall (m), 0 when it touches."""
    ws = scenario.workspace
    floor = shapely.box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    obstacles = shapely.union_all(list(scenario.obstacle_polygons()))
    fp = footprint_polygon(np.asarray(q, float), scenario.params.robot)
    if not floor.contains(fp) or fp.intersects(obstacles):
        return 0.0
    return min(fp.distance(obstacles), fp.distance(floor.exterior))


def test_run_on_anchors_into_a_room_keep_the_least_margin_and_stay_in_step(entry_plan):
    scenario, plan = entry_plan
    params = scenario.params
    proposals = plan.passages
    assert proposals is not None and proposals.stretches >= 1
    kappa = proposals.shapes[0]
    bent = np.flatnonzero(np.all(np.isclose(proposals.configurations[:, 3:5], kappa), axis=1))
    # Independent (shapely): every anchor of the stretch, its run-ons into both rooms included,
    # keeps at least the safety allowance (the margin at the smallest share of the envelope).
    clear = [shapely_clearance(proposals.configurations[i], scenario) for i in bent]
    assert min(clear) >= params.planning.margin.safety_allowance_m
    # ... and consecutive ones stay within the re-placement's reach of each other (a short move).
    q = proposals.configurations[bent]
    step = np.hypot(*np.diff(q[:, :2], axis=0).T)
    turn = np.abs(np.angle(np.exp(1j * np.diff(q[:, 2]))))
    passage = params.planning.passage
    assert step.max() <= passage.anchor_step_m + 2 * passage.entry_reach_m
    assert turn.max() <= 2 * passage.entry_turn_rad


def test_a_channel_whose_circle_runs_into_the_rooms_walls_is_planned_clear(entry_plan):
    scenario, plan = entry_plan
    assert plan.execution.reshape_count >= 2  # bend in the first room, straighten in the second
    clearance = assert_waypoints_clear(plan.waypoints, scenario)
    assert clearance >= scenario.params.planning.margin.safety_allowance_m


def test_a_straight_move_across_a_stretch_proposed_bent_is_no_short_query(entry_plan):
    from twosr_drake.planning.modegraph import ModeGraphSearch, SearchProblem, _Space

    scenario, plan = entry_plan
    params = scenario.params
    ws = scenario.workspace
    bounds = (ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    obstacles = list(scenario.obstacle_polygons())
    start = np.asarray(scenario.initial_configuration, float)[:5]
    problem = SearchProblem(
        start,
        np.asarray(scenario.goal.configuration, float)[:5],
        obstacles,
        bounds,
        params,
        np.zeros((0, 5)),
        (),
        None,
        (params.thermal.ambient_degC,) * 2,
        plan.passages,
    )
    search = ModeGraphSearch(problem, _Space(obstacles, bounds, params, 0.0, (0.0, 0.0)), 1, None)
    straight = search.valid_anchors((0.0, 0.0))
    rank = search.route_rank((0.0, 0.0))
    # The straight robot fits in neither the channel nor its mouths: the rooms' anchors valid
    # in it lie on either side, and its rank steps over every anchor proposed bent between.
    first_room, second_room = np.flatnonzero(straight)[[0, -1]]
    gap = np.flatnonzero(~straight)
    assert len(gap) > params.planning.search.ompl_neighbours
    before, after = gap[0] - 1, gap[-1] + 1
    assert straight[before] and straight[after] and first_room <= before < after <= second_room
    assert rank[after] - rank[before] > params.planning.search.ompl_neighbours


BAY_SEED = 1026
"""A TUNING bay fitted at 15.3 1/m whose goal is bent at 16.1 1/m (within dkappa_min): with the
anchors placed for the fitted shape, every one in the bay kept the rest margin in the goal's
shape but none the move margin, and the search asked no move into the bay (no plan)."""


def test_held_shape_is_the_ends_shape_within_dkappa_min_else_the_fitted_one():
    from twosr_drake.planning.passages import held_shape

    params = Params()
    dk = params.control.dkappa_min_per_m
    goal, start = np.r_[0.0, 0.0, 0.0, 16.0, 16.0], np.zeros(5)
    assert held_shape((16.0 - dk / 2, 16.0 - dk / 2), (goal, start), params) == (16.0, 16.0)
    assert held_shape((dk / 2, dk / 2), (goal, start), params) == (0.0, 0.0)
    fitted = (16.0 - 2 * dk, 16.0 - 2 * dk)
    assert held_shape(fitted, (goal, start), params) == fitted


def test_a_bay_fitted_near_its_goals_shape_is_planned_clear_in_that_shape():
    scenario = fields.tight_field(BAY_SEED, "bay")
    plan = plan_vmmp(scenario)
    goal_shape = tuple(np.asarray(scenario.goal.configuration, float)[3:5])
    assert plan.passages is not None and plan.passages.stretches >= 1
    assert tuple(plan.passages.shapes[0]) == pytest.approx(goal_shape)
    assert plan.execution.reshape_count >= 1  # bent in the room, before the bay's mouth
    # Independent (shapely): the whole waypoint path keeps the safety allowance.
    clearance = assert_waypoints_clear(plan.waypoints, scenario)
    assert clearance >= scenario.params.planning.margin.safety_allowance_m


JOINED_ENTRY_SEED = 1009
"""A TUNING channel whose re-placed run-on anchors, each kept clear alone, were joined by no
straight move (0.0 and 0.2 mm along two of them at its mouths): the search stuck at the first
of them, no plan."""


def test_run_on_anchors_are_joined_by_straight_moves_that_keep_the_least_margin():
    from twosr_drake.geometry import interpolate_configurations
    from twosr_drake.planning.margin import planning_margin_m

    scenario = fields.tight_field(JOINED_ENTRY_SEED, "channel")
    params = scenario.params
    plan = plan_vmmp(scenario)  # it plans
    proposals = plan.passages
    assert proposals is not None and proposals.stretches >= 1
    kappa = proposals.shapes[0]
    bent = np.flatnonzero(np.all(np.isclose(proposals.configurations[:, 3:5], kappa), axis=1))
    q = proposals.configurations[bent]
    # Independent (shapely): the straight move between consecutive anchors of both run-ons (half
    # a robot length into each room, anchor_step_m apart) keeps the least planning margin.
    run_on = int(np.ceil(params.robot.tip_to_tip_m / 2.0 / params.planning.passage.anchor_step_m))
    least = planning_margin_m(params, kappa, True, min(params.planning.margin.envelope_fractions))
    for a, b in [*zip(q[:run_on], q[1 : run_on + 1]), *zip(q[-run_on - 1 : -1], q[-run_on:])]:
        move = interpolate_configurations(
            np.vstack([a, b]), params.robot, params.planning.execution.check_step_m
        )
        assert min(shapely_clearance(c, scenario) for c in move) >= least
