"""The tight family (fields.tight_field / tight_layout) against issue 16's description, measured
with shapely on the generated scenarios, independently of the generator's own fit.

- curved dead-end bays off a room: centre-line radius 0.11-0.13 m, 150-165 deg of arc, 8-12 mm
  per side for the bent robot, the goal the bent robot deep in the bay; the straight robot
  cannot get its body past the bay's mouth;
- narrow curved channels between two rooms: centre-line radius 0.2-0.3 m, 10 mm per side for
  the bent robot; the straight robot fits only lying across it, with less room than that;
- hairpin pockets: the robot bent into a U slides in with 8-12 mm per side; the straight
  robot cannot get its body past the finger's base.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, box

from twosr_drake.geometry import footprint_polygon, wrap_angle
from twosr_drake.planning import fields

TOLERANCE_M = 1e-4
"""Generated coordinates are rounded to 10 um and the arcs are polygons of 1 deg steps."""

SEEDS = {
    kind: [s for s in fields.TEST_SEEDS[:12] if fields.TIGHT_KINDS[s % 3] == kind]
    for kind in fields.TIGHT_KINDS
}


def walls_of(scenario):
    """Everything the footprint must not touch: obstacles and the floor's edge, one geometry."""
    ws = scenario.workspace
    floor = box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    return shapely.union_all([*scenario.obstacle_polygons(), floor.exterior.buffer(1e-9)])


def free_of(scenario):
    ws = scenario.workspace
    return box(ws.x_min, ws.y_min, ws.x_max, ws.y_max).difference(
        shapely.union_all(scenario.obstacle_polygons())
    )


def clearance(q, scenario, walls) -> float:
    fp = footprint_polygon(np.asarray(q, float), scenario.params.robot)
    return 0.0 if fp.intersects(walls) else float(fp.distance(walls))


def radial_extent(q, centre, scenario) -> tuple[float, float]:
    """Nearest and farthest point of the footprint from centre (shapely)."""
    fp = footprint_polygon(np.asarray(q, float), scenario.params.robot)
    pts = np.asarray(fp.exterior.coords)
    return fp.distance(Point(centre)), float(np.linalg.norm(pts - centre, axis=1).max())


def free_width(free, centre, angle, r_max) -> float:
    """Length of the free piece of the ray from centre at angle, beyond the centre's wall."""
    ray = LineString([centre, centre + r_max * np.array([math.cos(angle), math.sin(angle)])])
    pieces = free.intersection(ray)
    return max(g.length for g in getattr(pieces, "geoms", [pieces]))


def rotated(q, centre, angle) -> np.ndarray:
    """q turned by angle about centre (a rigid turn of the whole robot)."""
    c, s = math.cos(angle), math.sin(angle)
    p = np.asarray(q[:2]) - centre
    return np.r_[
        centre + [c * p[0] - s * p[1], s * p[0] + c * p[1]], wrap_angle(q[2] + angle), q[3:]
    ]


def test_same_seed_same_field_and_kinds_cycle():
    for seed in (0, 1, 2):
        a, b = fields.tight_field(seed), fields.tight_field(seed)
        assert fields.scenario_yaml(a) == fields.scenario_yaml(b)
        assert a.name == f"tight_{fields.TIGHT_KINDS[seed % 3]}_{seed}"
    assert fields.scenario_yaml(fields.tight_field(3)) != fields.scenario_yaml(
        fields.tight_field(0)
    )
    with pytest.raises(ValueError, match="kind must be one of"):
        fields.tight_field(0, kind="maze")


@pytest.mark.parametrize(
    "kind, radius_m, side_m, arc_deg",
    [
        ("bay", (0.11, 0.13), (0.008, 0.012), (150.0, 165.0)),
        ("channel", (0.2, 0.3), (0.010, 0.010), None),
    ],
)
def test_circular_passages_have_the_stated_width_per_side(kind, radius_m, side_m, arc_deg):
    for seed in SEEDS[kind][:2]:
        layout = fields.tight_layout(seed)
        scenario, centre = layout.scenario, np.asarray(layout.centre)
        free, walls = free_of(scenario), walls_of(scenario)
        a0, a1 = layout.arc_rad
        if arc_deg is not None:
            assert arc_deg[0] <= math.degrees(a1 - a0) <= arc_deg[1]
        # The free width across the passage, measured on rays at interior angles.
        widths = [free_width(free, centre, a, 1.0) for a in np.linspace(a0, a1, 9)[1:-1]]
        assert np.ptp(widths) < TOLERANCE_M
        # The bent robot turning about the centre through the whole arc.
        bent = layout.bent_configuration
        lo, hi = radial_extent(bent, centre, scenario)
        per_side = (widths[0] - (hi - lo)) / 2.0
        assert side_m[0] - TOLERANCE_M <= per_side <= side_m[1] + TOLERANCE_M
        assert radius_m[0] <= (lo + hi) / 2.0 <= radius_m[1]
        assert abs(clearance(bent, scenario, walls) - per_side) < TOLERANCE_M
        turn_at = wrap_angle(math.atan2(*(bent[1::-1] - centre[::-1])) - a0)
        arc = a1 - a0
        # Bay: from its mouth (half the robot still in the room) to the goal; channel: mouth
        # to mouth. The robot keeps the clearance per side all the way.
        span = np.linspace(-turn_at, (0.0 if kind == "bay" else arc) - turn_at, 25)
        along = [clearance(rotated(bent, centre, d), scenario, walls) for d in span]
        assert min(along) >= per_side - TOLERANCE_M
        if kind == "bay":
            goal = np.asarray(scenario.goal.configuration)
            np.testing.assert_allclose(goal, bent, atol=1e-5)
            # deep: its far end as close to the bay's end as the clearance per side allows
            end = LineString([centre, centre + np.array([math.cos(a1), math.sin(a1)])])
            fp = footprint_polygon(goal, scenario.params.robot)
            assert fp.distance(end) < per_side + 1e-3


def test_hairpin_pockets_fit_the_u_with_the_stated_width_per_side():
    for seed in SEEDS["hairpin"][:2]:
        layout = fields.tight_layout(seed)
        scenario = layout.scenario
        walls = walls_of(scenario)
        goal = np.asarray(scenario.goal.configuration)
        bend = math.degrees(2.0 * goal[3] * scenario.params.robot.segment_length_m)
        assert goal[3] == goal[4] and 150.0 <= bend <= 170.0
        per_side = clearance(goal, scenario, walls)
        assert 0.008 - TOLERANCE_M <= per_side <= 0.012 + TOLERANCE_M
        assert per_side == pytest.approx(layout.side_m, abs=TOLERANCE_M)
        # It slides in along its arms (+y) from the room keeping that clearance.
        slide = [
            clearance(goal - [0.0, d, 0.0, 0.0, 0.0], scenario, walls)
            for d in np.linspace(0.0, 0.25, 26)
        ]
        assert min(slide) >= per_side - TOLERANCE_M
        # A finger of wall between the arms.
        fingers = shapely.union_all(scenario.obstacle_polygons()).intersection(
            footprint_polygon(goal, scenario.params.robot).convex_hull
        )
        assert fingers.area > 1e-3


def straight_outlines(scenario, centres, headings):
    """Straight footprints (shapely polygons) at every pair of centre and heading."""
    at_origin = np.asarray(footprint_polygon(np.zeros(5), scenario.params.robot).exterior.coords)
    c, s = np.cos(headings), np.sin(headings)
    x = (
        centres[:, None, 0]
        + c[:, None] * at_origin[None, :, 0]
        - s[:, None] * at_origin[None, :, 1]
    )
    y = (
        centres[:, None, 1]
        + s[:, None] * at_origin[None, :, 0]
        + c[:, None] * at_origin[None, :, 1]
    )
    return shapely.polygons(np.stack([x, y], axis=-1))


def assert_straight_body_stays_out(scenario, band, step_m=0.003, heading_step_deg=3.0):
    """No straight footprint with its body frame {B} in ``band`` is free (a dense grid of
    {B} positions and headings). The band lies across the passage just past its mouth: a body
    frame that gets deeper crosses it, since {B} moves continuously."""
    x0, y0, x1, y1 = band.bounds
    gx, gy = np.meshgrid(np.arange(x0, x1, step_m), np.arange(y0, y1, step_m))
    points = np.column_stack([gx.ravel(), gy.ravel()])
    points = points[shapely.contains_xy(band, points[:, 0], points[:, 1])]
    assert len(points) > 50
    walls = walls_of(scenario)
    shapely.prepare(walls)
    headings = np.radians(np.arange(0.0, 360.0, heading_step_deg))
    for h in headings:
        outlines = straight_outlines(scenario, points, np.full(len(points), h))
        free = ~shapely.intersects(walls, outlines)
        assert not free.any(), (
            f"{scenario.name}: the straight robot is free with {{B}} at "
            f"{points[free][0]} heading {math.degrees(h):.0f} deg"
        )


def test_straight_robot_cannot_get_its_body_past_a_hairpin_fingers_base():
    layout = fields.tight_layout(SEEDS["hairpin"][0])
    (x0, y), (x1, _) = layout.mouth
    band = box(x0, y, x1, y + 0.04).intersection(free_of(layout.scenario))
    assert_straight_body_stays_out(layout.scenario, band)


def best_straight_fit_in_annulus(scenario, centre, r_in, r_out) -> float:
    """Largest radial room (m) of the straight footprint anywhere in the full annulus
    [r_in, r_out] about centre: min(nearest - r_in, r_out - farthest), over {B} (a footprint
    point, so in the annulus) at 1 mm of radius and headings at 1 deg relative to the radial
    line (the annulus is the same at every angle). Negative: it fits nowhere; a pose is within
    0.5 mm and 0.5 deg of a grid pose, so no footprint point is farther than 0.5 mm + 0.165 m x
    0.0087 rad = 2 mm from where it is at the grid pose, and a value below -2 mm proves it."""
    r, turn = np.meshgrid(
        np.arange(r_in, r_out + 0.0005, 0.001), np.radians(np.arange(0.0, 360.0, 1.0))
    )
    centres = np.column_stack([r.ravel(), np.zeros(r.size)])
    outlines = straight_outlines(scenario, centres, turn.ravel())
    nearest = shapely.distance(outlines, Point(0.0, 0.0))
    nearest[shapely.intersects(outlines, Point(0.0, 0.0))] = 0.0
    rings = shapely.get_coordinates(shapely.get_exterior_ring(outlines), return_index=True)
    farthest = np.zeros(len(outlines))
    np.maximum.at(farthest, rings[1], np.linalg.norm(rings[0], axis=1))
    return float(np.max(np.minimum(nearest - r_in, r_out - farthest)))


def test_straight_robot_cannot_get_its_body_past_a_bay_mouth():
    for seed in SEEDS["bay"][:2]:
        layout = fields.tight_layout(seed)
        # Wholly past the mouth it would lie in the bay's annulus: it fits nowhere there.
        assert (
            best_straight_fit_in_annulus(
                layout.scenario, layout.centre, layout.inner_radius_m, layout.outer_radius_m
            )
            < -0.002
        )


def test_straight_robot_fits_a_channel_only_lying_across_with_less_room_than_the_bent_one():
    for seed in SEEDS["channel"][:2]:
        layout = fields.tight_layout(seed)
        best = best_straight_fit_in_annulus(
            layout.scenario, layout.centre, layout.inner_radius_m, layout.outer_radius_m
        )
        # Across the arc as a chord it fits (the 6-7 mm), with less room than the bent one.
        assert 0.0 < best < layout.side_m - 0.003
