"""Stage 4 of VMMP: path coordination under the robot's fixed lengths (paper section 4.0.3, eq. 17).

The rear control point drives: it is sampled every ``rear_sample_spacing_m`` along its route
(start -> entry -> Dijkstra path -> its projection). The middle and front points ride ahead of
it on the same route, at the geodesic distances the body spans: the arc length from the middle
point to either end point along the robot's centerline, L + connector + a (0.151 m), measured
on the geometry of the straight robot. A robot whose centerline lies on the route has its
control points exactly there; the public code's 0.34 m exceeds the 0.302 m the robot spans.

Past the rear projection the route is extended by the branch rules of section 4.0.3: at each
vertex the next edge is one of the guidance paths P_m*, P_f* when one leaves it, otherwise the
edge to the neighbour of highest degree in G^; an edge is never walked twice. When the rear
reaches its projection, or earlier when the middle or front point would ride past its own
projection on the route, the three points dock onto the targets Xi' along straight steps of at
most the rear spacing, so the last sample is the target configuration's own control points.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from twosr_drake.geometry import control_points
from twosr_drake.params import Params
from twosr_drake.planning.errors import PlanningError
from twosr_drake.planning.paths import CONTROL_POINT_NAMES, ControlPointPaths
from twosr_drake.planning.voronoi import edge_points


@dc.dataclass
class CoordinatedPaths:
    """Output of stage 4: three sample sequences of equal length, sample k belonging together.

    Fields:
        front, middle, rear: (n, 2) control-point positions (m).
        route: the polyline (m, 2) the points ride on (start, rear guidance path, extension).
        rear_end_m: arc length on the route where the rear point stops riding (m).
        spacing_m: (middle, front) geodesic distance ahead of the rear point (m).
        docking_start: index of the first docking sample (the rest ride on the route).
    """

    front: np.ndarray
    middle: np.ndarray
    rear: np.ndarray
    route: np.ndarray
    rear_end_m: float
    spacing_m: tuple[float, float]
    docking_start: int


def body_spacing(params: Params) -> tuple[float, float]:
    """Geodesic distances (m) from the rear point to the middle and to the front point.

    Measured on the straight robot, where the centerline is the route itself, so the values
    hold for any robot lying along its route.
    """
    pts = control_points(np.zeros(5), params.robot)
    half = float(np.linalg.norm(pts[1] - pts[0]))
    return half, half + float(np.linalg.norm(pts[2] - pts[1]))


def _cumulative(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _at(points: np.ndarray, s: np.ndarray, where) -> np.ndarray:
    where = np.clip(where, 0.0, s[-1])
    return np.column_stack([np.interp(where, s, points[:, 0]), np.interp(where, s, points[:, 1])])


def extend_by_branch_rules(paths: ControlPointPaths, nodes: list, length_m: float) -> list:
    """Nodes continuing a route past its last node for at least length_m (section 4.0.3).

    Guidance edges of the middle and front paths come first, then the edge to the neighbour of
    highest degree in G^. Stops early at a dead end.
    """
    graph = paths.graph
    used = {frozenset(e) for e in zip(nodes[:-1], nodes[1:])}
    guide = set()
    for name in ("middle", paths.front):
        g = paths.guidance[name]
        guide |= {frozenset(e) for e in zip(g[:-1], g[1:])}
    extension, current, walked = [], nodes[-1], 0.0
    while walked < length_m:
        options = [n for n in graph.neighbors(current) if frozenset((current, n)) not in used]
        if not options:
            break
        preferred = [n for n in options if frozenset((current, n)) in guide]
        pick = max(preferred or options,
                   key=lambda n: (graph.degree(n), graph.edges[current, n]["length"]))
        used.add(frozenset((current, pick)))
        walked += graph.edges[current, pick]["length"]
        extension.append(pick)
        current = pick
    return extension


def coordinate_paths(paths: ControlPointPaths, params: Params) -> CoordinatedPaths:
    """Stage 4: rear-driven samples of the three control points (eq. 17) plus docking."""
    d_mid, d_front = body_spacing(params)
    spacing = params.planning.rear_sample_spacing_m
    rear_nodes = paths.guidance[paths.rear]
    nodes = rear_nodes + extend_by_branch_rules(paths, rear_nodes, d_front)
    on_graph = paths.polyline(nodes)
    route = np.vstack([paths.start_point, on_graph])
    keep = np.concatenate([[True], np.linalg.norm(np.diff(route, axis=0), axis=1) > 0])
    route = route[keep]
    s = _cumulative(route)
    leg = float(np.linalg.norm(on_graph[0] - paths.start_point))
    if s[-1] <= 0:
        raise PlanningError("coordination", "the route from the start to the target is empty")
    # Arc length of every route node; the rear stops at its projection, or earlier when the
    # middle or front point would otherwise ride past its own projection on the route.
    along = leg + np.concatenate([[0.0], np.cumsum(
        [paths.graph.edges[a, b]["length"] for a, b in zip(nodes[:-1], nodes[1:])])])
    rear_end = leg + paths.distances_m[paths.rear]
    for name, ahead in (("middle", d_mid), (paths.front, d_front)):
        node = ("target", name)
        if node in nodes[len(rear_nodes) - 1:]:
            rear_end = min(rear_end, max(0.0, along[nodes.index(node)] - ahead))
    n = max(1, int(np.ceil(rear_end / spacing)))
    s_rear = np.linspace(0.0, rear_end, n + 1)
    rear = _at(route, s, s_rear)
    middle = _at(route, s, s_rear + d_mid)
    front = _at(route, s, s_rear + d_front)
    index = {name: i for i, name in enumerate(CONTROL_POINT_NAMES)}
    goal = paths.targets[[index[paths.front], index["middle"], index[paths.rear]]]
    last = np.array([front[-1], middle[-1], rear[-1]])
    steps = int(np.ceil(np.max(np.linalg.norm(goal - last, axis=1)) / spacing))
    t = np.linspace(0.0, 1.0, steps + 1)[1:, None, None]
    dock = last[None] + t * (goal - last)[None]
    return CoordinatedPaths(
        front=np.vstack([front, dock[:, 0]]), middle=np.vstack([middle, dock[:, 1]]),
        rear=np.vstack([rear, dock[:, 2]]), route=route, rear_end_m=rear_end,
        spacing_m=(d_mid, d_front), docking_start=len(rear))
