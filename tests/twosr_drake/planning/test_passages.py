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
