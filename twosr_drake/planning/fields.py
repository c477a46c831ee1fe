"""Seeded obstacle fields for planning tests and benchmarks (pure numpy/shapely).

Four families, each a function of a seed that returns a typed ``Scenario``:

- ``real_field(seed, start_heading_rad)``: fields of the kind the robot really ran in
  (the experiments of paper §5, issue 8): an irregular object in the middle (a heart,
  bean or lumpy-ellipse outline of 0.02-0.06 m^2, the scenario's manipulandum), 5-6 irregular
  convex quadrilaterals of about 0.16 x 0.10 m around it, the straight goal pose tucked beside
  the object with its footprint (wheels included) 30-60 mm from the nearest obstacle, and the
  straight start 0.6-0.9 m below the object, all inside the experiments' workspace. The
  numbers are the fields of ``RealFieldSpec``.
- ``box_arena(count, seed)``: ``count`` boxes of 0.16 x 0.10 m at random poses in a square
  arena at 10 % floor coverage, the start at the bottom and the goal at the top, both straight
  and pointing up; named ``random_{count}_{seed}`` (random_20_0, random_60_1 of the OMPL
  comparison).
- ``open_box_arena(count, seed)``: boxes at 8 % coverage, the start 0.3 m from the lower-left
  corner and the goal 0.3 m from the upper-right one, both along the diagonal; named
  ``open_{count}_{seed}``.
- ``tight_field(seed, kind)``: passages only the bent robot fits (issue 16): curved dead-end
  bays off a room, narrow curved channels between two rooms, hairpin pockets; every width is
  the robot's wheel-inclusive footprint, bent to the shape that fits (``arc_fit``), plus the
  clearance per side of ``TightFieldSpec``; named ``tight_{kind}_{seed}``. ``tight_layout``
  also returns how the field was made (the passage's centre, radii, arc and the bent robot in
  it), for tests.

Seeds: **tune on ``TUNING_SEEDS``, test on ``TEST_SEEDS``**, never the other way round. The
tests, the shipped ``scenarios/pocket_1..4.yaml`` and the figures of benchmarks/README.md use
TEST_SEEDS only; parameter tuning (benchmarks/planning_fields.py --seeds tuning) uses
TUNING_SEEDS only.

    from twosr_drake.planning import fields
    scenario = fields.real_field(fields.TEST_SEEDS[0], start_heading_rad=math.pi / 2)
    fields.write_scenario_yaml(scenario, "my_field.yaml", comment="...")

A generated scenario passes ``validate_scenario``; whether a path exists at all is not
decided here (benchmarks/planning_fields.py counts a case as feasible when OMPL's RRTConnect
in q solves it within 60 s).
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import shapely
import yaml
from shapely.affinity import rotate, translate
from shapely.geometry import Polygon, box

from twosr_drake.geometry import footprint_polygon, robot_geometry
from twosr_drake.params import Params
from twosr_drake.planning.passages import arc_fit
from twosr_drake.scenario import (
    Goal,
    Manipulandum,
    Obstacle,
    Scenario,
    Workspace,
    validate_scenario,
)

TEST_SEEDS = range(0, 1000)
"""Seeds of every field a test, a shipped scenario or a recorded benchmark figure uses."""

TUNING_SEEDS = range(1000, 2000)
"""Seeds to tune planner parameters on; no test uses them."""

START_HEADINGS_RAD = (math.pi / 2, 0.0)
"""The two start headings of the benchmark: facing the field, and across it."""

POCKET_CASES = {
    "pocket_1": (0, math.pi / 2),
    "pocket_2": (1, 0.0),
    "pocket_3": (2, math.pi / 2),
    "pocket_4": (3, 0.0),
}
"""scenarios/pocket_k.yaml = real_field(seed, start heading) for the (seed, heading) here:
the first four TEST_SEEDS, start headings alternating between START_HEADINGS_RAD. Each one's
goal is in a pocket (both straight legs along the goal's axis, one robot length tip to tip,
run into an obstacle) and OMPL RRTConnect in q solves it within 60 s (0.2-14 s)."""

BOX_SIZE_M = (0.16, 0.10)
"""The experiments' boxes (paper §2 and the authors' public code)."""

_DECIMALS = 5
"""Generated coordinates are rounded to 10 um so that a field written to YAML and read back
is the same field; every check runs on the rounded values."""


@dc.dataclass(frozen=True)
class RealFieldSpec:
    """What a field of the real kind is made of (issue 8, the experiments of paper §5).

    Args:
        workspace: the walls (the experiments' obstacle region, paper §2 and the authors' public code).
        object_area_m2: range of the object's area (the heart is about 0.035 m^2).
        object_margin_m: the object's centroid keeps this far from the side walls and from
            the top wall, plus its own radius.
        object_y_m: range of the object centroid's y; the boxes lie around it and the start
            below it.
        box_count: range (inclusive) of the number of quadrilaterals.
        box_size_m: nominal length and width of a quadrilateral.
        box_corner_jitter_m: each corner of a quadrilateral moves by up to this much in x and
            y (it stays convex), so no two are alike.
        box_radius_m: range of the distance of a quadrilateral's centre from the object's
            centroid ("around it").
        pocket_offset_m: range of the distance of the first quadrilateral's centre from the
            goal's {B}, across the goal's axis on the side away from the object: the goal sits
            in a pocket between the object and that box.
        obstacle_gap_m: smallest distance between two obstacles.
        wall_gap_m: smallest distance of an obstacle or the goal footprint to a wall.
        goal_clearance_m: range of the goal footprint's distance (wheels included) to the
            nearest obstacle.
        goal_heading_spread_rad: the goal's heading is the object's tangent at the goal side
            turned by up to this much.
        start_below_m: range of the start's distance below the object's centroid.
        start_x_spread_m: the start's x lies within this much of the object centroid's x.
        start_clearance_m: smallest distance of the start footprint to an obstacle or wall.
        duration_s: the scenario's time budget; None (the default) leaves it to the plan's
            expected duration times planning.execution.duration_margin
            (run_plan.default_duration_s).
        attempts: draws per element before the field is started again (with the same
            generator, so a seed always gives the same field).
    """

    workspace: Workspace = dc.field(default_factory=Workspace)
    object_area_m2: tuple = (0.02, 0.06)
    object_margin_m: float = 0.08
    object_y_m: tuple = (0.0, 0.25)
    box_count: tuple = (5, 6)
    box_size_m: tuple = BOX_SIZE_M
    box_corner_jitter_m: float = 0.015
    box_radius_m: tuple = (0.2, 0.6)
    pocket_offset_m: tuple = (0.12, 0.2)
    obstacle_gap_m: float = 0.03
    wall_gap_m: float = 0.03
    goal_clearance_m: tuple = (0.03, 0.06)
    goal_heading_spread_rad: float = 0.3
    start_below_m: tuple = (0.6, 0.9)
    start_x_spread_m: float = 0.25
    start_clearance_m: float = 0.08
    duration_s: float | None = None
    attempts: int = 200


def _round(points) -> np.ndarray:
    return np.round(np.asarray(points, dtype=float), _DECIMALS)


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def object_outline(rng: np.random.Generator, area_m2: float, samples: int = 48) -> np.ndarray:
    """An irregular closed outline (samples x 2, counter-clockwise, centroid at 0) of area_m2.

    One of three shapes, drawn with the rng: the heart curve x = 16 sin^3 t,
    y = 13 cos t - 5 cos 2t - 2 cos 3t - cos 4t (the heart scenarios' object) stretched by up
    to 20 % either way; a bean (an ellipse bent along a parabola); an ellipse with random
    3rd-5th harmonic bumps. Each is scaled to the area and turned by a random angle.
    """
    kind = rng.integers(3)
    t = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    if kind == 0:
        pts = np.column_stack(
            [
                16 * np.sin(t) ** 3,
                13 * np.cos(t) - 5 * np.cos(2 * t) - 2 * np.cos(3 * t) - np.cos(4 * t),
            ]
        )
        pts[:, 0] *= rng.uniform(0.8, 1.2)
    elif kind == 1:
        a, b, bend = 1.0, rng.uniform(0.45, 0.65), rng.uniform(0.25, 0.45)
        pts = np.column_stack([a * np.cos(t), b * np.sin(t)])
        pts[:, 1] += bend * pts[:, 0] ** 2
    else:
        aspect = rng.uniform(0.55, 0.9)
        bumps = sum(
            rng.uniform(-0.06, 0.06) * np.cos(k * t + rng.uniform(0, 2 * math.pi))
            for k in (3, 4, 5)
        )
        pts = np.column_stack([np.cos(t), aspect * np.sin(t)]) * np.asarray(1.0 + bumps)[:, None]
    poly = Polygon(pts)
    if poly.exterior.is_ccw is False:
        pts = pts[::-1]
        poly = Polygon(pts)
    pts = (pts - np.asarray(poly.centroid.coords[0])) * math.sqrt(area_m2 / poly.area)
    return pts @ _rotation(rng.uniform(0.0, 2.0 * math.pi)).T


def convex_quadrilateral(rng: np.random.Generator, centre, spec: RealFieldSpec) -> Polygon:
    """A box of about spec.box_size_m with jittered corners, convex, at centre, random heading."""
    w, h = spec.box_size_m
    base = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2.0
    while True:
        corners = base + rng.uniform(-1.0, 1.0, (4, 2)) * spec.box_corner_jitter_m
        if Polygon(corners).convex_hull.area - Polygon(corners).area < 1e-12:
            break
    corners = corners @ _rotation(rng.uniform(0.0, math.pi)).T + np.asarray(centre)
    return Polygon(_round(corners))


def _straight(x: float, y: float, heading: float) -> list:
    return [float(v) for v in np.round([x, y, heading, 0.0, 0.0], _DECIMALS + 1)]


def _goal_beside(rng, obstacle: Polygon, centre, spec: RealFieldSpec, params: Params):
    """A straight goal on a random side of the object, its footprint at a random distance in
    spec.goal_clearance_m from it (bisection along the side's ray); None when off the floor."""
    side = rng.uniform(0.0, 2.0 * math.pi)
    ray = np.array([math.cos(side), math.sin(side)])
    heading = (
        side
        + math.pi / 2 * rng.choice([-1.0, 1.0])
        + rng.uniform(-spec.goal_heading_spread_rad, spec.goal_heading_spread_rad)
    )
    target = rng.uniform(*spec.goal_clearance_m)
    # A straight footprint only translates along the ray: built once, not at every bisection step
    # (the bisection was 80 % of a field's generation, a sweep's per-run overhead).
    at_origin = footprint_polygon(np.array([0.0, 0.0, heading, 0.0, 0.0]), params.robot)
    near, far = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (near + far)
        p = np.asarray(centre) + mid * ray
        if translate(at_origin, p[0], p[1]).distance(obstacle) < target:
            near = mid
        else:
            far = mid
    p = np.asarray(centre) + far * ray
    q = _straight(p[0], p[1], math.atan2(math.sin(heading), math.cos(heading)))
    fp = footprint_polygon(np.asarray(q), params.robot)
    room = spec.workspace.polygon()
    if not room.buffer(-spec.wall_gap_m).contains(fp):
        return None
    if not spec.goal_clearance_m[0] <= fp.distance(obstacle) <= spec.goal_clearance_m[1]:
        return None
    return q, side


def real_field(
    seed: int,
    start_heading_rad: float = math.pi / 2,
    *,
    spec: RealFieldSpec | None = None,
    params: Params | None = None,
    name: str | None = None,
) -> Scenario:
    """A field of the real kind (module notes) drawn from ``seed``; see RealFieldSpec.

    Args:
        seed: the generator's seed (TEST_SEEDS for tests and figures, TUNING_SEEDS to tune).
        start_heading_rad: the straight start robot's heading (pi/2: facing the field).
        spec: the field's make-up; default RealFieldSpec().
        params: the robot whose footprint places the goal and keeps the start clear.
        name: the scenario's name; default ``field_{seed}_{heading in degrees}``.
    """
    spec = spec if spec is not None else RealFieldSpec()
    params = params if params is not None else Params()
    rng = np.random.default_rng(seed)
    ws = spec.workspace
    room = ws.polygon()
    inner = room.buffer(-spec.wall_gap_m)
    while True:
        area = rng.uniform(*spec.object_area_m2)
        outline = _round(object_outline(rng, area))
        radius = float(np.linalg.norm(outline, axis=1).max())
        x_lo, x_hi = (
            ws.x_min + radius + spec.object_margin_m,
            ws.x_max - radius - spec.object_margin_m,
        )
        y_hi = min(spec.object_y_m[1], ws.y_max - radius - spec.object_margin_m)
        centre = _round([rng.uniform(x_lo, x_hi), rng.uniform(spec.object_y_m[0], y_hi)])
        placed = Polygon(outline + centre)
        goal = _goal_beside(rng, placed, centre, spec, params)
        if goal is None:
            continue
        goal_q, side = goal
        goal_fp = footprint_polygon(np.asarray(goal_q), params.robot)
        start_q = _straight(
            centre[0] + rng.uniform(-spec.start_x_spread_m, spec.start_x_spread_m),
            centre[1] - rng.uniform(*spec.start_below_m),
            start_heading_rad,
        )
        start_fp = footprint_polygon(np.asarray(start_q), params.robot)
        if (
            not room.buffer(-spec.start_clearance_m).contains(start_fp)
            or start_fp.distance(placed) < spec.start_clearance_m
        ):
            continue
        boxes = _boxes_around(rng, placed, centre, goal_q, side, goal_fp, start_fp, inner, spec)
        if boxes is None:
            continue
        break
    heading_deg = int(round(math.degrees(start_heading_rad)))
    scenario = Scenario(
        name=name or f"field_{seed}_{heading_deg}",
        random_seed=int(seed),
        workspace=ws,
        obstacles=[Obstacle(vertices=np.asarray(b.exterior.coords)[:-1].tolist()) for b in boxes],
        manipulandum=Manipulandum(
            outline=outline.tolist(), pose=[float(centre[0]), float(centre[1]), 0.0]
        ),
        initial_configuration=start_q,
        goal=Goal(configuration=goal_q),
        duration_s=spec.duration_s,
        params=params,
    )
    validate_scenario(scenario)
    return scenario


def _boxes_around(rng, placed, centre, goal_q, side, goal_fp, start_fp, inner, spec):
    """The quadrilaterals of a real field, the first one forming the goal's pocket; None when
    one of them finds no place in spec.attempts draws."""
    count = int(rng.integers(spec.box_count[0], spec.box_count[1] + 1))
    boxes: list[Polygon] = []
    away = np.array([math.cos(side), math.sin(side)])
    axis = np.array([math.cos(goal_q[2]), math.sin(goal_q[2])])
    for k in range(count):
        for _ in range(spec.attempts):
            if k == 0:
                c = (
                    np.asarray(goal_q[:2])
                    + rng.uniform(*spec.pocket_offset_m) * away
                    + rng.uniform(-0.5, 0.5) * spec.box_size_m[0] * axis
                )
            else:
                angle, r = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(*spec.box_radius_m)
                c = np.asarray(centre) + r * np.array([math.cos(angle), math.sin(angle)])
            quad = convex_quadrilateral(rng, c, spec)
            if (
                inner.contains(quad)
                and quad.distance(placed) >= spec.obstacle_gap_m
                and all(quad.distance(b) >= spec.obstacle_gap_m for b in boxes)
                and quad.distance(goal_fp) >= spec.goal_clearance_m[0]
                and quad.distance(start_fp) >= spec.start_clearance_m
            ):
                boxes.append(quad)
                break
        else:
            return None
    return boxes


def _box_scenario(name, seed, workspace, boxes, start, goal, params) -> Scenario:
    x0, y0, x1, y1 = workspace
    return Scenario(
        name=name,
        random_seed=int(seed),
        workspace=Workspace(x0, x1, y0, y1),
        obstacles=[Obstacle(vertices=np.asarray(b.exterior.coords)[:-1].tolist()) for b in boxes],
        initial_configuration=list(start),
        goal=Goal(configuration=list(goal)),
        params=params if params is not None else Params(),
    )


BOX_DRAWS_PER_BOX = 1000
"""box_arena's seeded draws per box before it says the arena has no room: the arenas it is
used at (20-100 boxes, 10 % coverage) place every box within 2.6 draws, 0.26 % of this
budget; an arena the start's and goal's keep-out fill would otherwise draw for ever."""


def box_arena(
    count: int, seed: int, params: Params | None = None, coverage: float = 0.10
) -> Scenario:
    """count boxes of 0.16 x 0.10 m at seeded random poses in a square arena (module notes).

    Boxes keep 0.15 m from the start and goal footprints and 0.01 m from each other.

    Raises:
        ValueError: count below 1 or coverage outside (0, 1); or an arena so small (few boxes
            at a high coverage) that ``BOX_DRAWS_PER_BOX`` draws per box find no free place.
    """
    if count < 1:
        raise ValueError(f"box_arena: count must be at least 1, got {count}")
    if not 0.0 < coverage < 1.0:
        raise ValueError(f"box_arena: coverage must be in (0, 1), got {coverage}")
    rng = np.random.default_rng(seed)
    half = math.sqrt(count * BOX_SIZE_M[0] * BOX_SIZE_M[1] / coverage) / 2
    start = [0.0, -half + 0.25, math.pi / 2, 0.0, 0.0]
    goal = [0.0, half - 0.25, math.pi / 2, 0.0, 0.0]
    robot = (params or Params()).robot
    keep_out = shapely.union_all(
        [footprint_polygon(np.array(q), robot).buffer(0.15) for q in (start, goal)]
    )
    w, h = BOX_SIZE_M
    corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
    boxes: list[Polygon] = []
    draws = 0
    while len(boxes) < count:
        if draws == BOX_DRAWS_PER_BOX * count:
            raise ValueError(
                f"box_arena: {count} boxes at coverage {coverage} make a {2 * half:.2f} m arena "
                f"with room for only {len(boxes)} of them outside the start's and goal's "
                f"keep-out ({BOX_DRAWS_PER_BOX * count} draws); use more boxes or a lower coverage"
            )
        draws += 1
        c, a = rng.uniform(-half + 0.1, half - 0.1, 2), rng.uniform(0, math.pi)
        poly = Polygon(corners @ _rotation(a).T + c)
        if poly.intersects(keep_out) or any(poly.distance(b) < 0.01 for b in boxes):
            continue
        boxes.append(poly)
    return _box_scenario(
        f"random_{count}_{seed}", seed, (-half, -half, half, half), boxes, start, goal, params
    )


def open_box_arena(
    count: int, seed: int, params: Params | None = None, coverage: float = 0.08
) -> Scenario:
    """count boxes at coverage of the floor, corner to corner (module notes).

    The straight start robot sits 0.3 m from the lower-left corner and the goal 0.3 m from the
    upper-right one, both heading along the diagonal; no box within 0.1 m of either footprint;
    boxes may overlap each other.
    """
    rng = np.random.default_rng(seed)
    margin = 0.3
    side = math.sqrt(count * BOX_SIZE_M[0] * BOX_SIZE_M[1] / coverage) + 2 * margin
    start = [margin, margin, math.pi / 4, 0.0, 0.0]
    goal = [side - margin, side - margin, math.pi / 4, 0.0, 0.0]
    robot = (params or Params()).robot
    keep_out = [footprint_polygon(np.array(q), robot).buffer(0.1) for q in (start, goal)]
    template = box(-BOX_SIZE_M[0] / 2, -BOX_SIZE_M[1] / 2, BOX_SIZE_M[0] / 2, BOX_SIZE_M[1] / 2)
    boxes: list[Polygon] = []
    while len(boxes) < count:
        x, y = rng.uniform(0.0, side, 2)
        poly = translate(rotate(template, rng.uniform(0.0, 180.0)), x, y)
        if not any(poly.intersects(k) for k in keep_out):
            boxes.append(poly)
    return _box_scenario(
        f"open_{count}_{seed}", seed, (0.0, 0.0, side, side), boxes, start, goal, params
    )


TIGHT_KINDS = ("bay", "channel", "hairpin")
"""The kinds of tight field (tight_field); ``tight_field(seed)`` takes TIGHT_KINDS[seed % 3]."""


@dc.dataclass(frozen=True)
class TightFieldSpec:
    """What a tight field is made of (issue 16): passages only a bent robot fits.

    Every width comes from the robot's wheel-inclusive footprint (geometry.footprint_polygon)
    bent to the shape that fits the passage (arc_fit), plus the drawn clearance per side.

    Args:
        bay_radius_m: range of a bay's centre-line radius.
        bay_arc_deg: range of a bay's arc, from its mouth on the room's wall to its end.
        bay_side_m: range of the clearance per side of the bent robot in a bay.
        channel_radius_m: range of a channel's centre-line radius.
        channel_arc_deg: range of a channel's arc between the mouths of its two rooms.
        channel_side_m: range of the clearance per side of the bent robot in a channel.
        hairpin_bend_deg: range of the whole body's bend in a hairpin pocket (2 kappa L, both
            segments alike; 180 deg is the cable chain's limit).
        hairpin_side_m: range of the clearance per side around the hairpin robot's footprint.
        hairpin_depth_m: range of how far past the room's wall the hairpin robot's bend sits.
        room_size_m: a room's width along the wall that holds the mouth, and its depth.
        room_gap_m: least material between the two rooms of a channel.
        wall_m: material kept around the free space, to the workspace's edge.
        start_clearance_m: least distance of a straight start or goal footprint to a wall.
        fit_curvatures: curvatures tried by arc_fit on each side of zero.
        arc_step_deg: angular step of the walls' arcs.
        duration_s: the scenario's time budget; None leaves it to the plan (as RealFieldSpec).
        attempts: draws of a start or goal pose before the field is drawn again.
    """

    bay_radius_m: tuple = (0.11, 0.13)
    bay_arc_deg: tuple = (150.0, 165.0)
    bay_side_m: tuple = (0.008, 0.012)
    channel_radius_m: tuple = (0.2, 0.3)
    channel_arc_deg: tuple = (90.0, 130.0)
    channel_side_m: tuple = (0.010, 0.010)
    hairpin_bend_deg: tuple = (150.0, 170.0)
    hairpin_side_m: tuple = (0.008, 0.012)
    hairpin_depth_m: tuple = (0.02, 0.05)
    room_size_m: tuple = (0.7, 0.5)
    room_gap_m: float = 0.1
    wall_m: float = 0.05
    start_clearance_m: float = 0.06
    fit_curvatures: int = 24
    arc_step_deg: float = 1.0
    duration_s: float | None = None
    attempts: int = 200


@dc.dataclass(frozen=True)
class TightLayout:
    """A tight field and how it was made (tight_layout).

    Fields:
        scenario: the field (validated).
        kind: one of TIGHT_KINDS.
        side_m: the drawn clearance per side of the bent robot.
        bent_configuration: the bent robot in the passage with side_m on each side: in a
            bay or hairpin pocket the goal, in a channel at the middle of its arc.
        mouth: (2, 2) the segment where the passage leaves its (first) room; for a hairpin
            pocket the segment across the pocket at its finger's base.
        centre, inner_radius_m, outer_radius_m, arc_rad: the circular passage (bay, channel:
            its walls' centre and radii, and its angles [from, to] counter-clockwise); None
            for a hairpin pocket.
    """

    scenario: Scenario
    kind: str
    side_m: float
    bent_configuration: np.ndarray
    mouth: np.ndarray
    centre: np.ndarray | None = None
    inner_radius_m: float | None = None
    outer_radius_m: float | None = None
    arc_rad: tuple | None = None


def _sector(centre, r_in: float, r_out: float, a0: float, a1: float, step_rad: float) -> Polygon:
    """The annular sector between radii r_in, r_out and angles a0 < a1 (counter-clockwise)."""
    n = max(2, int(math.ceil((a1 - a0) / step_rad)) + 1)
    angles = np.linspace(a0, a1, n)
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    return Polygon(
        np.vstack([np.asarray(centre) + r_out * ring, np.asarray(centre) + r_in * ring[::-1]])
    )


def _walls(free, bounds) -> list[Polygon]:
    """The workspace minus the free space as hole-free polygons (cut through each hole)."""
    from shapely.ops import split

    rest = shapely.set_precision(box(*bounds).difference(free), 10.0**-_DECIMALS)
    pieces = list(getattr(rest, "geoms", [rest]))
    out = []
    while pieces:
        piece = pieces.pop()
        if not piece.interiors:
            out.append(piece)
            continue
        x = float(Polygon(piece.interiors[0]).centroid.x)
        cut = shapely.LineString([(x, bounds[1] - 1.0), (x, bounds[3] + 1.0)])
        parts = shapely.set_precision(split(piece, cut), 10.0**-_DECIMALS)
        pieces.extend(g for g in getattr(parts, "geoms", [parts]) if g.area > 0)
    return out


def _free_pose(rng, region: Polygon, clearance: float, params: Params, attempts: int, heading=None):
    """A straight pose drawn in region whose footprint keeps clearance from its edge."""
    inner = region.buffer(-clearance)
    x0, y0, x1, y1 = region.bounds
    for _ in range(attempts):
        h = rng.uniform(-math.pi, math.pi) if heading is None else heading
        q = _straight(
            rng.uniform(x0, x1), rng.uniform(y0, y1), math.atan2(math.sin(h), math.cos(h))
        )
        if inner.contains(footprint_polygon(np.asarray(q), params.robot)):
            return q
    return None


def _rotated_room(origin, along, across, depth_m: float, across_m: tuple) -> Polygon:
    """The rectangle origin + s along + t across, s in [0, depth_m], t in across_m."""
    o, a, c = (np.asarray(v, float) for v in (origin, along, across))
    t0, t1 = across_m
    return Polygon([o + t0 * c, o + depth_m * a + t0 * c, o + depth_m * a + t1 * c, o + t1 * c])


def _bay(rng, spec: TightFieldSpec, params: Params):
    radius = rng.uniform(*spec.bay_radius_m)
    arc = math.radians(rng.uniform(*spec.bay_arc_deg))
    side = rng.uniform(*spec.bay_side_m)
    fit = arc_fit(radius, params, spec.fit_curvatures)
    r_in, r_out = fit.inner_radius_m - side, fit.outer_radius_m + side
    width, depth = spec.room_size_m
    room = box(0.0, -depth, width, 0.0)
    # The mouth on the room's top wall, its middle in the room's right half.
    centre = np.array([rng.uniform(0.5, 0.8) * width - radius, 0.0])
    step = math.radians(spec.arc_step_deg)
    bay = _sector(centre, r_in, r_out, -step, arc, step)  # a step into the room: one region
    end_cap = _sector(centre, r_in, r_out, arc, arc + math.pi / 2, step)
    # The bent goal as deep as its clearance to the bay's end allows (bisection on its angle).
    near, far = 0.0, arc
    for _ in range(40):
        mid = 0.5 * (near + far)
        fp = footprint_polygon(fit.configuration(centre, mid), params.robot)
        near, far = (
            (mid, far)
            if fp.distance(end_cap) >= side and not fp.intersects(end_cap)
            else (near, mid)
        )
    goal = fit.configuration(centre, near)
    start = _free_pose(rng, room, spec.start_clearance_m, params, spec.attempts)
    if start is None:
        return None
    mouth = np.array([centre + [r_in, 0.0], centre + [r_out, 0.0]])
    return dict(
        free=shapely.union_all([room, bay]),
        start=start,
        goal=goal,
        side=side,
        bent=goal,
        mouth=mouth,
        centre=centre,
        r_in=r_in,
        r_out=r_out,
        arc=(0.0, arc),
    )


def _channel(rng, spec: TightFieldSpec, params: Params):
    radius = rng.uniform(*spec.channel_radius_m)
    arc = math.radians(rng.uniform(*spec.channel_arc_deg))
    side = rng.uniform(*spec.channel_side_m)
    fit = arc_fit(radius, params, spec.fit_curvatures)
    r_in, r_out = fit.inner_radius_m - side, fit.outer_radius_m + side
    centre = np.zeros(2)
    a0, a1 = math.pi / 2 - arc / 2, math.pi / 2 + arc / 2
    step = math.radians(spec.arc_step_deg)
    channel = _sector(centre, r_in, r_out, a0 - step, a1 + step, step)
    width, depth = spec.room_size_m
    # Each room leaves its mouth along the circle's tangent, away from the channel; its inner
    # edge stays far enough from the centre that room_gap_m of material parts the two rooms.
    inner = spec.room_gap_m / (2.0 * math.sin(arc / 2))
    rooms = []
    for angle, turn in ((a1, 1.0), (a0, -1.0)):
        radial = np.array([math.cos(angle), math.sin(angle)])
        along = turn * np.array([-radial[1], radial[0]])
        rooms.append(_rotated_room(centre, along, radial, depth, (inner, inner + width)))
    start = _free_pose(rng, rooms[0], spec.start_clearance_m, params, spec.attempts)
    goal = _free_pose(rng, rooms[1], spec.start_clearance_m, params, spec.attempts)
    if start is None or goal is None:
        return None
    mouth = np.array(
        [
            centre + r_in * np.array([math.cos(a1), math.sin(a1)]),
            centre + r_out * np.array([math.cos(a1), math.sin(a1)]),
        ]
    )
    return dict(
        free=shapely.union_all([*rooms, channel]),
        start=start,
        goal=goal,
        side=side,
        bent=fit.configuration(centre, math.pi / 2),
        mouth=mouth,
        centre=centre,
        r_in=r_in,
        r_out=r_out,
        arc=(a0, a1),
    )


def _swept_up(q, params: Params, side: float, rise_m: float) -> Polygon:
    """The footprint at q grown by side, swept down by rise_m (exactly: each convex part's
    hull with its moved copy; the bridge as its segments and round joints)."""
    geometry = robot_geometry(np.asarray(q, float), params.robot)
    parts = geometry.lu_polygons() + geometry.wheel_polygons()
    line = geometry.centerline
    half = geometry.bridge_width_m / 2.0
    parts += [
        shapely.LineString(line[i : i + 2]).buffer(half, cap_style="flat")
        for i in range(len(line) - 1)
    ]
    parts += [shapely.Point(p).buffer(half) for p in line[1:-1]]
    grown = [p.buffer(side) for p in parts]
    return shapely.union_all(
        [shapely.MultiPolygon([g, translate(g, 0.0, -rise_m)]).convex_hull for g in grown]
    )


def _hairpin(rng, spec: TightFieldSpec, params: Params):
    bend = math.radians(rng.uniform(*spec.hairpin_bend_deg))
    side = rng.uniform(*spec.hairpin_side_m)
    depth_in = rng.uniform(*spec.hairpin_depth_m)
    kappa = bend / (2.0 * params.robot.segment_length_m)
    width, depth = spec.room_size_m
    room = box(0.0, -depth, width, 0.0)
    # Heading 0: both LUs point along +y_B = +y, the open side of the U leads into the pocket.
    at_origin = footprint_polygon(np.array([0.0, 0.0, 0.0, kappa, kappa]), params.robot)
    x_lo, y_lo, x_hi, y_hi = at_origin.bounds
    x = rng.uniform(0.3, 0.7) * width - 0.5 * (x_lo + x_hi)
    goal = np.array([x, depth_in - y_lo, 0.0, kappa, kappa])
    # Swept from the goal down until the grown footprint is wholly in the room.
    pocket = _swept_up(goal, params, side, depth_in + (y_hi - y_lo) + 2.0 * side)
    start = _free_pose(rng, room, spec.start_clearance_m, params, spec.attempts)
    if start is None:
        return None
    # The finger's base: the lowest point of the material between the arms.
    finger = shapely.union_all([room, pocket])
    hull_gap = shapely.Polygon(footprint_polygon(goal, params.robot).convex_hull).difference(finger)
    base = max(getattr(hull_gap, "geoms", [hull_gap]), key=lambda g: g.area).bounds[1]
    g_lo, _, g_hi, _ = pocket.bounds
    mouth = np.array([[g_lo, base], [g_hi, base]])
    return dict(free=finger, start=start, goal=goal, side=side, bent=goal, mouth=mouth)


def tight_layout(
    seed: int,
    kind: str | None = None,
    *,
    spec: TightFieldSpec | None = None,
    params: Params | None = None,
    name: str | None = None,
) -> TightLayout:
    """A tight field and its make-up (TightLayout); tight_field returns its scenario.

    Kinds (TightFieldSpec holds the ranges drawn from ``seed``):

    - ``bay``: a curved dead-end bay off a room's top wall, an annular sector about a centre on
      the wall; its width is the bent robot's radial extent (arc_fit at the centre-line
      radius) plus the clearance per side; the goal is the bent robot as deep in the bay as
      its clearance to the bay's end allows; the straight start anywhere in the room.
    - ``channel``: two rooms joined by a narrow channel, an annular sector as wide as the
      bent robot's extent plus the clearance per side; each room leaves its mouth along the
      circle's tangent; straight start in one room, straight goal in the other.
    - ``hairpin``: a pocket off a room's top wall that the robot bent into a U (both LUs
      pointing into the pocket) enters by a straight slide: the grown U footprint swept from
      the room, a finger of wall between the arms; the goal is the U at the pocket's end.

    Args:
        seed: the generator's seed (TEST_SEEDS for tests and figures, TUNING_SEEDS to tune).
        kind: one of TIGHT_KINDS; default TIGHT_KINDS[seed % 3].
        spec: the ranges; default TightFieldSpec().
        params: the robot whose footprint sets every width.
        name: the scenario's name; default ``tight_{kind}_{seed}``.
    """
    spec = spec if spec is not None else TightFieldSpec()
    params = params if params is not None else Params()
    kind = TIGHT_KINDS[int(seed) % len(TIGHT_KINDS)] if kind is None else kind
    makers = {"bay": _bay, "channel": _channel, "hairpin": _hairpin}
    if kind not in makers:
        raise ValueError(f"kind must be one of {TIGHT_KINDS}, got {kind!r}")
    rng = np.random.default_rng(seed)
    while True:
        made = makers[kind](rng, spec, params)
        if made is not None:
            break
    free = shapely.set_precision(made["free"], 10.0**-_DECIMALS)
    x0, y0, x1, y1 = free.bounds
    bounds = (x0 - spec.wall_m, y0 - spec.wall_m, x1 + spec.wall_m, y1 + spec.wall_m)
    walls = _walls(free, bounds)
    goal = [float(v) for v in np.round(made["goal"], _DECIMALS + 1)]
    scenario = Scenario(
        name=name or f"tight_{kind}_{seed}",
        random_seed=int(seed),
        workspace=Workspace(bounds[0], bounds[2], bounds[1], bounds[3]),
        obstacles=[Obstacle(vertices=np.asarray(w.exterior.coords)[:-1].tolist()) for w in walls],
        initial_configuration=list(made["start"]),
        goal=Goal(configuration=goal),
        duration_s=spec.duration_s,
        params=params,
    )
    validate_scenario(scenario)
    arc = made.get("arc")
    return TightLayout(
        scenario=scenario,
        kind=kind,
        side_m=float(made["side"]),
        bent_configuration=np.asarray(made["bent"], float),
        mouth=made["mouth"],
        centre=made.get("centre"),
        inner_radius_m=made.get("r_in"),
        outer_radius_m=made.get("r_out"),
        arc_rad=arc,
    )


def tight_field(
    seed: int,
    kind: str | None = None,
    *,
    spec: TightFieldSpec | None = None,
    params: Params | None = None,
    name: str | None = None,
) -> Scenario:
    """A tight field (tight_layout's kinds) drawn from ``seed``: its scenario."""
    return tight_layout(seed, kind, spec=spec, params=params, name=name).scenario


def _flow(value) -> str:
    return yaml.safe_dump(value, default_flow_style=True, width=10**6, sort_keys=False).strip()


def scenario_yaml(scenario: Scenario, comment: str = "") -> str:
    """The scenario as YAML in the style of scenarios/*.yaml (parameters left at defaults
    are not written; a ``comment`` becomes the leading # lines)."""
    lines = [f"# {line}" if line else "#" for line in comment.splitlines()]
    ws = scenario.workspace
    lines += [
        f"name: {scenario.name}",
        f"random_seed: {scenario.random_seed}",
        "workspace: "
        + _flow({"x_min": ws.x_min, "x_max": ws.x_max, "y_min": ws.y_min, "y_max": ws.y_max}),
        "obstacles:" if scenario.obstacles else "obstacles: []",
    ]
    lines += [f"  - vertices: {_flow(o.vertices)}" for o in scenario.obstacles]
    if scenario.manipulandum is not None:
        lines += [
            "manipulandum:",
            f"  outline: {_flow(scenario.manipulandum.outline)}",
            f"  pose: {_flow(scenario.manipulandum.pose)}",
        ]
    goal = scenario.goal.configuration
    assert goal is not None, "scenario_yaml writes a configuration goal (the generated fields')"
    lines += [
        f"initial_configuration: {_flow(list(scenario.initial_configuration))}",
        "goal: " + _flow({"configuration": list(goal)}),
    ]
    if scenario.duration_s is not None:
        lines.append(f"duration_s: {scenario.duration_s}")
    return "\n".join(lines) + "\n"


def write_scenario_yaml(scenario: Scenario, path: str | Path, comment: str = "") -> Path:
    """Write scenario_yaml(scenario, comment) to path; returns the path."""
    path = Path(path)
    path.write_text(scenario_yaml(scenario, comment))
    return path


def write_pocket_scenarios(directory: str | Path) -> list[Path]:
    """Write scenarios/pocket_1..4.yaml from POCKET_CASES (the shipped files are its output)."""
    out = []
    for name, (seed, heading) in POCKET_CASES.items():
        scenario = real_field(seed, heading, name=name)
        comment = (
            f"{name}: a field of the real kind, generated by\n"
            f"twosr_drake.planning.fields.real_field(seed {seed}, start_heading_rad="
            f"{heading!r}) (fields.POCKET_CASES).\n"
            "An irregular object, 5-6 quadrilaterals around it, the straight goal tucked "
            "beside the object\n"
            "30-60 mm (wheels included) from the nearest obstacle, both straight legs along "
            "its axis blocked.\n"
            "Regenerate: python -m twosr_drake.planning.fields scenarios/"
        )
        out.append(write_scenario_yaml(scenario, Path(directory) / f"{name}.yaml", comment))
    return out


if __name__ == "__main__":
    import sys

    for written in write_pocket_scenarios(sys.argv[1] if len(sys.argv) > 1 else "scenarios"):
        print(written)
