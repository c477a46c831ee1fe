"""Stage 2 of VMMP: the traversable subgraph G^ of Lemma 1 (paper section 4.0.1).

A passage S_e is traversable when its k samples are collision-free, every sample keeps a
clearance >= tau = a + delta from the inflated obstacles, and it connects to at least one other
traversable passage. The samples are checked against the obstacles themselves (an STR-tree
distance query), independently of the Voronoi construction. The edge's clearance measured along
its whole discretization must also reach tau, so a dip between two samples cannot slip through.

Addition to the paper, edge trimming: Lemma 1 judges whole edges, so a long edge that runs into
a room corner or a closing gap (its clearance falling to zero at one end) would be dropped
although most of it is wide open. An edge that fails is cut where its along-edge clearance
crosses tau instead; each part that keeps clearance >= tau becomes a passage of its own, ending
at a new vertex ("trim", u, v, i) at the crossing, and goes through the Lemma-1 test like any
edge. The crossing is located by bisection on the polyline segment with the STR-tree
clearance, to ``trim_tolerance_m``, on the side where clearance >= tau. A part shorter than
one LU side is dropped.
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from twosr_drake.params import Params
from twosr_drake.planning.voronoi import FreeSpace


def clearance_threshold(params: Params) -> float:
    """tau = a + delta (m): the LU side plus the safety margin."""
    return params.robot.lu_side_m + params.planning.safety_margin_m


def passage_samples(points: np.ndarray, k: int) -> np.ndarray:
    """k points p_i evenly spaced in arc length along a polyline, both ends included (k, 2).

    The paper samples the chord v1 + i/k (v2 - v1); sampling the discretized edge instead keeps
    the samples on a curved (parabolic) edge.
    """
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    target = np.linspace(0.0, s[-1], k)
    return np.column_stack([np.interp(target, s, points[:, 0]), np.interp(target, s, points[:, 1])])


def _crossings(space: FreeSpace, inside: np.ndarray, outside: np.ndarray, tau: float,
               tolerance: float) -> np.ndarray:
    """Points (n, 2) on the segments inside[i] -> outside[i] where clearance crosses tau.

    inside[i] has clearance >= tau, outside[i] less; bisection keeps that invariant, so the
    returned points (the inside ends) have clearance >= tau and lie within tolerance of the
    crossing.
    """
    lo, hi = inside.copy(), outside.copy()
    steps = int(np.ceil(np.log2(max(float(np.max(np.linalg.norm(hi - lo, axis=1))), tolerance)
                              / tolerance)))
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        good = space.clearance(mid) >= tau
        lo = np.where(good[:, None], mid, lo)
        hi = np.where(good[:, None], hi, mid)
    return lo


def trim_edge(u, v, data: dict, space: FreeSpace, params: Params) -> list[tuple]:
    """The parts of a Voronoi edge whose clearance stays >= tau (see the module notes).

    Returns a list of (a, b, points, clearances) with a, b the end nodes (u, v where a part
    reaches an original end, ("trim", u, v, i) at a cut), points (m, 2) ordered from a to b.
    """
    tau = clearance_threshold(params)
    points = data["points"]
    if data["start"] != u:
        u, v = v, u
    # The edge's own clearances are exact at its points (voronoi.py) and the STR-tree query is
    # independent of them; a point counts as clear only when both agree.
    clear = np.minimum(data["clearances"], space.clearance(points))
    good = clear >= tau
    if not good.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], good.astype(int), [0]])))
    runs = list(zip(edges[0::2], edges[1::2] - 1))  # inclusive index ranges of clear points
    cuts_in, cuts_out = [], []
    for first, last in runs:
        if first > 0:
            cuts_in.append(points[first]), cuts_out.append(points[first - 1])
        if last < len(points) - 1:
            cuts_in.append(points[last]), cuts_out.append(points[last + 1])
    cut_points = iter(_crossings(space, np.array(cuts_in), np.array(cuts_out), tau,
                                 params.planning.trim_tolerance_m) if cuts_in else [])
    parts = []
    for i, (first, last) in enumerate(runs):
        pts = points[first:last + 1]
        a, b = u, v
        if first > 0:
            a = ("trim", u, v, 2 * i)
            pts = np.vstack([next(cut_points), pts])
        if last < len(points) - 1:
            b = ("trim", u, v, 2 * i + 1)
            pts = np.vstack([pts, next(cut_points)])
        parts.append((a, b, pts, space.clearance(pts)))
    return parts


def traversable_subgraph(graph: nx.Graph, space: FreeSpace, params: Params) -> nx.Graph:
    """G^: the edges of G that satisfy Lemma 1, with their end nodes (a new graph).

    Edges that fail are trimmed to their parts with clearance >= tau (module notes), and those
    parts are tested again. Components made of a single passage are dropped: such a passage
    has no continuous connection to another traversable passage.
    """
    tau = clearance_threshold(params)
    k = params.planning.edge_samples
    edges = list(graph.edges(data=True))
    keep = nx.Graph()
    if not edges:
        return keep
    samples = np.vstack([passage_samples(d["points"], k) for _, _, d in edges])
    # clearance() is signed (negative inside an obstacle), so ">= tau > 0" is also the
    # collision-free test of Lemma 1.
    ok = (space.clearance(samples) >= tau).reshape(len(edges), k).all(axis=1)
    for passed, (u, v, data) in zip(ok, edges):
        if passed and data["clearance"] >= tau:
            keep.add_node(u, **graph.nodes[u])
            keep.add_node(v, **graph.nodes[v])
            keep.add_edge(u, v, **data)
            continue
        for a, b, pts, clear in trim_edge(u, v, data, space, params):
            length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
            # A trimmed part shorter than one LU side cannot hold an LU: no passage, and no
            # connection for Lemma 1 (the stubs a junction leaves on each branch).
            if (length < params.robot.lu_side_m
                    or not np.all(space.clearance(passage_samples(pts, k)) >= tau)):
                continue
            for node, end in ((a, pts[0]), (b, pts[-1])):
                if node not in keep:
                    attrs = graph.nodes[node] if node in graph else {
                        "pos": end.copy(), "clearance": float(space.clearance(end)[0])}
                    keep.add_node(node, **attrs)
            keep.add_edge(a, b, start=a, points=pts, clearances=clear, length=length,
                          clearance=float(clear.min()))
    for component in list(nx.connected_components(keep)):
        if keep.subgraph(component).number_of_edges() < 2:
            keep.remove_nodes_from(component)
    return keep
