"""Stage 1 of VMMP: the generalized Voronoi diagram of the workspace (paper section 4.0.1, eq. 11).

The diagram is built by ``pyvoronoi`` (Boost.Polygon's exact segment Voronoi) from the *edges*
of the obstacles and of the workspace boundary, so its edges follow the medial axis along long
obstacle sides, not only between vertices.

Inflation: the diagram is computed on the un-inflated boundaries and every clearance is
reported relative to the obstacles grown by ``planning.voronoi.obstacle_inflation_m``. A round
inflation by r lowers every distance in free space by exactly r, so the medial axis of the inflated
set is the part of this diagram with positive clearance; no buffered (arc-approximated) boundary
enters the construction.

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
        walls = np.minimum.reduce(
            [pts[:, 0] - x_min, x_max - pts[:, 0], pts[:, 1] - y_min, y_max - pts[:, 1]]
        )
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

    def is_clear(self, points, clearance_m: float) -> np.ndarray:
        """Per point (n, 2): its clearance to the inflated obstacles and walls is >= clearance_m.

        The same test as ``clearance(points) >= clearance_m`` (up to points at exactly that
        distance, which count as not clear) by a bounded STR-tree query ("dwithin"), several
        times cheaper than the nearest-obstacle distances among many obstacles.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        x_min, y_min, x_max, y_max = self.workspace
        reach = clearance_m + self.inflation_m
        clear = (
            np.minimum.reduce(
                [pts[:, 0] - x_min, x_max - pts[:, 0], pts[:, 1] - y_min, y_max - pts[:, 1]]
            )
            >= reach
        )
        if self.obstacles and len(pts):
            hits = self._tree.query(shapely.points(pts), predicate="dwithin", distance=reach)
            clear[hits[0]] = False
        return clear

    def segments_clear(self, a, b, clearance_m: float) -> np.ndarray:
        """segment_clear for the straight segments a -> b[i] (b (n, 2)), in one query."""
        ends = np.atleast_2d(np.asarray(b, dtype=float))
        a = np.asarray(a, dtype=float)
        if not len(ends):
            return np.zeros(0, dtype=bool)
        clear = self.is_clear(np.vstack([a[None], ends]), clearance_m)
        ok = clear[1:] & clear[0]
        if self.obstacles and ok.any():
            lines = shapely.linestrings(np.stack([np.broadcast_to(a, ends.shape), ends], axis=1))
            hits = self._tree.query(
                lines, predicate="dwithin", distance=clearance_m + self.inflation_m
            )
            ok[hits[0]] = False
        return ok

    def segment_clear(self, a, b, clearance_m: float) -> bool:
        """True when the whole straight segment a -> b keeps clearance >= clearance_m (m).

        Exact: the STR tree is asked for obstacles within clearance + inflation of the
        segment; the walls bound a convex room, so checking both ends suffices for them.
        """
        ends = np.array([a, b], dtype=float)
        x_min, y_min, x_max, y_max = self.workspace
        reach = clearance_m + self.inflation_m
        if (
            np.any(ends[:, 0] - x_min < reach)
            or np.any(x_max - ends[:, 0] < reach)
            or np.any(ends[:, 1] - y_min < reach)
            or np.any(y_max - ends[:, 1] < reach)
        ):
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
    x_min, y_min, x_max, y_max = (float(v) for v in workspace_bounds)
    return FreeSpace(
        workspace=(x_min, y_min, x_max, y_max),
        obstacles=obstacles,
        inflation_m=params.voronoi.obstacle_inflation_m,
        free=free,
        _tree=shapely.STRtree(list(obstacles)),
    )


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


def _ragged(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For pieces of the given sizes laid end to end: (piece index, index within the piece)."""
    piece = np.repeat(np.arange(len(counts)), counts)
    within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return piece, within


def _segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each point (n, 2) to its own segment a[i]-b[i] (n, 2 each)."""
    ab = b - a
    t = np.clip(
        np.einsum("ij,ij->i", points - a, ab)
        / np.maximum(np.einsum("ij,ij->i", ab, ab), np.finfo(float).tiny),
        0.0,
        1.0,
    )
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def _linear_edges(p0, p1, focus, has_focus, step) -> tuple[np.ndarray, np.ndarray]:
    """Straight edges p0 -> p1 as points no further apart than step (all edges at once).

    The foot of the perpendicular from the edge's point site (``focus`` where ``has_focus``),
    where the clearance is smallest, is added when it lies inside the edge. Returns the
    points and the edge index of each point, edges in order, points in order along each.
    """
    if not len(p0):
        return np.zeros((0, 2)), np.zeros(0, dtype=int)
    d = p1 - p0
    dd = np.einsum("ij,ij->i", d, d)
    n = np.maximum(1, np.ceil(np.sqrt(dd) / step).astype(int))
    edge, i = _ragged(n + 1)
    t = i / n[edge]
    foot = np.einsum("ij,ij->i", focus - p0, d) / np.maximum(dd, np.finfo(float).tiny)
    extra = np.flatnonzero(has_focus & (dd > 0) & (foot > 0.0) & (foot < 1.0))
    edge, t = np.r_[edge, extra], np.r_[t, foot[extra]]
    order = np.lexsort((t, edge))
    edge, t = edge[order], t[order]
    # A foot that coincides with a grid point is kept once.
    keep = np.r_[True, (np.diff(edge) != 0) | (np.diff(t) != 0)]
    edge, t = edge[keep], t[keep]
    return p0[edge] + t[:, None] * d[edge], edge


def _parabolic_edges(p0, p1, focus, a, b, step) -> tuple[np.ndarray, np.ndarray]:
    """Points of parabolic edges p0 -> p1 equidistant from a point and the line a-b.

    In a frame with u along a-b and v towards the focus (u_f, v_f), a point at abscissa u has
    distance h(u) = ((u - u_f)^2 + v_f^2) / (2 v_f) to both sites. The apex u = u_f, where the
    clearance is smallest, is added when it lies inside the edge. Returns the points and the
    edge index of each point (as _linear_edges).
    """
    if not len(p0):
        return np.zeros((0, 2)), np.zeros(0, dtype=int)
    axis = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
    normal = np.column_stack([-axis[:, 1], axis[:, 0]])
    normal *= np.where(np.einsum("ij,ij->i", focus - a, normal) < 0, -1.0, 1.0)[:, None]
    u_f = np.einsum("ij,ij->i", focus - a, axis)
    v_f = np.einsum("ij,ij->i", focus - a, normal)
    u0 = np.einsum("ij,ij->i", p0 - a, axis)
    u1 = np.einsum("ij,ij->i", p1 - a, axis)
    # The edge spans |u1 - u0| along the axis; its arc is longer, so refine by the end slopes.
    slope = np.maximum(np.abs(u0 - u_f), np.abs(u1 - u_f)) / v_f
    n = np.maximum(2, np.ceil(np.abs(u1 - u0) * np.sqrt(1.0 + slope**2) / step).astype(int))
    edge, i = _ragged(n + 1)
    frac = i / n[edge]
    apex = np.flatnonzero((np.minimum(u0, u1) < u_f) & (u_f < np.maximum(u0, u1)))
    edge, frac = np.r_[edge, apex], np.r_[frac, ((u_f - u0) / (u1 - u0))[apex]]
    order = np.lexsort((frac, edge))
    edge, frac = edge[order], frac[order]
    u = u0[edge] + frac * (u1 - u0)[edge]
    h = ((u - u_f[edge]) ** 2 + v_f[edge] ** 2) / (2.0 * v_f[edge])
    pts = a[edge] + u[:, None] * axis[edge] + h[:, None] * normal[edge]
    first = np.r_[True, np.diff(edge) != 0]
    last = np.r_[np.diff(edge) != 0, True]
    pts[first], pts[last] = p0, p1
    return pts, edge


def build_voronoi_graph(space: FreeSpace, params: PlanningParams) -> nx.Graph:
    """Graph G = (V, E) of the generalized Voronoi diagram of the free space.

    Nodes (pyvoronoi vertex ids) carry ``pos`` (2,) and ``clearance`` c(v) (m, to the
    inflated obstacles and walls). Edges carry ``points`` (n, 2) the discretized edge from
    node ``start`` to the other end, ``clearances`` (n,) at those points, ``length`` l(e) the
    polyline length (m) and ``clearance`` c(e) the minimum along the edge (m).

    Only primary edges (those not touching the segment they bound) whose interior lies in the
    free space are kept; edges inside obstacles and the spokes to boundary vertices go. All
    edges are discretized and measured at once (numpy over the edges of each kind).
    """
    scale = 1.0 / params.voronoi.resolution_m
    step = params.voronoi.curve_step_m
    free = shapely.set_precision(space.free, params.voronoi.resolution_m)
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
    # Each cell's site: a point, or a segment (a, b); sites[c] = (a, b), a == b for a point.
    cells = pv.GetCells()
    is_point = np.array([c.contains_point for c in cells])
    sites = (
        np.array(
            [
                [pv.RetrievePoint(c)] * 2 if c.contains_point else pv.RetrieveSegment(c)
                for c in cells
            ],
            dtype=float,
        )
        / scale
    )
    chosen = [
        (edge.start, edge.end, edge.cell, pv.GetEdge(edge.twin).cell, edge.is_linear)
        for index, edge in enumerate(pv.GetEdges())
        if edge.is_primary and edge.start >= 0 and edge.end >= 0 and edge.twin >= index
    ]
    if not chosen:
        return graph
    start, end, cell, other, linear = (np.array(column) for column in zip(*chosen))
    linear = linear.astype(bool)
    # The point site among the two (a parabola's focus; a straight edge's may be none).
    point_cell = np.where(is_point[cell], cell, other)
    has_focus = is_point[point_cell]
    focus = sites[point_cell, 0]
    seg_cell = np.where(point_cell == cell, other, cell)
    p0, p1 = vertices[start], vertices[end]
    straight, curved = np.flatnonzero(linear), np.flatnonzero(~linear)
    pts_l, edge_l = _linear_edges(
        p0[straight], p1[straight], focus[straight], has_focus[straight], step
    )
    pts_c, edge_c = _parabolic_edges(
        p0[curved],
        p1[curved],
        focus[curved],
        sites[seg_cell[curved], 0],
        sites[seg_cell[curved], 1],
        step,
    )
    # All points in edge order: edge e's points are points[offsets[e]:offsets[e + 1]].
    owner = np.r_[straight[edge_l], curved[edge_c]]
    order = np.argsort(owner, kind="stable")
    points, owner = np.vstack([pts_l, pts_c])[order], owner[order]
    counts = np.bincount(owner, minlength=len(chosen))
    offsets = np.r_[0, np.cumsum(counts)]
    # Distance to the edge's own site, exact by definition of the diagram.
    site = sites[cell[owner]]
    dist = _segment_distances(points, site[:, 0], site[:, 1])
    middle = np.where(counts > 2, offsets[:-1] + counts // 2, -1)
    mids = np.where(
        (counts > 2)[:, None],
        points[np.maximum(middle, 0)],
        0.5 * (points[offsets[:-1]] + points[offsets[1:] - 1]),
    )
    inside = shapely.contains_xy(free, mids[:, 0], mids[:, 1])
    clear_all = dist - space.inflation_m
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    seg_sum = np.r_[0.0, np.cumsum(seg)]
    lengths = seg_sum[offsets[1:] - 1] - seg_sum[offsets[:-1]]
    for e in np.flatnonzero(inside & (start != end)):
        u, v = int(start[e]), int(end[e])
        pts, clear = points[offsets[e] : offsets[e + 1]], clear_all[offsets[e] : offsets[e + 1]]
        length = float(lengths[e])
        for node, k in ((u, 0), (v, -1)):
            graph.add_node(node, pos=vertices[node].copy(), clearance=float(clear[k]))
        if graph.has_edge(u, v) and graph.edges[u, v]["length"] <= length:
            continue
        graph.add_edge(
            u, v, start=u, points=pts, clearances=clear, length=length, clearance=float(clear.min())
        )
    return graph


def edge_points(graph: nx.Graph, u, v) -> np.ndarray:
    """Discretized edge (n, 2) oriented from node u to node v."""
    data = graph.edges[u, v]
    return data["points"] if data["start"] == u else data["points"][::-1]
