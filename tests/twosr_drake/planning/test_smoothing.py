"""Stage 5 (paper 4.0.4): smoothing keeps clearance >= tau; resampling gives equal counts and
uniform spacing. Clearances are checked with shapely against the inflated obstacles, not with
the planner's own clearance query.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import LineString, Point, box
from shapely.ops import unary_union

from twosr_drake.params import Params
from twosr_drake.planning.smoothing import densify, smooth_path, smooth_paths
from twosr_drake.planning.traversable import clearance_threshold
from twosr_drake.planning.voronoi import free_space

WORKSPACE = (-1.0, -1.0, 1.0, 1.0)


def shapely_clearance(points, obstacles, inflation):
    grown = unary_union(obstacles).buffer(inflation, quad_segs=32)
    walls = box(*WORKSPACE).boundary
    return np.array(
        [
            min(
                grown.exterior.distance(Point(p)) if not grown.contains(Point(p)) else -1.0,
                walls.distance(Point(p)) - inflation,
            )
            for p in points
        ]
    )


def wiggly_path(rng, n=60):
    """A path along x with small random zigzags and slow drift (the Voronoi artefacts)."""
    x = np.linspace(-0.8, 0.8, n)
    y = 0.004 * rng.standard_normal(n) + 0.03 * np.sin(3 * x)
    return np.column_stack([x, y])


def test_smoothing_never_reduces_clearance_below_tau():
    params = Params()
    tau = clearance_threshold(params)
    inflation = params.planning.voronoi.obstacle_inflation_m
    rng = np.random.default_rng(3)
    for trial in range(5):
        path = wiggly_path(rng)
        # Obstacles just outside tau of the raw path: any shortcut that bulges or cuts a
        # corner by more than a few mm towards them would break the clearance.
        margin = tau + inflation + 0.004
        above = LineString(path).buffer(margin, quad_segs=16)
        obstacles = [box(-0.9, -0.9, 0.9, 0.9).difference(above)]
        obstacles = list(getattr(obstacles[0], "geoms", obstacles))
        space = free_space(WORKSPACE, obstacles, params.planning)
        raw_min = shapely_clearance(densify(path, 0.002), obstacles, inflation).min()
        assert raw_min >= tau - 1e-3
        smoothed, (merges, zigzags, reverted) = smooth_path(path, space, params)
        assert merges + zigzags > 0, "the test path must give the smoother something to do"
        check = shapely_clearance(densify(smoothed, 0.002), obstacles, inflation)
        # the planner checks on a 5 mm discretization; between its points a chord can dip by
        # at most a fraction of a millimetre at these curvatures
        assert check.min() >= tau - 5e-4, (trial, check.min())
        assert np.allclose(smoothed[0], path[0]) and np.allclose(smoothed[-1], path[-1])


def test_smoothing_replaces_a_zigzag_in_open_space_by_a_straight_section():
    # along x, a 45-degree jog up and back: turns of +45 and -45 degrees (eq. 19)
    params = Params()
    space = free_space(WORKSPACE, [], params.planning)
    corners = np.array([[-0.5, 0.0], [-0.05, 0.0], [0.05, 0.1], [0.5, 0.1]])
    path = np.vstack(
        [np.linspace(a, b, 10, endpoint=False) for a, b in zip(corners[:-1], corners[1:])]
        + [corners[-1:]]
    )
    smoothed, (_, zigzags, _) = smooth_path(path, space, params)
    assert zigzags == 1
    line = LineString([corners[0], corners[-1]])
    assert max(line.distance(Point(p)) for p in smoothed) < 1e-6


def test_resampled_paths_have_equal_counts_and_uniform_spacing():
    params = Params()
    space = free_space(WORKSPACE, [], params.planning)
    rng = np.random.default_rng(0)
    front, middle, rear = wiggly_path(rng, 80), wiggly_path(rng, 50), wiggly_path(rng, 70)
    rear = rear[:40]  # a shorter path than the others
    out = smooth_paths(front, middle, rear, space, params)
    assert len(out.front) == len(out.middle) == len(out.rear)
    spacing = params.planning.route.rear_sample_spacing_m
    for path, smoothed in zip((out.front, out.middle, out.rear), out.smoothed):
        line = LineString(smoothed)
        along = np.array([line.project(Point(p)) for p in path])
        steps = np.diff(along)
        # uniform in arc length along the smoothed path, end to end
        assert np.allclose(steps, line.length / (len(path) - 1), atol=1e-6)
        assert np.linalg.norm(path[-1] - smoothed[-1]) < 1e-9
    # the count comes from the longest path at the rear spacing
    longest = max(LineString(p).length for p in out.smoothed)
    assert longest / (len(out.front) - 1) <= spacing + 1e-9
    assert longest / (len(out.front) - 1) > 0.9 * spacing
