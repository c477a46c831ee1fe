"""VMMP stage 7: key configurations of a fitted configuration sequence (paper 4.0.6, eq. 21-23).

A robot cannot follow a continuous shape change precisely, so the fitted sequence is reduced to
a few key configurations that the Motion & Morphology controller reaches one after the other:

1. curvature extrema (eq. 21): local peaks and valleys of kappa_j(n) with |kappa_j| > eta whose
   topographic prominence exceeds the supervisor's dkappa_min (a minor extremum, one the
   curvature leaves by less than that on its lower side, is a shape change the supervisor
   would not make);
2. flat regions (eq. 22): runs of at least planning.key.flat_min_samples samples over which
   |dkappa_j/dn| < epsilon at every sample (so their mean is below epsilon too); both ends of a
   run are kept, where the constant shape must be reached and where it is left;
3. spatial extrema: argmin and argmax of x and of y;
4. the final configuration;

then a proximity filter (eq. 23) walks the candidates in path order and drops one whose body
frame position p = [x_b, y_b] lies within d_min of the last kept configuration's, and one that is
no shape change (every curvature within dkappa_min of the last kept one's) unless it is a spatial
extremum or the final configuration. The fitted sequence moves along its route at every sample
(one per planning.route.rear_sample_spacing_m), so a shape change never happens in place there and the
position distance of eq. 23 loses none. The final configuration is always kept (it replaces the
last kept one when they are too close).

Minor extrema: eta (planning.key.curvature_eta_per_m) and d_min (planning.key.min_distance_m) are the paper's
filter parameters, tuned together on generated fields of the real kind (fields.real_field,
TUNING_SEEDS 1000-1039 x both start headings, checked on 1040-1079) for the paper's 4-5 key
configurations (Fig. 6): with eta = 15 1/m and d_min = 0.15 m, 79 % (73 % on the check seeds)
of the fields get 4-6 keys, against 43 % (33 %) with the former eta = 5 1/m and d_min = 0.08 m
in a control-point metric (benchmarks/README.md, "Key configurations Q*"). A curvature extremum
below 15 1/m (three quarters of kappa_max) is a bend the body takes on the way, not a shape to
stop for.

The key sequence starts with the start pose in the default straight shape (paper 5.1).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from scipy.signal import find_peaks

from twosr_drake.geometry import wrap_angle
from twosr_drake.params import Params


@dc.dataclass(frozen=True)
class KeyConfigResult:
    """Key configurations Q* of a fitted sequence.

    Fields:
        indices: samples of the fitted sequence kept, increasing, the last one n - 1.
        configurations: (len(indices) + 1, 5): row 0 is the start pose with the default
            straight shape (kappa = 0), row i + 1 is the fitted configuration indices[i].
        reasons: why each row is there, one string per row ("start", "curvature extremum",
            "flat region", "spatial extremum", "final"; joined with "+" when several apply).
    """

    indices: list[int]
    configurations: np.ndarray
    reasons: list[str]


def curvature_extrema(kappa, eta: float, prominence: float = 0.0) -> list[int]:
    """Local peaks and valleys of a sampled curvature profile with |kappa| > eta (eq. 21).

    A run of equal values counts as one sample at its middle, so a flat-topped peak is found
    once; the profile's two ends are not extrema (no sign change of dkappa/dn is seen there).
    With ``prominence`` > 0 only extrema at least that prominent count
    (scipy.signal.find_peaks on kappa and on -kappa).
    """
    kappa = np.asarray(kappa, dtype=float)
    if len(kappa) < 3:
        return []
    found = [
        n
        for sign in (1.0, -1.0)
        for n in find_peaks(sign * kappa, prominence=prominence if prominence > 0 else None)[0]
    ]
    return sorted(int(n) for n in found if abs(kappa[n]) > eta)


def flat_regions(kappa, epsilon: float, min_samples: int) -> list[tuple[int, int]]:
    """Runs [first, last] (inclusive) of >= min_samples samples with |dkappa/dn| < epsilon (eq. 22)."""
    kappa = np.asarray(kappa, dtype=float)
    flat = np.abs(np.diff(kappa)) < epsilon  # flat[n]: the step from n to n + 1
    regions, n = [], 0
    while n < len(flat):
        if not flat[n]:
            n += 1
            continue
        first = n
        while n < len(flat) and flat[n]:
            n += 1
        if n - first + 1 >= min_samples:  # n - first flat steps join n - first + 1 samples
            regions.append((first, n))
    return regions


def position_distance(qa, qb) -> float:
    """||p_a - p_b||, the distance of the body frame origins (m): eq. 23's metric."""
    return float(np.hypot(qa[0] - qb[0], qa[1] - qb[1]))


def key_configurations(configurations, *, params: Params, start_configuration) -> KeyConfigResult:
    """Select the key configurations Q* of a fitted sequence (eq. 21-23).

    Args:
        configurations: (n, 5) fitted configurations [x, y, theta, k1, k2] in path order.
        params: eta, epsilon, flat-region length and d_min from params.planning; the
            supervisor's dkappa_min from params.control.
        start_configuration: the robot's start pose [x, y, theta, ...]; its curvatures are
            replaced by the default straight shape.

    Returns:
        KeyConfigResult, see its fields.
    """
    q = np.asarray(configurations, dtype=float)
    if q.ndim != 2 or q.shape[1] != 5 or len(q) == 0:
        raise ValueError(f"configurations must be an (n, 5) array with n >= 1, got {q.shape}")
    plan = params.planning
    start = np.array(start_configuration, dtype=float)[:5].copy()
    start[3:5] = 0.0

    why: dict[int, set[str]] = {}

    def add(index: int, reason: str) -> None:
        why.setdefault(int(index), set()).add(reason)

    for j in (3, 4):
        for n in curvature_extrema(
            q[:, j], plan.key.curvature_eta_per_m, params.control.dkappa_min_per_m
        ):
            add(n, "curvature extremum")
        for first, last in flat_regions(
            q[:, j], plan.key.flat_epsilon_per_m, plan.key.flat_min_samples
        ):
            add(first, "flat region")
            add(last, "flat region")
    for axis in (0, 1):
        add(int(np.argmin(q[:, axis])), "spatial extremum")
        add(int(np.argmax(q[:, axis])), "spatial extremum")
    final = len(q) - 1
    add(final, "final")

    kept: list[int] = []
    previous = start
    for n in sorted(why):
        if n == final:
            # The goal must be reached: it replaces a kept configuration it is too close to.
            if kept and position_distance(previous, q[n]) <= plan.key.min_distance_m:
                why[n] |= why[kept.pop()]
            kept.append(n)
        elif position_distance(previous, q[n]) > plan.key.min_distance_m and (
            "spatial extremum" in why[n]
            or np.abs(q[n, 3:5] - previous[3:5]).max() > params.control.dkappa_min_per_m
        ):
            kept.append(n)
            previous = q[n]
    reasons = ["start"] + ["+".join(sorted(why[n])) for n in kept]
    return KeyConfigResult(
        indices=kept, configurations=np.vstack([start, q[kept]]), reasons=reasons
    )


def interpolate_key_configurations(key_configurations, *, params: Params) -> np.ndarray:
    """Waypoints: the key configurations with interpolated ones between them (paper 5.1).

    Consecutive keys a, b get m - 1 configurations in between, linear in q with the heading
    along the wrapped difference, where m = max(ceil(|dp| / planning.waypoint.step_m),
    ceil(|dtheta| / planning.waypoint.step_rad), ceil(max_j |dkappa_j| / planning.waypoint.step_per_m)). Keys
    that coincide are kept once. Returns (w, 5), headings wrapped to [-pi, pi).
    """
    keys = np.asarray(key_configurations, dtype=float)
    if keys.ndim != 2 or keys.shape[1] != 5 or len(keys) == 0:
        raise ValueError(f"key configurations must be a (k, 5) array with k >= 1, got {keys.shape}")
    plan = params.planning
    waypoints = [keys[0]]
    for a, b in zip(keys[:-1], keys[1:]):
        delta = b - a
        delta[2] = wrap_angle(delta[2])
        steps = int(
            max(
                np.ceil(np.hypot(delta[0], delta[1]) / plan.waypoint.step_m),
                np.ceil(abs(delta[2]) / plan.waypoint.step_rad),
                np.ceil(np.abs(delta[3:5]).max() / plan.waypoint.step_per_m),
            )
        )
        for i in range(1, steps + 1):
            waypoints.append(a + delta * (i / steps))
    out = np.array(waypoints)
    out[:, 2] = wrap_angle(out[:, 2])
    return out
