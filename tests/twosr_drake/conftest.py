"""An independent reference model of the 2SR robot for the geometry and kinematics tests.

Written from paper §2 and §3.1 only, with the numbers typed in
as literals: nothing here imports or calls the code under test. The arc points use the closed
form of paper §3.1, (1/kappa)[sin th_j - sin th, cos th - cos th_j], and a complex
power series of the tangent integral for small |kappa l| (a different algorithm from the
package's S/C series), so an error in either shows up as a mismatch.

Shared through the ``ref`` fixture.
"""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

# paper §2 and the authors' public code
L = 0.077
CONNECTOR = 0.032
LU_SIDE = 0.042
WHEEL_RADIUS = 0.010
LIMIT = math.pi / (2 * L)  # 20.40 1/m
CARDIOIDS = {1: (0.021, 2.42, 3.87), 2: (0.049, 2.19, 4.09), 3: (0.043, 1.73, 4.56)}
# paper §3.1
HEAD_WHEELS = [(-0.0275, 0.0), (0.0105, -0.0275)]
TAIL_WHEELS = [(0.0275, 0.0), (-0.0105, -0.027)]
DRIVE_OFFSETS = [math.pi / 2, math.pi, -math.pi / 2, math.pi]
WHEEL_THICKNESS = 0.012  # issue 8: each wheel is 2 r_w = 20 mm along its drive direction x 12 mm
SIGMA = {1: -1.0, 2: 1.0}


def t_(a):
    return np.array([math.cos(a), math.sin(a)])


def n_(a):
    return np.array([-math.sin(a), math.cos(a)])


def arc_offset(theta, kappa, sigma, ell):
    """p_j(ell) - [x, y] for a segment of side sigma with curvature kappa and body heading theta."""
    phi = kappa * ell
    if abs(phi) > 1e-2:
        th_j = theta + sigma * kappa * ell
        return (
            np.array([math.sin(th_j) - math.sin(theta), math.cos(theta) - math.cos(th_j)]) / kappa
        )
    # sigma * e^{i theta} * integral_0^ell e^{i sigma kappa s} ds, as a power series
    total, term = 0j, complex(ell)
    for k in range(12):
        total += term
        term *= 1j * sigma * kappa * ell / (k + 2)
    z = sigma * complex(math.cos(theta), math.sin(theta)) * total
    return np.array([z.real, z.imag])


def end_pose(q, j):
    """Segment end E_j and its heading theta + sigma_j kappa_j L."""
    sigma = SIGMA[j]
    return (
        np.asarray(q[:2], float) + arc_offset(q[2], q[2 + j], sigma, L),
        q[2] + sigma * q[2 + j] * L,
    )


def geometry(q):
    """Independent forward geometry: ends, headings, connectors, LU centres, wheels, drive
    angles, wheel rectangles (4 x 4 corners) and control points (arrays)."""
    q = np.asarray(q, dtype=float)
    out = {
        "ends": [],
        "headings": [],
        "connectors": [],
        "centers": [],
        "wheels": [],
        "drive": [],
        "control": [],
        "wheel_boxes": [],
    }
    for j in (1, 2):
        sigma = SIGMA[j]
        e, h = end_pose(q, j)
        c = e + sigma * CONNECTOR * t_(h)
        center = c + (LU_SIDE / 2) * (sigma * t_(h) - n_(h))
        out["ends"].append(e)
        out["headings"].append(h)
        out["connectors"].append(c)
        out["centers"].append(center)
        local = HEAD_WHEELS if j == 1 else TAIL_WHEELS
        rot = np.array([[math.cos(h), -math.sin(h)], [math.sin(h), math.cos(h)]])
        for k in range(2):
            out["wheels"].append(center + rot @ np.array(local[k]))
            out["drive"].append(h + DRIVE_OFFSETS[2 * (j - 1) + k])
            along, across = t_(out["drive"][-1]), n_(out["drive"][-1])
            out["wheel_boxes"].append(
                [
                    out["wheels"][-1]
                    + sa * WHEEL_RADIUS * along
                    + sb * WHEEL_THICKNESS / 2 * across
                    for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))
                ]
            )
        out["control"].append(e + sigma * (CONNECTOR + LU_SIDE) * t_(h))
    out["control"].insert(1, q[:2].copy())
    return {k: np.array(v) for k, v in out.items()}


def phi_n(kappa, n):
    r, lo, hi = CARDIOIDS[n]
    return lo + (hi - lo) * (0.5 - kappa * L / math.pi)


def rho_n(kappa, n):
    return 2 * CARDIOIDS[n][0] * (1 - math.cos(phi_n(kappa, n)))


def K(kappa, n):
    """Cardioid rate law K_n(kappa) = pi / (L dphi_n rho_n(kappa)) (paper eq. 2-4)."""
    r, lo, hi = CARDIOIDS[n]
    return math.pi / (L * (hi - lo) * rho_n(kappa, n))


def body_with_end_fixed(q, j, new_kappa):
    """Body pose [x, y, theta] after segment j's curvature becomes new_kappa with its end E_j
    (position and heading) held fixed: theta' = heading - sigma kappa' L, p' = E_j - offset."""
    e, h = end_pose(q, j)
    theta = h - SIGMA[j] * new_kappa * L
    p = e - arc_offset(theta, new_kappa, SIGMA[j], L)
    return np.array([p[0], p[1], theta])


def curvature_rates(q, mode):
    """Independent curvature rates per unit soft speed, 2x2 [[dk1/dv1, dk1/dv2], [dk2/dv1,
    dk2/dv2]] (paper §3.1, eq. 4 and 9)."""
    k1, k2 = q[3], q[4]
    if mode == "10":
        return np.array([[-K(k1, 1), K(k1, 2)], [0.0, 0.0]])
    if mode == "01":
        return np.array([[0.0, 0.0], [-K(k2, 2), K(k2, 1)]])
    if mode == "11":
        return np.array([[-K(k1, 3), K(k1, 3)], [-K(k2, 3), K(k2, 3)]])
    return np.zeros((2, 2))


STATIONARY = {
    ("10", 3): (2, True),
    ("10", 4): (1, False),
    ("01", 4): (1, True),
    ("01", 3): (2, False),
    ("11", 3): (2, False),
    ("11", 4): (1, False),
}
"""(mode, soft column 3 = v1 / 4 = v2) -> (the LU that stands still, whether {B} stands still),
paper section 3.1.2: cardioid 1 keeps {B} (and so the far LU) still, cardioid 2 and 3 keep the
LU that is not driven still."""


def reference_jacobian(q, mode, h=1e-4):
    """J built independently: rigid rows from eq. 1; soft columns from the rate law and the body
    pose of body_with_end_fixed, differentiated by central differences."""
    q = np.asarray(q, dtype=float)
    jac = np.zeros((5, 5))
    if mode == "00":
        c, s = math.cos(q[2]), math.sin(q[2])
        jac[:2, :2] = [[c, -s], [s, c]]
        jac[2, 2] = 1.0
        return jac
    rates = curvature_rates(q, mode)
    for col in (3, 4):
        still, body_still = STATIONARY[(mode, col)]
        jac[3:5, col] = rates[:, col - 3]
        if body_still:
            continue
        j = still  # the stationary LU's segment is the one whose bending drags {B}
        rate = rates[j - 1, col - 3]
        k = q[2 + j]
        d_body = (body_with_end_fixed(q, j, k + h) - body_with_end_fixed(q, j, k - h)) / (2 * h)
        jac[:3, col] = d_body * rate
    return jac


def random_configurations(rng, n):
    """n configurations: random poses, curvatures uniform within the limits, with 0, 1e-9, small
    values and values just inside +-limit mixed in."""
    qs = []
    specials = [
        0.0,
        LIMIT * (1 - 1e-6),
        -LIMIT * (1 - 1e-6),
        LIMIT * 0.999,
        -LIMIT * 0.999,
        1e-9,
        0.012,
        -0.006,
    ]  # the last two inside the package's series region |kappa L| < 1e-3
    for i in range(n):
        x, y = rng.uniform(-1, 1, 2)
        th = rng.uniform(-math.pi, math.pi)
        k1, k2 = rng.uniform(-LIMIT, LIMIT, 2)
        if i % 3 == 0:
            k1 = specials[(i // 3) % len(specials)]
        if i % 4 == 1:
            k2 = specials[(i // 4) % len(specials)]
        qs.append(np.array([x, y, th, k1, k2]))
    qs[0][3:5] = 0.0
    return qs


@pytest.fixture(scope="session")
def ref():
    """The independent reference model (a module-like namespace)."""
    return types.SimpleNamespace(
        L=L,
        CONNECTOR=CONNECTOR,
        LU_SIDE=LU_SIDE,
        WHEEL_RADIUS=WHEEL_RADIUS,
        WHEEL_THICKNESS=WHEEL_THICKNESS,
        LIMIT=LIMIT,
        CARDIOIDS=CARDIOIDS,
        SIGMA=SIGMA,
        STATIONARY=STATIONARY,
        t=t_,
        n=n_,
        arc_offset=arc_offset,
        end_pose=end_pose,
        geometry=geometry,
        phi_n=phi_n,
        rho_n=rho_n,
        K=K,
        body_with_end_fixed=body_with_end_fixed,
        curvature_rates=curvature_rates,
        reference_jacobian=reference_jacobian,
        random_configurations=random_configurations,
    )
