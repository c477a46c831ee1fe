"""Stage 2 of VMMP: the traversable subgraph G^ of Lemma 1 (paper section 4.0.1).

A passage S_e is traversable when its k samples are collision-free, every sample keeps a
clearance >= tau = a + delta from the inflated obstacles, and it connects to at least one other
traversable passage. The samples are checked against the obstacles themselves (an STR-tree
distance query), independently of the Voronoi construction. The edge's clearance measured along
its whole discretization must also reach tau, so a dip between two samples cannot slip through.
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


def traversable_subgraph(graph: nx.Graph, space: FreeSpace, params: Params) -> nx.Graph:
    """G^: the edges of G that satisfy Lemma 1, with their end nodes (a new graph).

    Components made of a single passage are dropped: such a passage has no continuous
    connection to another traversable passage.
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
    for component in list(nx.connected_components(keep)):
        if keep.subgraph(component).number_of_edges() < 2:
            keep.remove_nodes_from(component)
    return keep
