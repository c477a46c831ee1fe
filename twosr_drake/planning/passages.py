"""Poses and shapes proposed from the free space itself, where the guide sees no passage.

VMMP's guide (stages 2-7) follows passages whose clearance reaches tau = a + delta: the LU
with its wheels beside the medial axis. A passage narrower than that, which the robot still
passes bent (a curved channel or bay as wide as the bent footprint plus a few mm per side),
leaves the guide without a route there, and the mode-graph search without poses or shapes in
it. ``passage_proposals`` gives it both, from the Voronoi graph G of stage 1 (the medial
axis, every edge, not only G^):

1. the medial route: the shortest path in G from the start's body frame to the goal's over
   the edges whose un-inflated clearance is at least half the straight footprint's width (no
   narrower gap holds any shape of the robot);
2. its narrow stretches: where the route's clearance from the inflated obstacles is below
   tau. Each stretch, run on by half a robot length at both ends, is fitted with a circle
   (least squares on the route's points); ``arc_fit`` turns the circle into the robot's
   constant-curvature shape (kappa1 = kappa2, the chain's segments bent alike) and the
   placement of {B} that needs the narrowest annulus about the circle's centre;
3. anchors in that shape along the stretch, every planning.passage.anchor_step_m of route, each the
   fitted placement at that angle about the centre and then moved (across the route, and in
   heading) to where its wheel-inclusive footprint keeps the most clearance from the real
   obstacles; the anchors continue half a robot length past the stretch's ends, into the
   rooms it joins, so the robot can turn into the passage from a pose outside it; where the
   circle's continuation meets a room's wall beside the mouth, those run-on anchors are turned
   about the stretch's end (the body stays in the mouth, its part in the room swings clear)
   and moved across, each by the least change from the anchor before it (within
   planning.passage.entry_reach_m, entry_turn_rad) that the search's own rigid-move check at its
   least margin finds free, and the straight move from its neighbour toward the passage with
   it, so that the search has the entry as straight moves between them;
4. stations for the reshapes: on the route before and after each stretch, the point of
   largest clearance within planning.passage.station_reach_m, with planning.passage.station_headings
   headings (the swing of a bend needs room, most of it in the widest place nearby);
5. a retreat from a goal in a pocket: the goal pose slid back in its own shape along the
   direction it can slide farthest (up to a robot length), a few anchors on the way.

The search (modegraph.plan_mode_graph) takes these as extra anchors, in order along the
medial route, and the stretches' shapes as reshape targets; it checks every pose, move and
reshape against the margin itself, so a proposal that does not fit is simply no node.
"""

from __future__ import annotations

import dataclasses as dc
import math

import networkx as nx
import numpy as np
import shapely

from twosr_drake.geometry import footprint_polygon, wrap_angle
from twosr_drake.params import Params
from twosr_drake.planning.execution import footprint_clearances, needs_reshape
from twosr_drake.planning.margin import planning_margin_m
from twosr_drake.planning.rigid import ShapeCheck, moves_free
from twosr_drake.planning.traversable import clearance_threshold
from twosr_drake.planning.voronoi import FreeSpace, edge_points

_FIT_ITERATIONS = 20
"""Fixed-point steps of arc_fit's placement (it converges in 3-6)."""

_FIT_TOLERANCE_M = 1e-6
"""arc_fit centres the footprint's radial extent on the radius to this."""

_ORDER_STEP_M = 1e-6
"""Route offsets that only order proposals placed at one point of the route."""


@dc.dataclass(frozen=True)
class ArcFit:
    """The bent robot that fits a circular passage best (arc_fit).

    Fields:
        kappa_per_m: both segments' curvature; positive: the circle's centre lies on the
            +y_B side of the body frame.
        body_radius_m: distance of {B} from the circle's centre.
        inner_radius_m, outer_radius_m: nearest and farthest footprint point from the centre.
    """

    kappa_per_m: float
    body_radius_m: float
    inner_radius_m: float
    outer_radius_m: float

    @property
    def span_m(self) -> float:
        """Radial width the footprint needs while it turns about the centre."""
        return self.outer_radius_m - self.inner_radius_m

    def configuration(self, centre, angle_rad: float) -> np.ndarray:
        """The fitted robot with {B} at polar angle angle_rad about centre, the circle's
        tangent as its heading (counter-clockwise travel for kappa > 0)."""
        theta = angle_rad + (math.pi / 2 if self.kappa_per_m > 0 else -math.pi / 2)
        x, y = np.asarray(centre, float) + self.body_radius_m * np.array(
            [math.cos(angle_rad), math.sin(angle_rad)]
        )
        return np.array([x, y, float(wrap_angle(theta)), self.kappa_per_m, self.kappa_per_m])


def _radial_extent(outline, centre) -> tuple[float, float]:
    points = np.asarray(outline.exterior.coords)
    return (
        float(outline.distance(shapely.Point(centre))),
        float(np.linalg.norm(points - np.asarray(centre), axis=1).max()),
    )


def arc_fit(radius_m: float, params: Params, samples: int = 24) -> ArcFit:
    """The shape (kappa1 = kappa2) and placement of the robot that turns about a circle's centre
    in the narrowest annulus centred on radius_m.

    For each curvature on a grid (samples per sign, up to the chain's limit) {B} is put on
    the circle's normal at the distance that centres the footprint's radial extent on
    radius_m; the curvature with the smallest extent wins. The extent's middle moves with {B}
    almost one to one, so a fixed-point iteration finds that distance to 1 um in a few steps.
    """
    limit = params.robot.curvature_limit_per_m
    best = None
    for kappa in np.r_[
        np.linspace(limit / samples, limit, samples), -np.linspace(limit / samples, limit, samples)
    ]:
        outline = footprint_polygon(np.array([0.0, 0.0, 0.0, kappa, kappa]), params.robot)
        side = 1.0 if kappa > 0 else -1.0  # the centre of curvature is on +y_B for kappa > 0
        body = radius_m
        for _ in range(_FIT_ITERATIONS):
            lo, hi = _radial_extent(outline, (0.0, side * body))
            error = radius_m - 0.5 * (lo + hi)
            if abs(error) < _FIT_TOLERANCE_M:
                break
            body += error
        if lo <= 0.0 or abs(error) >= _FIT_TOLERANCE_M:
            continue  # the body would wrap round the centre
        if best is None or hi - lo < best.span_m:
            best = ArcFit(float(kappa), float(body), lo, hi)
    if best is None:
        raise ValueError(f"radius_m: no bent robot turns about a circle of {radius_m} m")
    return best


def fit_circle(points) -> tuple[np.ndarray, float, float]:
    """Least-squares circle through points (n, 2): centre, radius and the RMS distance of the
    points from it (the algebraic fit x^2 + y^2 + D x + E y + F = 0)."""
    p = np.asarray(points, dtype=float)
    mean = p.mean(axis=0)
    q = p - mean  # centred, so the solve is well conditioned
    a = np.column_stack([q, np.ones(len(q))])
    d, e, f = np.linalg.lstsq(a, -(q**2).sum(axis=1), rcond=None)[0]
    centre = -0.5 * np.array([d, e])
    radius = math.sqrt(max(centre @ centre - f, 0.0))
    rms = float(np.sqrt(np.mean((np.linalg.norm(q - centre, axis=1) - radius) ** 2)))
    return centre + mean, radius, rms


@dc.dataclass(frozen=True)
class PassageProposals:
    """What passage_proposals found.

    Fields:
        route: (n, 2) the medial route from the start's body frame to the goal's.
        configurations: (m, 5) proposed anchors (pose and shape), in order along the route.
        route_offsets_m: (m,) arc length of each anchor's projection on the route.
        shapes: the stretches' fitted shapes (kappa1, kappa2), the reshape targets.
        stretches: number of narrow stretches on the route.
    """

    route: np.ndarray
    configurations: np.ndarray
    route_offsets_m: np.ndarray
    shapes: list
    stretches: int


def medial_route(graph: nx.Graph, space: FreeSpace, start_xy, goal_xy, params: Params):
    """(n, 2) the shortest path in the Voronoi graph between the vertices nearest to start_xy
    and goal_xy over edges at least half the straight footprint wide (module notes); None
    when they are not connected so."""
    outline = footprint_polygon(np.zeros(5), params.robot)
    x0, y0, x1, y1 = outline.bounds
    need = 0.5 * min(x1 - x0, y1 - y0) - space.inflation_m
    wide = graph.edge_subgraph(
        [(u, v) for u, v, d in graph.edges(data=True) if d["clearance"] >= need]
    )
    if wide.number_of_nodes() == 0:
        return None
    nodes = list(wide.nodes)
    positions = np.array([wide.nodes[n]["pos"] for n in nodes])
    ends = []
    for xy in (start_xy, goal_xy):
        ends.append(nodes[int(np.argmin(np.linalg.norm(positions - np.asarray(xy), axis=1)))])
    try:
        path = nx.shortest_path(wide, ends[0], ends[1], weight="length")
    except nx.NetworkXNoPath:
        return None
    parts = [edge_points(wide, a, b) for a, b in zip(path[:-1], path[1:])]
    points = (
        [np.asarray(start_xy, float)[None]]
        + [p for p in parts]
        + [np.asarray(goal_xy, float)[None]]
    )
    route = np.vstack(points)
    keep = np.r_[True, np.linalg.norm(np.diff(route, axis=0), axis=1) > 1e-9]
    return route[keep]


def _resample(route: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(route, axis=0), axis=1))]
    at = np.linspace(0.0, s[-1], max(2, int(math.ceil(s[-1] / step_m)) + 1))
    return np.column_stack([np.interp(at, s, route[:, 0]), np.interp(at, s, route[:, 1])]), at


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[0::2], edges[1::2] - 1))


def _moved(configurations, offsets_m, turns_rad, pivots=None) -> np.ndarray:
    """(n * g, 5) each configuration moved across its heading by offsets_m[k] after a turn by
    turns_rad[k] (about its body frame, or about its row of pivots (n, 2)), for every k of g."""
    q = np.asarray(configurations, float)
    g = len(offsets_m)
    tried = np.repeat(q, g, axis=0)
    offset, turn = np.tile(offsets_m, len(q)), np.tile(turns_rad, len(q))
    if pivots is not None:
        centre = np.repeat(np.asarray(pivots, float), g, axis=0)
        arm = tried[:, :2] - centre
        cos, sin = np.cos(turn), np.sin(turn)
        tried[:, 0] = centre[:, 0] + cos * arm[:, 0] - sin * arm[:, 1]
        tried[:, 1] = centre[:, 1] + sin * arm[:, 0] + cos * arm[:, 1]
    tried[:, 0] += -np.sin(tried[:, 2]) * offset
    tried[:, 1] += np.cos(tried[:, 2]) * offset
    tried[:, 2] = wrap_angle(tried[:, 2] + turn)
    return tried


def _best_nearby(configurations, tree, workspace, params: Params, offsets_m, turns_rad):
    """Each configuration moved across its heading by one of offsets_m and turned by one of
    turns_rad, whichever keeps its footprint clearest (one vectorized batch)."""
    q = np.asarray(configurations, float)
    grid = np.array([(o, t) for o in offsets_m for t in turns_rad])
    n, g = len(q), len(grid)
    tried = _moved(q, grid[:, 0], grid[:, 1])
    clear = footprint_clearances(
        tried, tree, workspace, params, cap_m=params.planning.execution.clearance_cap_m
    )
    best = clear.reshape(n, g).argmax(axis=1)
    return tried.reshape(n, g, 5)[np.arange(n), best]


def _entry_chain(q, order, step, pivot, check: ShapeCheck, params: Params, grid) -> None:
    """Re-place q[order] (run-on anchors from the passage outward, in place): each turned about
    the stretch's end ``pivot`` and moved across its heading by one of ``grid``'s (offset m,
    turn rad), the least change from the anchor before it whose pose and straight move from its
    neighbour toward the passage (q[i - step], placed already) ``check`` (the search's rigid-move
    check, planning.execution.check_step_m apart) finds free; failing that, the least change
    whose pose alone is free, else the clearest, so that the moves between them stay short and
    the search has them as straight edges, as the entry is driven."""
    reach = np.maximum(np.abs(grid).max(axis=0), _ORDER_STEP_M)
    before = np.zeros(2)
    for i in order:
        tried = _moved(q[i][None], grid[:, 0], grid[:, 1], np.asarray(pivot)[None])
        free = check.free(tried[:, :3])
        joined = np.zeros(len(tried), dtype=bool)
        if free.any():
            joined[free] = moves_free(
                check,
                np.tile(q[i - step, :3], (int(free.sum()), 1)),
                tried[free, :3],
                params.planning.execution.check_step_m,
            )
        change = (np.abs(grid - before) / reach).sum(axis=1)
        if joined.any():
            k = int(np.argmin(np.where(joined, change, np.inf)))
        elif free.any():
            k = int(np.argmin(np.where(free, change, np.inf)))
        else:
            clear = footprint_clearances(
                tried,
                check.tree,
                check.workspace,
                params,
                cap_m=params.planning.execution.clearance_cap_m,
            )
            k = int(np.argmax(clear))
        q[i], before = tried[k], grid[k]


def _retreat(goal, tree, workspace, params: Params) -> np.ndarray:
    """Poses of the goal slid back in its own shape, every planning.passage.anchor_step_m up to a
    robot length, along the direction it slides farthest without touching (the largest clearance
    on the way among equals); (0, 5) when it cannot slide. The search checks the margin."""
    plan = params.planning
    reach = params.robot.tip_to_tip_m
    steps = np.arange(plan.passage.anchor_step_m, reach + 1e-9, plan.passage.anchor_step_m)
    directions = np.radians(np.arange(0.0, 360.0, 360.0 / plan.passage.retreat_directions))
    slid = np.repeat(goal[None], len(directions) * len(steps), axis=0)
    d = np.repeat(np.column_stack([np.cos(directions), np.sin(directions)]), len(steps), axis=0)
    slid[:, :2] += d * np.tile(steps, len(directions))[:, None]
    clear = footprint_clearances(
        slid, tree, workspace, params, cap_m=plan.execution.clearance_cap_m
    ).reshape(len(directions), -1)
    free = np.cumprod(clear > 0.0, axis=1).sum(axis=1)
    if free.max() == 0:
        return np.zeros((0, 5))
    worst = np.array([clear[k, : max(free[k], 1)].min() for k in range(len(directions))])
    k = int(np.lexsort((-worst, -free))[0])
    return slid.reshape(len(directions), len(steps), 5)[k, : free[k]]


def held_shape(fitted, ends, params: Params) -> tuple[float, float]:
    """The shape the robot holds in a stretch fitted with ``fitted`` (kappa1, kappa2): the
    first of the ``ends``' configurations (the goal's, the start's) whose shape is within
    dkappa_min of it, else ``fitted``. The search's reshape targets (modegraph
    SearchProblem.reshape_targets) drop a shape within dkappa_min of the goal's or the
    start's, so the robot crosses such a stretch in that end's shape; the anchors are placed
    for it (a bay fitted at 15.3 1/m, its goal bent at 16.1 1/m: placed for 15.3, every anchor
    in the bay kept the rest margin in 16.1 but none the move margin, and the search had no
    move into the bay to ask)."""
    for q in ends:
        end = (float(q[3]), float(q[4]))
        if not needs_reshape(fitted, end, params):
            return end
    return (float(fitted[0]), float(fitted[1]))


def passage_proposals(
    graph: nx.Graph, space: FreeSpace, q_start, q_goal, params: Params
) -> PassageProposals | None:
    """Anchors and shapes from the free space where the guide sees no passage (module notes);
    None when the Voronoi graph has no route for the robot at all."""
    plan = params.planning
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    route = medial_route(graph, space, q_start[:2], q_goal[:2], params)
    if route is None:
        return None
    step = plan.passage.anchor_step_m
    points, along = _resample(route, step)
    clearance = space.clearance(points)
    narrow = _runs(clearance < clearance_threshold(params))
    tree = shapely.STRtree(list(space.obstacles)) if space.obstacles else None
    workspace = space.workspace
    half = params.robot.tip_to_tip_m / 2.0
    # Across the route and in heading, the anchors look for the clearest spot within a quarter
    # of the anchors' spacing and of a waypoint heading step.
    tolerance = step / 4.0
    offsets = np.linspace(-tolerance, tolerance, 5)
    turns = np.linspace(-plan.waypoint.step_rad / 4.0, plan.waypoint.step_rad / 4.0, 5)
    # Run-on anchors that keep less than the least margin: within planning.passage.entry_reach_m
    # across and planning.passage.entry_turn_rad in heading, at the same spacing.
    entry_grid = np.array(
        [
            (o, t)
            for o in np.arange(
                -plan.passage.entry_reach_m, plan.passage.entry_reach_m + 1e-9, tolerance / 2.0
            )
            for t in np.arange(
                -plan.passage.entry_turn_rad,
                plan.passage.entry_turn_rad + 1e-9,
                plan.waypoint.step_rad / 4.0,
            )
        ]
    )
    fits: dict = {}
    configurations, offsets_along, shapes = [], [], []
    for first, last in narrow:
        # The circle is fitted where the stretch is narrowest: its approaches from a room,
        # near a wall but not yet in the passage, are narrow too, but straight.
        # The route's two ends are the start's and the goal's body frames, off the medial axis.
        inner = np.arange(max(first, 1), min(last, len(points) - 2) + 1)
        if len(inner) < 3:
            continue  # too short to have a curvature
        inner = inner[clearance[inner] <= clearance[inner].min() + tolerance]
        first, last = int(inner[0]), int(inner[-1])
        if last - first < 2:
            continue
        centre, radius, _ = fit_circle(points[first : last + 1])
        if not radius < plan.passage.max_radius_m:
            continue  # straight: the straight robot's own moves cover it
        key = round(radius, 3)
        if key not in fits:
            try:
                fits[key] = arc_fit(key, params)
            except ValueError:
                fits[key] = None  # tighter than any bend of the chain
        fit = fits[key]
        if fit is None:
            continue
        # Along the stretch and on by half a robot length past both ends (the body's extent
        # there), at the route's spacing: angles about the fitted centre.
        ends = np.arctan2(
            points[[first, last], 1] - centre[1], points[[first, last], 0] - centre[0]
        )
        sweep = wrap_angle(ends[1] - ends[0])
        run_on = math.copysign(half / radius, sweep)
        count = max(2, int(math.ceil(abs(sweep + 2 * run_on) * radius / step)) + 1)
        angles = ends[0] - run_on + np.linspace(0.0, sweep + 2 * run_on, count)
        lo, hi = along[first] - half, along[last] + half
        shape = held_shape((fit.kappa_per_m, fit.kappa_per_m), (q_goal, q_start), params)
        q = np.array([fit.configuration(centre, a) for a in angles])
        q[:, 3:5] = shape
        q = _best_nearby(q, tree, workspace, params, offsets, turns)
        # Where the circle runs on into a room, its continuation may cross the room's wall
        # beside the mouth: those anchors look farther for a place (the body turned into the
        # room), else the search has no pose between the station and the passage.
        # The search's rigid-move check at its least margin (the plan of last resort's:
        # modegraph._Space.check): an anchor it finds blocked is no node to move to.
        check = ShapeCheck(
            shape,
            tree,
            workspace,
            params,
            (
                planning_margin_m(params, shape, True, min(plan.margin.envelope_fractions))
                + plan.execution.check_step_m / 2.0
            )
            / ShapeCheck.CORNER_FACTOR,
        )
        low = np.flatnonzero(~check.free(q[:, :3]))
        # The run-on anchors the circle's continuation puts in a room's wall, from the passage
        # outward at both ends, turned about the stretch's end they run on from: the body there
        # stays in the mouth, its part in the room swings clear of the wall.
        for order, step, pivot in (
            (low[low < count / 2][::-1], -1, points[first]),
            (low[low >= count / 2], 1, points[last]),
        ):
            _entry_chain(q, order, step, pivot, check, params, entry_grid)
        configurations.append(q)
        offsets_along.append(np.linspace(lo, hi, count))
        shapes.append(shape)
        # Stations before and after the stretch: the widest route point within reach, in the
        # heading of the stretch's end anchor (a slide from there into the passage) and at
        # planning.passage.station_headings more. They are ordered right next to the stretch's
        # anchors, the end anchor's heading nearest, so the search's moves between route neighbours
        # join them.
        for a, b, end, sign in (
            (lo - plan.passage.station_reach_m, lo, q[0], -1.0),
            (hi, hi + plan.passage.station_reach_m, q[-1], 1.0),
        ):
            near = np.flatnonzero((along >= a) & (along <= b))
            if not len(near):
                continue
            k = near[int(np.argmax(clearance[near]))]
            tangent = points[min(k + 1, len(points) - 1)] - points[max(k - 1, 0)]
            spread = (
                math.atan2(tangent[1], tangent[0])
                + np.arange(plan.passage.station_headings) * math.pi / plan.passage.station_headings
            )
            headings = np.r_[end[2], spread]
            configurations.append(
                np.array([[*points[k], wrap_angle(h), 0.0, 0.0] for h in headings])
            )
            rank = np.arange(1, len(headings) + 1) * _ORDER_STEP_M
            offsets_along.append((lo - rank) if sign < 0 else (hi + rank))
    # A goal in a narrow place (its body frame, the route's end, under tau) gets a retreat.
    in_pocket = bool(narrow) and narrow[-1][1] == len(points) - 1
    retreat = _retreat(q_goal, tree, workspace, params) if in_pocket else np.zeros((0, 5))
    if len(retreat):
        configurations.append(retreat[::-1])
        # Before the goal, in the order the robot meets them coming in.
        offsets_along.append(along[-1] - np.linalg.norm(retreat[::-1, :2] - q_goal[:2], axis=1))
    if not configurations:
        return PassageProposals(route, np.zeros((0, 5)), np.zeros(0), [], len(narrow))
    q, s = np.vstack(configurations), np.concatenate(offsets_along)
    order = np.argsort(s, kind="stable")
    return PassageProposals(route, q[order], s[order], shapes, len(narrow))


def route_offsets(route: np.ndarray, points) -> np.ndarray:
    """Arc length along route of each point's projection on it (m)."""
    line = shapely.LineString(route)
    return np.array([line.project(shapely.Point(p)) for p in np.atleast_2d(points)])
