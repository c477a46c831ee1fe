"""Stage 1-2 (paper 4.0.1): Voronoi edges on the medial axis, clearances against shapely, Lemma 1.

Expected values come from the geometry of the test scenes (the corridor's centre line, shapely
distances), never from the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Point, box
from shapely.ops import unary_union

from twosr_drake.params import Params
from twosr_drake.planning.traversable import clearance_threshold, traversable_subgraph
from twosr_drake.planning.voronoi import build_voronoi_graph, free_space

WORKSPACE = (-1.0, -1.0, 1.0, 1.0)
MEDIAL_TOL_M = 1e-4  # pyvoronoi snaps input to a 1e-5 m grid; 10x that bounds the drift


def points_in(graph, x_lo, x_hi, y_lo, y_hi) -> np.ndarray:
    """All discretized edge points of the graph inside a box (n, 2)."""
    pts = [d["points"] for _, _, d in graph.edges(data=True)]
    if not pts:
        return np.zeros((0, 2))
    pts = np.vstack(pts)
    keep = (pts[:, 0] > x_lo) & (pts[:, 0] < x_hi) & (pts[:, 1] > y_lo) & (pts[:, 1] < y_hi)
    return pts[keep]


def corridor(half_width: float):
    """Two long walls with a straight corridor of the given half width along y = 0."""
    return [box(-0.6, half_width, 0.6, 0.5), box(-0.6, -0.5, 0.6, -half_width)]


def test_corridor_edges_lie_on_the_medial_axis():
    params = Params()
    obstacles = corridor(0.1)
    space = free_space(WORKSPACE, obstacles, params.planning)
    graph = build_voronoi_graph(space, params.planning)
    pts = points_in(graph, -0.5, 0.5, -0.1, 0.1)
    assert len(pts), "no Voronoi edge inside the corridor"
    # Inside the corridor (away from its mouths) the medial axis is the line y = 0.
    assert np.max(np.abs(pts[:, 1])) < MEDIAL_TOL_M
    # and it is covered end to end: every x in [-0.45, 0.45] has an edge point within 1 cm.
    xs = np.sort(pts[:, 0])
    assert xs[0] < -0.45 and xs[-1] > 0.45 and np.max(np.diff(xs)) < 0.01


def test_clearances_match_shapely_distances():
    params = Params()
    obstacles = [
        box(-0.3, 0.1, 0.2, 0.35),
        box(0.1, -0.4, 0.5, -0.15),
        Point(-0.4, -0.3).buffer(0.12, quad_segs=4),
    ]
    space = free_space(WORKSPACE, obstacles, params.planning)
    graph = build_voronoi_graph(space, params.planning)
    boundary = unary_union([o.boundary for o in obstacles] + [box(*WORKSPACE).boundary])
    inflation = params.planning.voronoi.obstacle_inflation_m
    worst = 0.0
    for _, data in graph.nodes(data=True):
        worst = max(
            worst, abs(boundary.distance(Point(data["pos"])) - inflation - data["clearance"])
        )
    for _, _, data in graph.edges(data=True):
        truth = np.array([boundary.distance(Point(p)) for p in data["points"]]) - inflation
        worst = max(worst, float(np.max(np.abs(truth - data["clearances"]))))
        # the edge clearance is the minimum along the edge, not of its two ends
        assert data["clearance"] == pytest.approx(truth.min(), abs=MEDIAL_TOL_M)
    assert worst < MEDIAL_TOL_M


def test_edge_clearance_is_measured_along_the_edge():
    # Two box corners face each other diagonally, (-0.05, 0.05) and (0.05, -0.05): the edge
    # between the two point sites comes closest to them at (0, 0), inside the edge, lower than
    # at either end vertex.
    params = Params()
    obstacles = [box(-0.3, 0.05, -0.05, 0.3), box(0.05, -0.3, 0.3, -0.05)]
    space = free_space(WORKSPACE, obstacles, params.planning)
    graph = build_voronoi_graph(space, params.planning)
    dips = [
        d
        for u, v, d in graph.edges(data=True)
        if d["clearance"] < min(graph.nodes[u]["clearance"], graph.nodes[v]["clearance"]) - 1e-3
    ]
    assert dips, "expected an edge whose interior comes closer than its end vertices"
    lowest = min(d["clearance"] for d in dips)
    assert lowest == pytest.approx(
        np.hypot(0.05, 0.05) - params.planning.voronoi.obstacle_inflation_m, abs=MEDIAL_TOL_M
    )


def test_lemma1_drops_narrow_passage_and_isolated_fragment():
    params = Params()
    tau = clearance_threshold(params)
    inflation = params.planning.voronoi.obstacle_inflation_m
    # A wide corridor (half width well above tau + inflation) and a narrow one (below).
    wide, narrow = tau + inflation + 0.03, tau + inflation - 0.01
    # The narrow corridor is the band between the top wall (y = 1) and a slab ending at
    # y = 1 - 2 narrow: half width 'narrow'.
    obstacles = [
        box(-0.6, wide, 0.6, 0.5),
        box(-0.6, -0.5, 0.6, -wide),
        box(-0.6, 0.55, 0.6, 1.0 - 2 * narrow),
    ]
    # An isolated pocket: a closed ring around a hole 0.12 m wide, so no point inside keeps
    # clearance tau (at most 0.06 - inflation < tau): even trimmed edges must go.
    ring = box(-0.95, -0.95, -0.65, -0.55).difference(box(-0.93, -0.90, -0.81, -0.60))
    assert 0.06 - inflation < tau
    obstacles.append(ring)
    space = free_space(WORKSPACE, obstacles, params.planning)
    graph = build_voronoi_graph(space, params.planning)
    sub = traversable_subgraph(graph, space, params)

    # Away from the corridor mouths the medial axis of each corridor is its centre line.
    assert len(points_in(sub, -0.45, 0.45, -0.05, 0.05)), "the wide corridor must stay traversable"
    top = 1.0 - narrow
    assert len(points_in(graph, -0.45, 0.45, top - 0.01, top + 0.01)), "the narrow corridor is in G"
    assert not len(points_in(sub, -0.45, 0.45, top - 0.01, top + 0.01)), (
        "the narrow corridor must be dropped"
    )
    # The pocket inside the ring is not reachable and its passages are too narrow: all go.
    assert len(points_in(graph, -0.93, -0.67, -0.90, -0.60)), "the pocket is in G"
    assert not len(points_in(sub, -0.93, -0.67, -0.90, -0.60))
    # Every kept edge satisfies the clearance test independently (shapely distances).
    grown = unary_union(obstacles).buffer(inflation)
    for _, _, d in sub.edges(data=True):
        for p in d["points"][:: max(1, len(d["points"]) // 5)]:
            assert grown.distance(Point(p)) >= tau - 1e-3 and not grown.contains(Point(p))


def test_lemma1_drops_a_single_isolated_passage():
    # A closed room whose free space holds exactly one traversable edge: the passage has no
    # connection to another traversable passage, so Lemma 1 drops it.
    params = Params()
    tau = clearance_threshold(params)
    inflation = params.planning.voronoi.obstacle_inflation_m
    half = tau + inflation + 0.01
    walls = box(-0.5, -0.5, 0.5, 0.5).difference(box(-0.3, -half, 0.3, half))
    space = free_space((-0.6, -0.6, 0.6, 0.6), [walls], params.planning)
    graph = build_voronoi_graph(space, params.planning)
    passing = [d for _, _, d in graph.edges(data=True) if d["clearance"] >= tau]
    assert len(passing) == 1, "the room holds exactly one passage with clearance >= tau"
    assert len(points_in(graph, -0.2, 0.2, -0.01, 0.01)), "its centre line is in G"
    assert traversable_subgraph(graph, space, params).number_of_edges() == 0


def test_is_clear_agrees_with_shapely_distances():
    params = Params()
    obstacles = [
        box(-0.3, 0.1, 0.2, 0.35),
        box(0.1, -0.4, 0.5, -0.15),
        Point(-0.4, -0.3).buffer(0.12, quad_segs=4),
    ]
    space = free_space(WORKSPACE, obstacles, params.planning)
    inflation = params.planning.voronoi.obstacle_inflation_m
    union = unary_union(obstacles)
    walls = box(*WORKSPACE).exterior
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1.0, 1.0, (2000, 2))
    wanted = 0.07
    truth = np.array(
        [
            not union.contains(Point(p))
            and min(union.distance(Point(p)), walls.distance(Point(p))) - inflation >= wanted
            for p in pts
        ]
    )
    assert truth.any() and not truth.all()
    np.testing.assert_array_equal(space.is_clear(pts, wanted), truth)


def test_batched_passage_samples_lie_evenly_on_each_polyline():
    from shapely.geometry import LineString

    from twosr_drake.planning.traversable import passage_samples_batch

    rng = np.random.default_rng(1)
    polylines = [np.cumsum(rng.normal(size=(n, 2)), axis=0) for n in (2, 3, 7, 12)]
    k = 6
    samples = passage_samples_batch(polylines, k).reshape(len(polylines), k, 2)
    for line, got in zip(polylines, samples):
        ls = LineString(line)
        truth = [ls.interpolate(f, normalized=True).coords[0] for f in np.linspace(0, 1, k)]
        np.testing.assert_allclose(got, truth, atol=1e-12)


def test_segments_clear_agrees_with_shapely_distances():
    from shapely.geometry import LineString

    params = Params()
    obstacles = [box(-0.3, 0.1, 0.2, 0.35), box(0.1, -0.4, 0.5, -0.15)]
    space = free_space(WORKSPACE, obstacles, params.planning)
    inflation = params.planning.voronoi.obstacle_inflation_m
    union = unary_union(obstacles)
    walls = box(*WORKSPACE).exterior
    rng = np.random.default_rng(2)
    a = np.array([-0.6, -0.6])
    ends = rng.uniform(-0.95, 0.95, (300, 2))
    wanted = 0.05
    truth = [
        min(union.distance(LineString([a, b])), walls.distance(Point(a)), walls.distance(Point(b)))
        - inflation
        >= wanted
        for b in ends
    ]
    assert any(truth) and not all(truth)
    np.testing.assert_array_equal(space.segments_clear(a, ends, wanted), truth)
    assert [space.segment_clear(a, b, wanted) for b in ends] == truth


@pytest.mark.parametrize("wheel_thickness_m", [0.012, 0.020])
def test_tau_is_the_wheeled_footprints_reach_beside_the_centreline_plus_delta(wheel_thickness_m):
    # The straight robot at the origin, heading 0, has its LUs below its centreline (the x
    # axis): the lowest point of the wheel-inclusive footprint (shapely, the reference
    # geometry) is how far the body reaches beside a passage's medial axis.
    import dataclasses

    from twosr_drake.geometry import footprint_polygon

    params = Params()
    params = dataclasses.replace(
        params, robot=dataclasses.replace(params.robot, wheel_thickness_m=wheel_thickness_m)
    )
    reach = -footprint_polygon(np.zeros(5), params.robot).bounds[1]
    assert reach > params.robot.lu_side_m + 0.01  # the wheels stick out past the LU square
    assert clearance_threshold(params) == pytest.approx(
        reach + params.planning.traversable.safety_margin_m, abs=1e-9
    )
