"""Stage 2 of VMMP: the traversable subgraph G^ of Lemma 1 (paper section 4.0.1).

A passage S_e is traversable when its k samples are collision-free, every sample keeps a
clearance >= tau = a + delta from the inflated obstacles (a counts the wheels' overhang past
the LU square: clearance_threshold), and it connects to at least one other
traversable passage. The samples are checked against the obstacles themselves (an STR-tree
distance query), independently of the Voronoi construction. The edge's clearance measured along
its whole discretization must also reach tau, so a dip between two samples cannot slip through.

Addition to the paper, edge trimming: Lemma 1 judges whole edges, so a long edge that runs into
a room corner or a closing gap (its clearance falling to zero at one end) would be dropped
although most of it is wide open. An edge that fails is cut where its along-edge clearance
crosses tau instead; each part that keeps clearance >= tau becomes a passage of its own, ending
at a new vertex ("trim", u, v, i) at the crossing, and goes through the Lemma-1 test like any
edge. The crossing is located by bisection on the polyline segment with the STR-tree
clearance, to ``planning.traversable.trim_tolerance_m``, on the side where clearance >= tau. A part
shorter than one LU side is dropped.
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from twosr_drake.geometry import wheel_overhang_m
from twosr_drake.params import Params
from twosr_drake.planning.voronoi import FreeSpace


def clearance_threshold(params: Params) -> float:
    """tau = a + delta (m): the LU side with its wheels, plus the safety margin.

    The LU sits beside the centreline and reaches a across it; its wheels reach
    geometry.wheel_overhang_m past its square (the wheel-inclusive footprint every check
    uses), so the side the body needs beside a passage's medial axis is a + that overhang.
    """
    return (
        params.robot.lu_side_m
        + wheel_overhang_m(params.robot)
        + params.planning.traversable.safety_margin_m
    )


def passage_samples_batch(polylines, k: int) -> np.ndarray:
    """k points p_i evenly spaced in arc length along each polyline, both ends included,
    stacked ((len(polylines) * k, 2)), in one pass.

    The paper samples the chord v1 + i/k (v2 - v1); sampling the discretized edge instead keeps
    the samples on a curved (parabolic) edge.
    The polylines are laid end to end on one arc-length axis with a gap of 1 between
    consecutive ones, so one interpolation finds every sample on its own polyline.
    """
    points = np.vstack(polylines)
    counts = np.array([len(p) for p in polylines])
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    starts = np.cumsum(counts)[:-1]
    seg[starts - 1] = 0.0  # the step from one polyline's last point to the next's first
    s_local = np.concatenate([[0.0], np.cumsum(seg)])
    base = s_local[np.r_[0, starts]]
    total = s_local[np.r_[starts - 1, len(points) - 1]] - base
    offset = np.arange(len(polylines), dtype=float)  # the gaps keep the polylines apart
    s = s_local + np.repeat(offset, counts)
    target = ((base + offset)[:, None] + total[:, None] * np.linspace(0.0, 1.0, k)).ravel()
    return np.column_stack([np.interp(target, s, points[:, 0]), np.interp(target, s, points[:, 1])])


def _crossings(
    space: FreeSpace, inside: np.ndarray, outside: np.ndarray, tau: float, tolerance: float
) -> np.ndarray:
    """Points (n, 2) on the segments inside[i] -> outside[i] where clearance crosses tau.

    inside[i] has clearance >= tau, outside[i] less; bisection keeps that invariant, so the
    returned points (the inside ends) have clearance >= tau and lie within tolerance of the
    crossing.
    """
    lo, hi = inside.copy(), outside.copy()
    steps = int(
        np.ceil(np.log2(max(float(np.max(np.linalg.norm(hi - lo, axis=1))), tolerance) / tolerance))
    )
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        good = space.clearance(mid) >= tau
        lo = np.where(good[:, None], mid, lo)
        hi = np.where(good[:, None], hi, mid)
    return lo


def _clear_runs(good: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges [first, last] of the True runs of a boolean array."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], good.astype(int), [0]])))
    return list(zip(edges[0::2], edges[1::2] - 1))


def trim_edges(items: list, space: FreeSpace, params: Params) -> list[list[tuple]]:
    """The parts of Voronoi edges whose clearance stays >= tau (see the module notes).

    items: (u, v, data) edges of G. Returns, per edge, a list of (a, b, points, clearances)
    with a, b the end nodes (u, v where a part reaches an original end, ("trim", u, v, i) at
    a cut), points (m, 2) ordered from a to b, clearances the STR-tree clearances there. All
    edges' points and all cuts go through the clearance query in one batch each.
    """
    tau = clearance_threshold(params)
    if not items:
        return []
    oriented = [(u, v, data) if data["start"] == u else (v, u, data) for u, v, data in items]
    points = [data["points"] for _, _, data in oriented]
    tree_clear = np.split(
        space.clearance(np.vstack(points)), np.cumsum([len(p) for p in points])[:-1]
    )
    plans, cuts_in, cuts_out = [], [], []
    for (_, _, data), pts, tree in zip(oriented, points, tree_clear):
        # The edge's own clearances are exact at its points (voronoi.py) and the STR-tree
        # query is independent of them; a point counts as clear only when both agree.
        runs = _clear_runs(np.minimum(data["clearances"], tree) >= tau)
        for first, last in runs:
            if first > 0:
                cuts_in.append(pts[first])
                cuts_out.append(pts[first - 1])
            if last < len(pts) - 1:
                cuts_in.append(pts[last])
                cuts_out.append(pts[last + 1])
        plans.append(runs)
    cut_points = (
        _crossings(
            space,
            np.array(cuts_in),
            np.array(cuts_out),
            tau,
            params.planning.traversable.trim_tolerance_m,
        )
        if cuts_in
        else np.zeros((0, 2))
    )
    cut_clear = iter(space.clearance(cut_points) if len(cut_points) else [])
    cut_point = iter(cut_points)
    out = []
    for (u, v, _), pts, tree, runs in zip(oriented, points, tree_clear, plans):
        parts = []
        for i, (first, last) in enumerate(runs):
            part, clear, a, b = pts[first : last + 1], tree[first : last + 1], u, v
            if first > 0:
                a = ("trim", u, v, 2 * i)
                part, clear = np.vstack([next(cut_point), part]), np.r_[next(cut_clear), clear]
            if last < len(pts) - 1:
                b = ("trim", u, v, 2 * i + 1)
                part, clear = np.vstack([part, next(cut_point)]), np.r_[clear, next(cut_clear)]
            parts.append((a, b, part, clear))
        out.append(parts)
    return out


def traversable_subgraph(graph: nx.Graph, space: FreeSpace, params: Params) -> nx.Graph:
    """G^: the edges of G that satisfy Lemma 1, with their end nodes (a new graph).

    Edges that fail are trimmed to their parts with clearance >= tau (module notes), and those
    parts are tested again. Components made of a single passage are dropped: such a passage
    has no continuous connection to another traversable passage.

    An edge whose Voronoi clearance stays below tau at all its points has no part to keep and
    is dropped before any query (among 1000 boxes, most edges).
    """
    tau = clearance_threshold(params)
    k = params.planning.traversable.edge_samples
    edges = [(u, v, d) for u, v, d in graph.edges(data=True) if d["clearances"].max() >= tau]
    keep = nx.Graph()
    if not edges:
        return keep

    def lemma1(polylines) -> np.ndarray:
        """Per polyline: its k samples keep clearance >= tau (one batched query)."""
        samples = passage_samples_batch(polylines, k)
        # A point inside an obstacle is within any distance of it, so "clear by tau > 0" is
        # also the collision-free test of Lemma 1.
        return np.asarray(space.is_clear(samples, tau).reshape(len(polylines), k).all(axis=1))

    ok = lemma1([d["points"] for _, _, d in edges])
    failed = []
    for passed, (u, v, data) in zip(ok, edges):
        if passed and data["clearance"] >= tau:
            keep.add_node(u, **graph.nodes[u])
            keep.add_node(v, **graph.nodes[v])
            keep.add_edge(u, v, **data)
        else:
            failed.append((u, v, data))
    # A trimmed part shorter than one LU side cannot hold an LU: no passage, and no
    # connection for Lemma 1 (the stubs a junction leaves on each branch).
    parts = [
        (a, b, pts, clear, length)
        for edge_parts in trim_edges(failed, space, params)
        for a, b, pts, clear in edge_parts
        for length in [float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))]
        if length >= params.robot.lu_side_m
    ]
    passed = lemma1([p[2] for p in parts]) if parts else []
    for good, (a, b, pts, clear, length) in zip(passed, parts):
        if not good:
            continue
        for node, end, c in ((a, pts[0], clear[0]), (b, pts[-1], clear[-1])):
            if node not in keep:
                attrs = (
                    graph.nodes[node]
                    if node in graph
                    else {"pos": end.copy(), "clearance": float(c)}
                )
                keep.add_node(node, **attrs)
        keep.add_edge(
            a, b, start=a, points=pts, clearances=clear, length=length, clearance=float(clear.min())
        )
    for component in list(nx.connected_components(keep)):
        if keep.subgraph(component).number_of_edges() < 2:
            keep.remove_nodes_from(component)
    return keep
