"""Stage 1 of VMMP: the generalized Voronoi diagram of the workspace (paper section 4.0.1, eq. 11).

The diagram is built by ``pyvoronoi`` (Boost.Polygon's exact segment Voronoi) from the *edges*
of the obstacles and of the workspace boundary, so its edges follow the medial axis along long
obstacle sides, not only between vertices.

Inflation: the diagram is computed on the un-inflated boundaries and every clearance is
reported relative to the obstacles grown by ``obstacle_inflation_m``. A round inflation by r
lowers every distance in free space by exactly r, so the medial axis of the inflated set is the
part of this diagram with positive clearance; no buffered (arc-approximated) boundary enters
the construction.

Clearance of a point on a Voronoi edge is its distance to the edge's generating site (a
boundary point or segment): by definition of the diagram no other site is closer. It is
evaluated exactly along the whole edge, including the interior minimum a point site causes
(the foot of the perpendicular on a straight edge, the apex of a parabolic edge), because the
minimum of the two end clearances overestimates it there.
"""

from __future__ import annotations

import dataclasses as dc

import networkx as nx
import numpy as np
import pyvoronoi
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon, box
from shapely.ops import unary_union

from twosr_drake.params import PlanningParams


@dc.dataclass(frozen=True)
class FreeSpace:
    """The workspace minus the obstacles, with fast clearance queries.

    Fields:
        workspace: (x_min, y_min, x_max, y_max) of the floor (m).
        obstacles: the un-inflated obstacles (manipulandum included), shapely polygons.
        inflation_m: obstacle growth applied by every clearance query (m).
        free: workspace minus the un-inflated obstacles (shapely).
    """

    workspace: tuple[float, float, float, float]
    obstacles: tuple[Polygon, ...]
    inflation_m: float
    free: Polygon | MultiPolygon
    _tree: shapely.STRtree

    def clearance(self, points) -> np.ndarray:
        """Signed distance (m) of points (n, 2) to the inflated obstacles and walls.

        Positive in free space; zero or negative inside an obstacle, its inflation or past a
        wall. Obstacles are queried through an STR tree, so the cost grows with log(m).
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        x_min, y_min, x_max, y_max = self.workspace
        walls = np.minimum.reduce([pts[:, 0] - x_min, x_max - pts[:, 0],
                                   pts[:, 1] - y_min, y_max - pts[:, 1]])
        if not self.obstacles:
            return walls - self.inflation_m
        geoms = shapely.points(pts)
        _, dist = self._tree.query_nearest(geoms, return_distance=True, all_matches=False)
        inside = np.zeros(len(pts), dtype=bool)
        hits = self._tree.query(geoms, predicate="within")
        inside[hits[0]] = True
        # A point inside an obstacle is at distance 0 from it: report it as penetrating.
        dist = np.where(inside, -self.inflation_m, dist)
        return np.minimum(walls, dist) - self.inflation_m


    def segment_clear(self, a, b, clearance_m: float) -> bool:
        """True when the whole straight segment a -> b keeps clearance >= clearance_m (m).

        Exact: the STR tree is asked for obstacles within clearance + inflation of the
        segment; the walls bound a convex room, so checking both ends suffices for them.
        """
        ends = np.array([a, b], dtype=float)
        x_min, y_min, x_max, y_max = self.workspace
        reach = clearance_m + self.inflation_m
        if (np.any(ends[:, 0] - x_min < reach) or np.any(x_max - ends[:, 0] < reach)
                or np.any(ends[:, 1] - y_min < reach) or np.any(y_max - ends[:, 1] < reach)):
            return False
        if not self.obstacles:
            return True
        line = LineString(ends) if np.any(ends[0] != ends[1]) else shapely.points(ends[0])
        return len(self._tree.query(line, predicate="dwithin", distance=reach)) == 0


def free_space(workspace_bounds, obstacles, params: PlanningParams) -> FreeSpace:
    """Free space of a workspace box (x_min, y_min, x_max, y_max) among shapely obstacles."""
    obstacles = tuple(p for p in obstacles if p is not None and not p.is_empty)
    ws = box(*workspace_bounds)
    free = ws.difference(unary_union(obstacles)) if obstacles else ws
    return FreeSpace(workspace=tuple(float(v) for v in workspace_bounds), obstacles=obstacles,
                     inflation_m=params.obstacle_inflation_m, free=free,
                     _tree=shapely.STRtree(list(obstacles)))


def _rings(geometry) -> list[np.ndarray]:
    """Closed boundary rings (each (n, 2), first point not repeated) of a polygonal geometry."""
    polys = list(geometry.geoms) if hasattr(geometry, "geoms") else [geometry]
    rings = []
    for poly in polys:
        if poly.is_empty or not isinstance(poly, Polygon):
            continue
        for ring in (poly.exterior, *poly.interiors):
            rings.append(np.asarray(ring.coords)[:-1, :2])
    return rings


def _point_distance(points: np.ndarray, site: np.ndarray) -> np.ndarray:
    return np.linalg.norm(points - site, axis=1)


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((points - a) @ ab) / max(float(ab @ ab), np.finfo(float).tiny), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def _densify(p0: np.ndarray, p1: np.ndarray, step: float, extra_t: list[float]) -> np.ndarray:
    """Straight edge p0 -> p1 as points no further apart than step, plus interior params."""
    n = max(1, int(np.ceil(np.linalg.norm(p1 - p0) / step)))
    t = np.union1d(np.linspace(0.0, 1.0, n + 1), [u for u in extra_t if 0.0 < u < 1.0])
    return p0 + t[:, None] * (p1 - p0)


def _parabola(p0: np.ndarray, p1: np.ndarray, focus: np.ndarray, a: np.ndarray, b: np.ndarray,
              step: float) -> np.ndarray:
    """Points of the parabolic edge p0 -> p1 equidistant from a point and the line a-b.

    In a frame with u along a-b and v towards the focus (u_f, v_f), a point at abscissa u has
    distance h(u) = ((u - u_f)^2 + v_f^2) / (2 v_f) to both sites. The apex u = u_f, where the
    clearance is smallest, is added when it lies inside the edge.
    """
    axis = (b - a) / np.linalg.norm(b - a)
    normal = np.array([-axis[1], axis[0]])
    if (focus - a) @ normal < 0:
        normal = -normal
    u_f, v_f = (focus - a) @ axis, (focus - a) @ normal
    u0, u1 = (p0 - a) @ axis, (p1 - a) @ axis
    # The edge spans |u1 - u0| along the axis; its arc is longer, so refine by the end slopes.
    slope = max(abs(u0 - u_f), abs(u1 - u_f)) / v_f
    n = max(2, int(np.ceil(abs(u1 - u0) * np.sqrt(1.0 + slope**2) / step)))
    u = np.linspace(u0, u1, n + 1)
    if min(u0, u1) < u_f < max(u0, u1):
        u = np.sort(np.append(u, u_f))
        u = u if u1 > u0 else u[::-1]
    h = ((u - u_f) ** 2 + v_f**2) / (2.0 * v_f)
    pts = a + u[:, None] * axis + h[:, None] * normal
    pts[0], pts[-1] = p0, p1
    return pts


def build_voronoi_graph(space: FreeSpace, params: PlanningParams) -> nx.Graph:
    """Graph G = (V, E) of the generalized Voronoi diagram of the free space.

    Nodes (pyvoronoi vertex ids) carry ``pos`` (2,) and ``clearance`` c(v) (m, to the
    inflated obstacles and walls). Edges carry ``points`` (n, 2) the discretized edge from
    node ``start`` to the other end, ``clearances`` (n,) at those points, ``length`` l(e) the
    polyline length (m) and ``clearance`` c(e) the minimum along the edge (m).

    Only primary edges (those not touching the segment they bound) whose interior lies in the
    free space are kept; edges inside obstacles and the spokes to boundary vertices go.
    """
    scale = 1.0 / params.voronoi_resolution_m
    step = params.voronoi_curve_step_m
    free = shapely.set_precision(space.free, params.voronoi_resolution_m)
    rings = _rings(free)
    graph = nx.Graph()
    if not rings:
        return graph
    pv = pyvoronoi.Pyvoronoi(scale)
    for ring in rings:
        closed = np.vstack([ring, ring[:1]])
        for p, q in zip(closed[:-1], closed[1:]):
            if np.any(p != q):
                pv.AddSegment([p.tolist(), q.tolist()])
    pv.Construct()
    vertices = np.array([[v.X, v.Y] for v in pv.GetVertices()])
    cells = pv.GetCells()
    candidates = []
    for index, edge in enumerate(pv.GetEdges()):
        if not edge.is_primary or edge.start < 0 or edge.end < 0 or edge.twin < index:
            continue
        cell, other = cells[edge.cell], cells[pv.GetEdge(edge.twin).cell]
        p0, p1 = vertices[edge.start], vertices[edge.end]
        point_cell = cell if cell.contains_point else (other if other.contains_point else None)
        if edge.is_linear:
            extra = []
            if point_cell is not None:
                focus = np.asarray(pv.RetrievePoint(point_cell), dtype=float) / scale
                d = p1 - p0
                if d @ d > 0:
                    extra.append(float((focus - p0) @ d / (d @ d)))
            pts = _densify(p0, p1, step, extra)
        else:
            seg_cell = other if point_cell is cell else cell
            focus = np.asarray(pv.RetrievePoint(point_cell), dtype=float) / scale
            a, b = (np.asarray(s, dtype=float) / scale for s in pv.RetrieveSegment(seg_cell))
            pts = _parabola(p0, p1, focus, a, b, step)
        if cell.contains_point:
            dist = _point_distance(pts, np.asarray(pv.RetrievePoint(cell), dtype=float) / scale)
        else:
            a, b = (np.asarray(s, dtype=float) / scale for s in pv.RetrieveSegment(cell))
            dist = _segment_distance(pts, a, b)
        candidates.append((edge.start, edge.end, pts, dist))
    if not candidates:
        return graph
    mids = np.array([c[2][len(c[2]) // 2] if len(c[2]) > 2 else c[2].mean(axis=0)
                     for c in candidates])
    inside = shapely.contains_xy(free, mids[:, 0], mids[:, 1])
    inflation = space.inflation_m
    for keep, (u, v, pts, dist) in zip(inside, candidates):
        if not keep or u == v:
            continue
        clear = dist - inflation
        length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        for node, k in ((u, 0), (v, -1)):
            graph.add_node(node, pos=vertices[node].copy(), clearance=float(clear[k]))
        if graph.has_edge(u, v) and graph.edges[u, v]["length"] <= length:
            continue
        graph.add_edge(u, v, start=u, points=pts, clearances=clear, length=length,
                       clearance=float(clear.min()))
    return graph


def edge_points(graph: nx.Graph, u, v) -> np.ndarray:
    """Discretized edge (n, 2) oriented from node u to node v."""
    data = graph.edges[u, v]
    return data["points"] if data["start"] == u else data["points"][::-1]
