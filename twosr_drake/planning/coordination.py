"""Stage 4 of VMMP: path coordination under the robot's fixed lengths (paper section 4.0.3, eq. 17).

The rear control point drives: it is sampled every ``planning.route.rear_sample_spacing_m`` along
its route, and the middle and front points ride ahead of it on the same route at the geodesic
distances the body spans (eq. 17): the arc length from the middle point to either end point along
the robot's centerline, L + connector + a (0.151 m), measured on the geometry of the straight
robot. A robot whose centerline lies on the route has its control points exactly there; the
public code's 0.34 m exceeds the 0.302 m the robot spans. Riding on one route also keeps the
chord between two points at most their geodesic distance, so no sample asks for more than the
straight robot reaches.

Route: the start (middle point of the start pose), a straight leg to the entry vertex, the rear
point's Dijkstra guidance path P_r* to its projection (eq. 15-16), then the additions below.

Addition, goal-body ending: the route ends along the goal configuration's own centreline, from
its rear control point through both segment arcs to its front control point, parameterized by
true arc length. The ride stops when the rear point reaches the goal's rear control point, and
there the geodesic placement puts all three points exactly on the goal's control points. This
replaces the straight docking of the three points from wherever the ride ended (which pulled
the front point back to within centimetres of the middle one when the ride had run down
another branch) and, with it, the extension of the route past the rear projection by the
branch rules of section 4.0.3: the points never ride past their guidance paths onto the graph.

Addition, approach leg: the goal's rear LU and connector are rigid, so the robot can only enter
the goal pose moving along their axis. When the straight line back from the goal's rear control
point along that axis keeps the clearance (at least min(tau, what the direct leg had)), the
route runs along it for ``planning.route.corner_radius_m`` (or half, a quarter of that) before
turning onto the body; the turn onto the approach then lies inside the part of the route smoothing
may round.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from twosr_drake.geometry import SIGMA, control_points, segment_end, segment_point, tangent
from twosr_drake.params import Params
from twosr_drake.planning.errors import PlanningError
from twosr_drake.planning.paths import ControlPointPaths
from twosr_drake.planning.traversable import clearance_threshold
from twosr_drake.planning.voronoi import FreeSpace


@dc.dataclass
class CoordinatedPaths:
    """Output of stage 4: three sample sequences of equal length, sample k belonging together.

    Fields:
        front, middle, rear: (n, 2) control-point positions (m).
        route: the polyline (m, 2) the points ride on: start, entry leg, rear guidance path,
            approach leg, goal body.
        route_s: (m,) arc length of each route point (m); along the goal body it is the true
            arc length of the centreline, not the chord sum of its discretization.
        body_start: index in ``route`` of the goal's rear control point, where the goal body
            begins (the route before it is what smoothing may change).
        approach_start: index in ``route`` where the approach leg begins (body_start when
            there is none); the two smoothing phases stop there, so they cannot straighten
            the approach away, and only corner rounding treats the rest up to body_start.
        rear_end_m: arc length on the route where the rear point stops riding (m), the
            goal's rear control point.
        spacing_m: (middle, front) geodesic distance ahead of the rear point (m).
    """

    front: np.ndarray
    middle: np.ndarray
    rear: np.ndarray
    route: np.ndarray
    route_s: np.ndarray
    body_start: int
    approach_start: int
    rear_end_m: float
    spacing_m: tuple[float, float]


def body_spacing(params: Params) -> tuple[float, float]:
    """Geodesic distances (m) from the rear point to the middle and to the front point.

    Measured on the straight robot, where the centerline is the route itself, so the values
    hold for any robot lying along its route.
    """
    pts = control_points(np.zeros(5), params.robot)
    half = float(np.linalg.norm(pts[1] - pts[0]))
    return half, half + float(np.linalg.norm(pts[2] - pts[1]))


def cumulative(points: np.ndarray) -> np.ndarray:
    """Chord-sum arc length (m) of each point of a polyline, starting at 0."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def point_at(points: np.ndarray, s: np.ndarray, where) -> np.ndarray:
    """Points (n, 2) at arc lengths ``where`` of a polyline with arc lengths s (clipped)."""
    where = np.clip(where, 0.0, s[-1])
    return np.column_stack([np.interp(where, s, points[:, 0]), np.interp(where, s, points[:, 1])])


def goal_body(q_goal, front: str, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """The goal's centreline from its rear to its front control point, and its arc lengths.

    Returns (points (m, 2), s (m,)): rear control point, rear segment end, the rear segment
    arc to the middle point, the front segment arc, front segment end, front control point;
    s is the true arc length along the centreline from the rear control point (m), so the
    middle point sits at s = L + connector + a and the front one at twice that.
    """
    q = np.asarray(q_goal, dtype=float)
    robot = params.robot
    length, reach = robot.segment_length_m, robot.connector_length_m + robot.lu_side_m
    rear_seg, front_seg = (2, 1) if front == "head" else (1, 2)
    count = max(2, int(np.ceil(length / params.planning.voronoi.curve_step_m)) + 1)
    ell = np.linspace(0.0, length, count)
    tips = []
    for seg in (rear_seg, front_seg):
        end, heading = segment_end(q, seg, robot)
        tips.append(end + SIGMA[seg - 1] * reach * tangent(heading))
    points = np.vstack(
        [
            tips[0],
            segment_point(q, rear_seg, ell[::-1], robot),
            segment_point(q, front_seg, ell[1:], robot),
            tips[1],
        ]
    )
    # Rear tip at 0, rear segment end at reach, middle at reach + L, then the front half.
    s = np.concatenate([[0.0], reach + ell, reach + length + ell[1:], [2 * (length + reach)]])
    return points, s


def place_on_route(
    route: np.ndarray, route_s: np.ndarray, rear_end_m: float, params: Params
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rear samples every ``planning.route.rear_sample_spacing_m`` up to rear_end_m, middle and
    front ahead.

    Returns (front, middle, rear), each (n, 2): eq. 17 on the route, the middle and front
    points at the geodesic distances of body_spacing ahead of the rear point.
    """
    d_mid, d_front = body_spacing(params)
    n = max(1, int(np.ceil(rear_end_m / params.planning.route.rear_sample_spacing_m)))
    s_rear = np.linspace(0.0, rear_end_m, n + 1)
    return (
        point_at(route, route_s, s_rear + d_front),
        point_at(route, route_s, s_rear + d_mid),
        point_at(route, route_s, s_rear),
    )


def _dedupe(points: np.ndarray) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 0])
    return points[keep]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), np.finfo(float).tiny)


def _turn(a: np.ndarray, b: np.ndarray) -> float:
    """Unsigned angle (rad) between directions a and b."""
    return float(np.arccos(np.clip(_unit(a) @ _unit(b), -1.0, 1.0)))


def leave_graph(
    on_graph: np.ndarray,
    body: np.ndarray,
    space: FreeSpace,
    params: Params,
    start_point: np.ndarray | None = None,
) -> tuple[int, np.ndarray]:
    """Where the route leaves the guidance path for the goal body (module notes).

    Candidates: every guidance point P on the last ``planning.route.leave_search_robot_lengths``
    robot lengths (tip to tip) of the guidance path
    (about one per ``planning.route.rear_sample_spacing_m``, the last point always), each with an
    approach point A on the goal's rear axis at 0, 1/2, 1 or 2 ``planning.route.corner_radius_m``
    behind the rear control point. A candidate is valid when both legs P -> A -> tip keep the
    clearance min(tau, clearance of the tip). Addition, direct leg: with ``start_point``, the start
    itself is a candidate too (index -1, no turn before it), so in open space the route runs
    straight from the start to the approach instead of riding the Voronoi graph past the goal and
    back (random 10-box arenas: the graph's last edges passed the goal, and the turn back onto it
    was a hairpin). It wins only when it leaves a smaller turn that cannot be rounded than
    every graph candidate: where the graph route is roundable the paper's route stays
    (heart_3 keeps its bent passage, which a straight leg with clearance tau would skip).
    Smoothing can round the turns at P and at A when an arc
    of radius 1/kappa_max fits their sides, never the turn onto the body at the tip, so the
    winner has the smallest turn that cannot be rounded, then the smallest turn, then the
    shortest route.

    Returns (index of P in on_graph (-1: the start), the points (0..1, 2) to insert before the goal body).
    """
    tip, axis = body[0], _unit(body[0] - body[1])
    plan, robot = params.planning, params.robot
    need = min(clearance_threshold(params), float(space.clearance(tip[None])[0]))
    s = cumulative(on_graph)
    radius, r_min = plan.route.corner_radius_m, 1.0 / robot.curvature_limit_per_m
    near = np.flatnonzero(s >= s[-1] - plan.route.leave_search_robot_lengths * robot.tip_to_tip_m)
    picks = {len(on_graph) - 1}
    last_s = -np.inf
    for i in map(int, near):
        if s[i] - last_s >= plan.route.rear_sample_spacing_m:
            picks.add(int(i))
            last_s = s[i]
    best, best_key = (len(on_graph) - 1, np.zeros((0, 2))), None
    candidates: list[tuple[int, np.ndarray, np.ndarray, float]] = [
        (i, point_at(on_graph, s, [s[i] - radius])[0], on_graph[i], s[i]) for i in sorted(picks)
    ]
    if start_point is not None:
        start_point = np.asarray(start_point, dtype=float)
        candidates.insert(0, (-1, start_point, start_point, 0.0))
    for i, back, here, s_here in candidates:
        for reach in (0.0, radius / 2, radius, 2 * radius):
            approach = [tip + reach * axis] if reach > 0 else []
            ahead = _dedupe(np.array([here, *approach, tip]))
            if not all(space.segment_clear(p, q, need) for p, q in zip(ahead[:-1], ahead[1:])):
                continue
            legs = _dedupe(np.vstack([back[None], ahead]))
            sides = np.linalg.norm(np.diff(legs, axis=0), axis=1)
            dirs = list(np.diff(legs, axis=0)) + [-axis]
            turns = [_turn(a, b) for a, b in zip(dirs[:-1], dirs[1:])]
            # Turn k sits between sides k and k + 1; the last one (onto the body) has no arc.
            # An arc may use half of a side it shares with another corner and all of the
            # last side, which ends at the tip (the room rule of smoothing.round_corners).
            room = [0.5 * side for side in sides[:-1]] + [sides[-1]]
            stuck = [
                t
                for k, t in enumerate(turns)
                if k == len(turns) - 1 or r_min * np.tan(t / 2.0) > min(room[k], room[k + 1])
            ]
            length = s_here + float(np.linalg.norm(np.diff(ahead, axis=0), axis=1).sum())
            key = (
                round(max(stuck, default=0.0), 2),
                i < 0,
                round(max(turns, default=0.0), 2),
                length,
            )
            if best_key is None or key < best_key:
                best_key = key
                best = (int(i), np.array(approach).reshape(-1, 2))
    return best


def coordinate_paths(
    paths: ControlPointPaths, space: FreeSpace, q_goal, params: Params
) -> CoordinatedPaths:
    """Stage 4: the route (module notes) and the rear-driven samples on it (eq. 17)."""
    d_mid, d_front = body_spacing(params)
    on_graph = paths.polyline(paths.guidance[paths.rear])
    body, body_s = goal_body(q_goal, paths.front, params)
    cut, approach = leave_graph(on_graph, body, space, params, start_point=paths.start_point)
    lead = _dedupe(np.vstack([paths.start_point, on_graph[: cut + 1], approach, body[:1]]))
    route = np.vstack([lead, body[1:]])
    lead_s = cumulative(lead)
    route_s = np.concatenate([lead_s, lead_s[-1] + body_s[1:]])
    rear_end = float(lead_s[-1])
    if rear_end <= 0:
        raise PlanningError("coordination", "the route from the start to the target is empty")
    front, middle, rear = place_on_route(route, route_s, rear_end, params)
    return CoordinatedPaths(
        front=front,
        middle=middle,
        rear=rear,
        route=route,
        route_s=route_s,
        body_start=len(lead) - 1,
        approach_start=len(lead) - 1 - len(approach),
        rear_end_m=rear_end,
        spacing_m=(d_mid, d_front),
    )
