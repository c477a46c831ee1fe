"""VMMP stage 7 (eq. 21-23): key configurations from synthetic curvature profiles.

The profiles are piecewise linear with their peaks, valleys and plateaus placed by hand, so the
expected indices are known before the code runs. Distances of the proximity filter (eq. 23) are
body frame positions, computed here from the configurations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_drake.params import Params
from twosr_drake.planning.keyconfigs import (
    curvature_extrema,
    flat_regions,
    interpolate_key_configurations,
    key_configurations,
)


def piecewise(knots):
    """Samples 0..N of the piecewise-linear profile through (index, value) knots."""
    n, v = zip(*knots)
    return np.interp(np.arange(n[-1] + 1), n, v)


def test_curvature_extrema_beyond_eta():
    # peak 12 at 10, valley -8 at 25, a bump of 2 at 35 (below eta = 5), a flat-topped
    # peak of 9 over samples 44..48 (middle 46), then down to 0.
    kappa = piecewise([(0, 0), (10, 12), (25, -8), (35, 2), (40, 0), (44, 9), (48, 9), (55, 0)])
    assert curvature_extrema(kappa, eta=5.0) == [10, 25, 46]
    # eta = 0.5 lets the bump in; the valley of 0 at 40 is not beyond eta.
    assert curvature_extrema(kappa, eta=0.5) == [10, 25, 35, 46]
    assert curvature_extrema(np.linspace(0, 10, 20), eta=1.0) == []  # monotone: none


def test_minor_extrema_below_the_prominence_are_dropped():
    # A peak of 15 at 10 with a ripple on its flank: down to 11 at 14, up to 13 at 17 (a
    # peak of prominence 2), then a valley of -10 at 30 (prominence 25 as a valley).
    kappa = piecewise([(0, 0), (10, 15), (14, 11), (17, 13), (30, -10), (40, 0)])
    assert curvature_extrema(kappa, eta=5.0) == [10, 14, 17, 30]
    assert curvature_extrema(kappa, eta=5.0, prominence=4.0) == [10, 30]


def test_flat_regions_need_min_samples_and_small_slope():
    # plateau at 8 over 20..30 with wiggles below epsilon; a 3-sample plateau at 15 (too short);
    # a slow rise of 0.5 over 45..60 and a ramp of 0.3 per sample over 60..70 (both below
    # epsilon = 0.5: one flat region 45..70), then 1.3 per sample (not flat).
    kappa = piecewise(
        [
            (0, 0),
            (10, 8),
            (20, 8),
            (30, 8),
            (35, 15),
            (37, 15),
            (45, 0),
            (60, 0.5),
            (70, 3.5),
            (75, 10),
        ]
    )
    kappa[20:31] += 0.1 * (-1.0) ** np.arange(11)
    regions = flat_regions(kappa, epsilon=0.5, min_samples=5)
    # 0..10 rises 0.8 per sample; the 15-plateau at 35..37 has 3 samples only.
    assert regions == [(10, 30), (45, 70)]


def test_flat_region_endpoints():
    kappa = np.r_[np.zeros(6), np.arange(1, 11) * 2.0, np.full(8, 20.0)]
    # zero over 0..5, steps of 2 over 6..15 (not flat), 20 over 16..23
    assert flat_regions(kappa, epsilon=0.5, min_samples=5) == [(0, 5), (15, 23)]


def sequence(kappa1, kappa2, xy):
    q = np.zeros((len(kappa1), 5))
    q[:, :2] = xy
    q[:, 3], q[:, 4] = kappa1, kappa2
    return q


def test_key_configurations_start_straight_end_final_and_keep_extrema(ref):
    params = Params()
    eta = params.planning.key.curvature_eta_per_m
    n = 101
    # Middle point travels 1 m in x and up and back down in y (max y at 50).
    x = np.linspace(0.0, 1.0, n)
    y = 0.3 * np.sin(math.pi * x)
    kappa1 = piecewise([(0, 0), (25, eta + 3), (50, 0), (100, 0)])  # peak at 25
    kappa2 = piecewise([(0, 0), (60, 0), (75, -eta - 1), (100, -6)])  # valley at 75
    q = sequence(kappa1, kappa2, np.c_[x, y])
    start = np.array([0.0, -0.2, 0.5, 7.0, -3.0])
    result = key_configurations(q, params=params, start_configuration=start)

    keys = result.configurations
    assert len(keys) == len(result.indices) + 1 == len(result.reasons)
    np.testing.assert_allclose(keys[0], [0.0, -0.2, 0.5, 0.0, 0.0])  # default straight shape
    assert result.reasons[0] == "start"
    assert result.indices[-1] == n - 1 and "final" in result.reasons[-1]
    np.testing.assert_allclose(keys[1:], q[result.indices])
    assert result.indices == sorted(result.indices)
    for expected in (25, 75, 50):  # curvature peak, valley, max y (spatial extremum)
        assert expected in result.indices
    # Proximity filter (eq. 23): consecutive keys' body frame positions further apart than
    # d_min.
    d = np.hypot(*np.diff(keys[:, :2], axis=0).T)
    assert min(d) > params.planning.key.min_distance_m


def test_proximity_filter_drops_a_near_duplicate():
    params = Params()
    eta = params.planning.key.curvature_eta_per_m
    n = 61
    x = np.linspace(0.0, 0.6, n)  # 1 cm per sample
    # Two peaks of eta + 3 and the valley of eta + 2 between them, within 2 cm and nearly the
    # same shape: only one of them survives.
    kappa1 = piecewise([(0, 0), (28, eta + 3), (29, eta + 2), (30, eta + 3), (45, 0), (60, 0)])
    q = sequence(kappa1, np.zeros(n), np.c_[x, np.zeros(n)])
    result = key_configurations(q, params=params, start_configuration=q[0])
    assert curvature_extrema(kappa1, params.planning.key.curvature_eta_per_m) == [28, 29, 30]
    assert len({28, 29, 30} & set(result.indices)) == 1


def test_interpolation_steps_and_wrapped_heading():
    params = Params()
    plan = params.planning
    a = np.array([0.0, 0.0, 3.0, 0.0, 0.0])
    b = np.array([0.12, 0.0, -3.0, 6.0, 0.0])  # heading 3.0 -> -3.0 is +0.283 across pi
    waypoints = interpolate_key_configurations(np.vstack([a, b]), params=params)
    steps = max(
        math.ceil(0.12 / plan.waypoint.step_m),
        math.ceil((2 * math.pi - 6.0) / plan.waypoint.step_rad),
        math.ceil(6.0 / plan.waypoint.step_per_m),
    )
    assert len(waypoints) == steps + 1
    np.testing.assert_allclose(waypoints[0], a)
    np.testing.assert_allclose(waypoints[-1], b, atol=1e-12)
    np.testing.assert_allclose(np.diff(waypoints[:, 0]), 0.12 / steps)
    np.testing.assert_allclose(np.diff(waypoints[:, 4]), 0.0)
    # The heading goes the short way, through pi, never near 0.
    assert (np.abs(waypoints[:, 2]) > 2.9).all()


def test_rejects_bad_shapes():
    with pytest.raises(ValueError):
        key_configurations(np.zeros((4, 3)), params=Params(), start_configuration=np.zeros(5))
    with pytest.raises(ValueError):
        interpolate_key_configurations(np.zeros((0, 5)), params=Params())


def test_minor_extrema_and_near_keys_are_filtered_as_eq_21_and_23_say():
    # Along x at 1 cm per sample: a peak of eta - 1 at 20 (minor: not beyond eta), a peak of
    # eta + 4 at 50 and a valley of -(eta + 4) at 60, only 0.10 m further (< d_min = 0.15 m:
    # the valley goes), a valley of -(eta + 4) at 90, 0.40 m after the peak (kept).
    params = Params()
    eta, d_min = params.planning.key.curvature_eta_per_m, params.planning.key.min_distance_m
    assert 0.10 < d_min < 0.40
    n = 121
    x = np.linspace(0.0, 1.2, n)
    kappa1 = piecewise(
        [
            (0, 0),
            (20, eta - 1),
            (35, 0),
            (50, eta + 4),
            (60, -eta - 4),
            (75, 0),
            (90, -eta - 4),
            (105, 0),
            (120, 0),
        ]
    )
    q = sequence(kappa1, np.zeros(n), np.c_[x, np.zeros(n)])
    result = key_configurations(q, params=params, start_configuration=q[0])
    extrema = [
        i for i, why in zip([None] + result.indices, result.reasons) if "curvature extremum" in why
    ]
    assert extrema == [50, 90]
