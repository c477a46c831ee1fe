"""Stage 3 of VMMP: control-point paths on the traversable graph (paper section 4.0.2, eq. 12-16).

From the target configuration q' the three target control points Xi' are found (eq. 12), each
is mapped to its nearest traversable edge (eq. 13) and projected on it (eq. 16). The projections
become nodes of a working copy of G^ (the edge is split there), so one Dijkstra run on edge
length (eq. 15) gives the path to each projection through whichever end of its edge is shorter.

Entry vertex (eq. 14). The paper takes the open-ended vertex of G^ nearest to the start. With
the workspace boundary in the diagram, the open ends are the dead ends where clearance falls
under tau (room corners, pockets), not the way in, so the entry here is chosen among all
vertices of G^: the one the start reaches by a straight leg with clearance >= tau that
minimizes (leg length + graph distance to the middle target), among those where the route
leaves the vertex within ``planning.route.entry_max_turn_deg`` of the leg's direction (the body
cannot follow a hairpin). It is found from the start pose alone; there is no hard-coded entry
direction. When no tau-clear leg reaches the target's passages (a start in a pocket whose gaps are
narrower than tau), legs that only stay out of the inflated obstacles are tried the same way.

Front LU (section 4.0.2): the head leads when the region at the head end (-x_B) of the target
pose is the more accessible one, the tail when the region at +x_B is. Accessibility is the
free area (outside the inflated obstacles, inside the walls) within half a robot length of
each end. When the two differ by less than ``planning.route.front_tie_ratio`` either LU may lead;
the end the route reaches last then leads. The rear drives the body along one route (section 4.0.3),
so the leading end must also be the one the route reaches last: when the more accessible end lies
before the other one on the route (by more than ``planning.route.front_tie_ratio`` of a robot
length), leading with it would need the body to turn round inside the passage, and the other end
leads.
"""

from __future__ import annotations

import dataclasses as dc

import networkx as nx
import numpy as np
import shapely
from shapely.geometry import LineString, Point, box
from shapely.ops import unary_union

from twosr_drake.geometry import control_points
from twosr_drake.params import Params
from twosr_drake.planning.errors import PlanningError
from twosr_drake.planning.traversable import clearance_threshold
from twosr_drake.planning.voronoi import FreeSpace, edge_points

CONTROL_POINT_NAMES = ("head", "middle", "tail")
"""Order of geometry.control_points: [head end, middle, tail end]."""


@dc.dataclass(frozen=True)
class EdgeProjection:
    """Projection of a point on its nearest traversable edge (eq. 13, 16).

    Fields:
        edge: (u, v) nodes of the edge in G^.
        offset_m: arc length of the projection from u along the edge (m).
        point: the projection xi-bar (2,), m.
        distance_m: |xi - xi-bar| (m).
    """

    edge: tuple
    offset_m: float
    point: np.ndarray
    distance_m: float


@dc.dataclass
class ControlPointPaths:
    """Output of stage 3.

    Fields:
        graph: working copy of G^ with the projection nodes ("target", name) inserted.
        targets: Xi' (3, 2), the target control points [head, middle, tail] of q' (eq. 12).
        projections: name -> EdgeProjection (eq. 13, 16).
        start_point: where the route starts, the middle point of the start pose (2,).
        entry: the entry vertex v0 (eq. 14).
        guidance: name -> node list of the Dijkstra path from v0 to that projection (eq. 15).
        distances_m: name -> graph distance from v0 to that projection (m).
        front: "head" or "tail", the leading LU.
        front_reason: why that LU leads.
        accessibility_m2: name ("head", "tail") -> free area around that target end (m^2).
    """

    graph: nx.Graph
    targets: np.ndarray
    projections: dict
    start_point: np.ndarray
    entry: object
    guidance: dict
    distances_m: dict
    front: str
    front_reason: str
    accessibility_m2: dict

    @property
    def rear(self) -> str:
        return "tail" if self.front == "head" else "head"

    def polyline(self, nodes) -> np.ndarray:
        """Concatenated edge points (n, 2) along a node list of the working graph."""
        if len(nodes) < 2:
            return np.array([self.graph.nodes[nodes[0]]["pos"]])
        parts = [edge_points(self.graph, a, b) for a, b in zip(nodes[:-1], nodes[1:])]
        return np.vstack([parts[0]] + [p[1:] for p in parts[1:]])


def _cumulative(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def nearest_edges(graph: nx.Graph, points: np.ndarray) -> list[EdgeProjection]:
    """Nearest edge of the graph to each point and the projection on it (eq. 13, 16)."""
    keys = list(graph.edges())
    lines = [LineString(graph.edges[k]["points"]) for k in keys]
    tree = shapely.STRtree(lines)
    result = []
    for p in np.atleast_2d(points):
        index = int(tree.query_nearest(Point(p))[0])
        u, v = keys[index]
        line = lines[index]
        along = line.project(Point(p))
        proj = np.asarray(line.interpolate(along).coords[0])
        if graph.edges[u, v]["start"] != u:
            u, v = v, u
        result.append(
            EdgeProjection(
                edge=(u, v),
                offset_m=float(along),
                point=proj,
                distance_m=float(np.linalg.norm(proj - p)),
            )
        )
    return result


def _split_polyline(points: np.ndarray, offsets: list[float]) -> list[np.ndarray]:
    """Cut a polyline at increasing arc-length offsets; consecutive pieces share their ends."""
    s = _cumulative(points)
    pieces, lo = [], 0.0
    for cut in list(offsets) + [s[-1]]:
        inner = (s > lo) & (s < cut)
        a = np.array([np.interp(lo, s, points[:, 0]), np.interp(lo, s, points[:, 1])])
        b = np.array([np.interp(cut, s, points[:, 0]), np.interp(cut, s, points[:, 1])])
        pieces.append(np.vstack([a, points[inner], b]))
        lo = cut
    return pieces


def insert_projections(graph: nx.Graph, projections: dict, space: FreeSpace) -> nx.Graph:
    """Copy of the graph with each projection as node ("target", name) splitting its edge."""
    work = nx.Graph(graph)
    by_edge: dict = {}
    for name, proj in projections.items():
        by_edge.setdefault(proj.edge, []).append((proj.offset_m, name))
    for (u, v), items in by_edge.items():
        items.sort()
        pieces = _split_polyline(edge_points(graph, u, v), [o for o, _ in items])
        chain = [u] + [("target", name) for _, name in items] + [v]
        work.remove_edge(u, v)
        for (_, name), point in zip(items, [p[-1] for p in pieces[:-1]]):
            work.add_node(
                ("target", name), pos=point, clearance=float(space.clearance(point[None])[0])
            )
        for a, b, pts in zip(chain[:-1], chain[1:], pieces):
            clear = space.clearance(pts)
            # An offset at an edge end yields a zero-length piece: the nodes coincide.
            work.add_edge(
                a,
                b,
                start=a,
                points=pts,
                clearances=clear,
                length=float(_cumulative(pts)[-1]),
                clearance=float(clear.min()),
            )
    return work


def accessibility(space: FreeSpace, point: np.ndarray, radius_m: float) -> float:
    """Free area (m^2) within radius_m of a point: outside the inflated obstacles, in the walls."""
    disk = Point(point).buffer(radius_m)
    region = disk.intersection(box(*space.workspace).buffer(-space.inflation_m))
    near = [o for o in space.obstacles if o.distance(Point(point)) < radius_m + space.inflation_m]
    if near:
        region = region.difference(unary_union(near).buffer(space.inflation_m))
    return float(region.area)


def _leaving_direction(graph: nx.Graph, node, next_node, reach_m: float) -> np.ndarray:
    """Unit direction from node to the point reach_m along the edge to next_node."""
    pts = edge_points(graph, node, next_node)
    s = _cumulative(pts)
    ahead = np.array(
        [np.interp(min(reach_m, s[-1]), s, pts[:, 0]), np.interp(min(reach_m, s[-1]), s, pts[:, 1])]
    )
    d = ahead - pts[0]
    return d / max(float(np.linalg.norm(d)), np.finfo(float).tiny)


def choose_entry(
    graph: nx.Graph, space: FreeSpace, start_point: np.ndarray, goal_node, params: Params
):
    """Entry vertex v0 (eq. 14, see the module notes), or None when none is reachable.

    Candidates are the vertices connected to goal_node, in increasing (straight leg + graph
    distance to goal_node). The first whose leg keeps clearance >= tau and whose route leaves
    it within ``planning.route.entry_max_turn_deg`` of the leg's direction is taken; failing that,
    the first with a clear leg; failing that, the same with legs that only stay out of the inflated
    obstacles (clearance >= 0).
    """
    tau = clearance_threshold(params)
    step = params.planning.voronoi.curve_step_m
    reach = params.robot.tip_to_tip_m / 2.0
    max_turn = np.radians(params.planning.route.entry_max_turn_deg)
    pred, dist = nx.dijkstra_predecessor_and_distance(graph, goal_node, weight="length")
    nodes = [n for n in dist if not (isinstance(n, tuple) and n[0] == "target")]
    if not nodes:
        return None
    pos = np.array([graph.nodes[n]["pos"] for n in nodes])
    leg = np.linalg.norm(pos - start_point, axis=1)
    order = np.argsort(leg + np.array([dist[n] for n in nodes]))
    # Addition: a start in a pocket whose gaps are narrower than tau (dense arenas: boxes
    # 10 mm apart) reaches no vertex by a tau-clear leg; then a leg that only stays out of
    # the inflated obstacles is taken, and the execution search plans that first move.
    for need in (tau, 0.0):
        clear = np.zeros(len(nodes), dtype=bool)
        checked, fallback = 0, None
        for rank, i in enumerate(order):
            if rank == checked:  # the legs are checked in batches, in the order they are tried
                batch = order[checked : checked + max(64, checked)]
                clear[batch] = space.segments_clear(start_point, pos[batch], need)
                checked += len(batch)
            node = nodes[i]
            if not clear[i]:
                continue
            fallback = node if fallback is None else fallback
            if leg[i] <= step:
                return node
            leaving = _leaving_direction(graph, node, pred[node][0], reach)
            arriving = (pos[i] - start_point) / leg[i]
            if np.arccos(np.clip(arriving @ leaving, -1.0, 1.0)) <= max_turn:
                return node
        if fallback is not None:
            return fallback
    return None


def _projection_candidates(graph: nx.Graph, targets: np.ndarray, space: FreeSpace):
    """Projections of the three targets (eq. 13, 16) to try, each all on one component of G^.

    First eq. 13 as it stands, when the three nearest edges share a connected component;
    then, per component, the nearest edges within it, in increasing sum of the distances,
    where every target sees its projection (the straight segment between them stays out of
    the inflated obstacles, so no wall lies between a target and its passage). A goal beside an object often has its end points nearest to passages on
    different sides of it, which no route joins (generated real-kind fields: 12 of 80 tuning
    cases).
    """
    components = list(nx.connected_components(graph))
    component = {node: i for i, nodes in enumerate(components) for node in nodes}
    first = nearest_edges(graph, targets)
    if len({component[p.edge[0]] for p in first}) == 1:
        yield first
    others = []
    for index, nodes in enumerate(components):
        found = nearest_edges(graph.subgraph(nodes), targets)
        if [p.edge for p in found] != [p.edge for p in first] and all(
            space.segment_clear(t, p.point, 0.0) for t, p in zip(targets, found)
        ):
            others.append((sum(p.distance_m for p in found), index, found))
    for _, _, found in sorted(others, key=lambda item: item[:2]):
        yield found


def plan_control_point_paths(
    traversable: nx.Graph, space: FreeSpace, q_start, q_target, params: Params
) -> ControlPointPaths:
    """Stage 3: targets, projections, entry, Dijkstra guidance paths and the front LU.

    Raises PlanningError("paths", ...) when G^ is empty, no vertex is reachable from the start
    by a clear straight leg, or the target's edges are not connected to the entry.
    """
    if traversable.number_of_edges() == 0:
        raise PlanningError("paths", "the traversable graph is empty")
    tau = clearance_threshold(params)
    targets = control_points(np.asarray(q_target, dtype=float), params.robot)
    start_point = np.asarray(q_start, dtype=float)[:2]
    entry = None
    for found in _projection_candidates(traversable, targets, space):
        projections = dict(zip(CONTROL_POINT_NAMES, found))
        work = insert_projections(traversable, projections, space)
        entry = choose_entry(work, space, start_point, ("target", "middle"), params)
        if entry is not None:
            break
    if entry is None:
        raise PlanningError(
            "paths",
            "the target is not reachable",
            details=[
                "no traversable vertex connected to the target is reachable from the start by a "
                f"straight leg out of the inflated obstacles (tau = {tau:.3f} m)"
            ],
        )
    lengths, routes = nx.single_source_dijkstra(work, entry, weight="length")
    guidance, distances = {}, {}
    for name in CONTROL_POINT_NAMES:
        node = ("target", name)
        if node not in routes:
            raise PlanningError("paths", f"the {name} target point is not reachable from the entry")
        guidance[name], distances[name] = routes[node], float(lengths[node])
    half_length = params.robot.tip_to_tip_m / 2.0
    access = {
        name: accessibility(space, targets[i], half_length)
        for i, name in ((0, "head"), (2, "tail"))
    }
    front, reason = choose_front(access, distances, params)
    return ControlPointPaths(
        graph=work,
        targets=targets,
        projections=projections,
        start_point=start_point,
        entry=entry,
        guidance=guidance,
        distances_m=distances,
        front=front,
        front_reason=reason,
        accessibility_m2=access,
    )


def choose_front(access: dict, distances: dict, params: Params) -> tuple[str, str]:
    """The leading LU and why (see the module notes).

    access: "head"/"tail" -> free area around that target end (m^2); distances: name -> graph
    distance from the entry to that end's projection (m).
    """
    ratio = params.planning.route.front_tie_ratio
    last = "head" if distances["head"] >= distances["tail"] else "tail"
    bigger = max(access.values())
    if not (bigger > 0 and abs(access["head"] - access["tail"]) > ratio * bigger):
        return last, "accessibility tie: the end the route reaches last leads"
    accessible = max(access, key=lambda end: access[end])
    other = "tail" if accessible == "head" else "head"
    if distances[accessible] + ratio * params.robot.tip_to_tip_m >= distances[other]:
        return accessible, "the more accessible end leads"
    return last, (
        f"the more accessible end ({accessible}) is reached first; leading with it "
        "would turn the body round in the passage, so the end reached last leads"
    )
