"""VMMP stage 6 (eq. 20): configurations fitted back from the control points of known ones.

The paths come from the independent reference geometry of tests/twosr_drake/conftest.py
(``ref.geometry(q)["control"]``, [head, middle, tail]), not from the package's geometry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_drake.geometry import (
    control_points,
    control_points_jacobian,
    control_points_with_jacobian,
)
from twosr_drake.params import Params
from twosr_drake.planning.fitting import fit_configurations, heading_targets

# Bounds stated for exact control points. The smooth norm's eps of 1 mm leaves a residual bias
# of a few hundredths of a millimetre. Three points pin a small S-bend down only weakly (it moves
# the ends much like a rotation of the straight robot), so there the heading and the curvatures
# may err by up to 0.2 rad and a few 1/m while the points still match: the maxima are loose,
# the medians tight.
RESIDUAL_MAX_M = 1e-3
POSITION_ERR_MAX_M = 1e-3
HEADING_ERR_MEDIAN_RAD = 0.01
HEADING_ERR_MAX_RAD = 0.25
KAPPA_ERR_MEDIAN = 0.25
KAPPA_ERR_MAX = 6.0


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def known_sequence(n, front, travel, kappa1, kappa2, offset=0.0, step=0.02):
    """Configurations whose middle point travels at `step` along headings `travel`."""
    q = np.zeros((n, 5))
    q[1:, 0] = np.cumsum(step * np.cos(travel))[:-1]
    q[1:, 1] = np.cumsum(step * np.sin(travel))[:-1]
    q[:, 2] = wrap(travel + offset + (math.pi if front == "head" else 0.0))
    q[:, 3], q[:, 4] = kappa1, kappa2
    return q


def paths(q, front, ref):
    cps = np.array([ref.geometry(qi)["control"] for qi in q])
    head, middle, tail = cps[:, 0], cps[:, 1], cps[:, 2]
    return (head, middle, tail) if front == "head" else (tail, middle, head)


def check_recovery(fit, truth):
    assert fit.success.all()
    assert fit.residuals_m.max() < RESIDUAL_MAX_M
    est = fit.configurations
    assert np.abs(est[:, :2] - truth[:, :2]).max() < POSITION_ERR_MAX_M
    heading_err = np.abs(wrap(est[:, 2] - truth[:, 2]))
    assert np.median(heading_err) < HEADING_ERR_MEDIAN_RAD
    assert heading_err.max() < HEADING_ERR_MAX_RAD
    kappa_err = np.abs(est[:, 3:] - truth[:, 3:])
    assert np.median(kappa_err) < KAPPA_ERR_MEDIAN
    assert kappa_err.max() < KAPPA_ERR_MAX


def test_fused_evaluation_matches_geometry_and_finite_differences(ref):
    params = Params()
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-4, 4), rng.uniform(-20, 20, 2)]
        q[3 + rng.integers(0, 2)] *= rng.choice([0.0, 1e-5, 1.0])  # the series branch too
        points, jac = control_points_with_jacobian(q, params.robot)
        np.testing.assert_allclose(points, ref.geometry(q)["control"], atol=1e-12)
        np.testing.assert_allclose(points, control_points(q, params.robot), atol=1e-14)
        np.testing.assert_allclose(jac, control_points_jacobian(q, params.robot), atol=1e-13)
        h = 1e-6
        for k in range(5):
            dq = np.zeros(5)
            dq[k] = h
            fd = (ref.geometry(q + dq)["control"] - ref.geometry(q - dq)["control"]) / (2 * h)
            np.testing.assert_allclose(jac[:, :, k], fd, atol=1e-7)


def test_heading_target_points_towards_the_tail():
    east = np.c_[np.linspace(0, 0.2, 11), np.zeros(11)]
    # Tail in front: the tail is ahead, gamma along the travel; head in front: behind.
    np.testing.assert_allclose(heading_targets(east, "tail"), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(heading_targets(east, "head")), math.pi, atol=1e-12)


@pytest.mark.parametrize("front", ["head", "tail"])
def test_recovers_known_bending_sequence(front, ref):
    n = 60
    s = np.linspace(0, 1, n)
    limit = ref.LIMIT
    ramp = np.clip(5 * s, 0, 1)  # starts in the default straight shape
    truth = known_sequence(
        n,
        front,
        travel=0.4 + 1.2 * np.sin(2 * math.pi * s),
        kappa1=ramp * 0.8 * limit * np.sin(2 * math.pi * 1.3 * s),
        kappa2=-ramp * 0.7 * limit * np.sin(2 * math.pi * 0.9 * s + 0.5),
        offset=0.2 * np.sin(2 * math.pi * s),
    )
    fit = fit_configurations(*paths(truth, front, ref), truth[0], front=front, params=Params())
    assert fit.configurations.shape == (n, 5) and fit.residuals_m.shape == (n, 3)
    assert fit.solve_time_s.shape == (n,)
    check_recovery(fit, truth)


def test_snopt_variant_recovers_the_same_sequence(ref):
    """planning.fit.solver = "snopt" (Drake MathematicalProgram) solves the same problem."""
    n = 30
    s = np.linspace(0, 1, n)
    ramp = np.clip(5 * s, 0, 1)
    truth = known_sequence(
        n,
        "tail",
        travel=0.3 + 0.8 * np.sin(2 * math.pi * s),
        kappa1=ramp * 0.6 * ref.LIMIT * np.sin(2 * math.pi * s),
        kappa2=ramp * 0.5 * ref.LIMIT * np.cos(2 * math.pi * s),
    )
    params = Params()
    params.planning.fit.solver = "snopt"
    fit = fit_configurations(*paths(truth, "tail", ref), truth[0], front="tail", params=params)
    check_recovery(fit, truth)


def test_wraps_heading_across_pi(ref):
    """A path heading west, its tangent swinging across +-pi: no 2 pi jumps in the fit."""
    n = 50
    s = np.linspace(0, 1, n)
    travel = math.pi + 0.6 * np.sin(2 * math.pi * s)
    truth = known_sequence(
        n,
        "tail",
        travel=travel,
        kappa1=8.0 * np.clip(4 * s, 0, 1),
        kappa2=-6.0 * np.clip(4 * s, 0, 1),
    )
    assert (truth[:, 2] > 2.5).any() and (truth[:, 2] < -2.5).any()
    fit = fit_configurations(*paths(truth, "tail", ref), truth[0], front="tail", params=Params())
    check_recovery(fit, truth)
    assert (np.abs(fit.configurations[:, 2]) <= math.pi).all()
    assert np.abs(wrap(np.diff(fit.configurations[:, 2]))).max() < 0.2


def test_honours_the_curvature_limit(ref):
    """Paths of a C shape bent 1.6 times beyond the cable chain's limit: kappa saturates."""
    n = 20
    truth = known_sequence(
        n, "tail", travel=np.zeros(n), kappa1=1.6 * ref.LIMIT, kappa2=1.6 * ref.LIMIT
    )
    fit = fit_configurations(*paths(truth, "tail", ref), truth[0], front="tail", params=Params())
    kappa = fit.configurations[:, 3:]
    assert np.abs(kappa).max() <= ref.LIMIT + 1e-9
    assert np.abs(kappa[-10:]).min() > ref.LIMIT - 1e-6  # active once the fit has caught up


def test_honours_the_position_bound(ref):
    """Both ends pulled 0.1 m sideways and outweighing the middle: it follows to the bound."""
    params = Params()
    params.planning.fit.weights = [0.5, 1.0, 1.0]  # (w_m, w_f, w_r)
    n = 20
    truth = known_sequence(n, "tail", travel=np.zeros(n), kappa1=0.0, kappa2=0.0)
    front_path, middle_path, rear_path = paths(truth, "tail", ref)
    fit = fit_configurations(
        front_path + [0.0, 0.1],
        middle_path,
        rear_path + [0.0, 0.1],
        truth[0],
        front="tail",
        params=params,
    )
    offset = np.abs(fit.configurations[:, :2] - middle_path).max(axis=1)
    bound = params.planning.fit.position_bound_m
    assert offset.max() <= bound + 1e-9
    assert offset[-10:].min() > bound - 1e-6


def test_honours_the_heading_bound(ref):
    """A straight robot crabbing 2 rad off its path: theta stops at gamma +- the bound."""
    params = Params()
    n = 20
    truth = known_sequence(n, "tail", travel=np.zeros(n), kappa1=0.0, kappa2=0.0, offset=2.0)
    fit = fit_configurations(*paths(truth, "tail", ref), truth[0], front="tail", params=params)
    deviation = np.abs(wrap(fit.configurations[:, 2]))  # gamma = 0: heading east, tail leads
    bound = params.planning.fit.heading_bound_rad
    assert deviation.max() <= bound + 1e-9
    assert deviation.min() > bound - 1e-6


def test_rejects_bad_input():
    p = np.zeros((5, 2))
    with pytest.raises(ValueError, match="front"):
        fit_configurations(p, p, p, np.zeros(5), front="middle", params=Params())
    with pytest.raises(ValueError, match="equal length"):
        fit_configurations(p, p[:4], p, np.zeros(5), front="head", params=Params())
