"""Stage 5 of VMMP: path smoothing and uniform resampling (paper section 4.0.4, eq. 18-19).

A path is read as a chain of straight sections: a new section starts where the direction
leaves the section's first direction by more than ``planning.route.section_split_deg``.

Phase 1 (eq. 18): runs of consecutive sections whose directions differ by beta < beta_max are
replaced by a clamped cubic spline (scipy) through the section joints, parameterized by chord
length and tangent to the run's first and last sections, so the path stays C1 where it joins
the untouched parts.

Phase 2 (eq. 19): three consecutive sections whose two turns go opposite ways with magnitudes
within Delta beta_max (the paper's |beta_j - beta_j+1| of the unsigned angles; same-sign turns
are a bend, not a zigzag) become one straight section between the outer end points.

Every change is re-checked against the inflated obstacles on a fine discretization and
reverted when it brings the path closer than min(tau, the clearance the replaced part had):
smoothing never pushes a path under tau, nor deeper under it where it already was (the
approach to the object).

Addition, one shared route: the paper smooths S_r, S_m and S_f separately and resamples them
to equal counts (``smooth_paths``). Each smoothed path is then shorter than its raw version by
a different amount, and sample k of the three drifts apart: measured on random arenas, the
rear-to-middle spacing reached 0.153-0.168 m, more than the 0.151 m the robot spans. The
pipeline therefore smooths the one route the three points ride on (``smooth_route``) and
places them on the smoothed route again by eq. 17 (coordination.place_on_route), so every
sample keeps the body's geodesic spacings. The goal body at the route's end is left as it is.

Addition, corner rounding: both phases leave the junction turns of the Voronoi route sharp
(a merge needs beta < beta_max, a zigzag two opposite turns), and a body whose connectors and
LUs are rigid cannot follow a sharp corner (measured fit residuals 23-45 mm on random arenas).
After the two phases the route is simplified (Douglas-Peucker,
``planning.route.corner_simplify_tolerance_m``) to find its corners, and each corner is replaced by
a circular arc of ``planning.route.corner_radius_m`` tangent to both sides, the tangent points at
most halfway along a side shared with another corner (so arcs never overlap). A corner where the arc
breaks the clearance rule above gets the largest smaller radius that keeps it, down to the cable
chain's 1/kappa_max; failing that it stays.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from scipy.interpolate import CubicSpline
from shapely.geometry import LineString

from twosr_drake.params import Params
from twosr_drake.planning.coordination import (
    CoordinatedPaths,
    place_on_route,
    point_at,
)
from twosr_drake.planning.traversable import clearance_threshold
from twosr_drake.planning.voronoi import FreeSpace


@dc.dataclass
class SmoothedPaths:
    """Output of stage 5.

    Fields:
        front, middle, rear: (n, 2) resampled paths, equal counts, uniform spacing each (m).
        smoothed: (front, middle, rear) smoothed paths before resampling (with
            ``smooth_route``: the stretch of the smoothed route each point rides over).
        changes: name -> (merges accepted, zigzags accepted, changes reverted); with
            ``smooth_route`` the one entry "route" -> (merges, zigzags, corners rounded,
            changes reverted).
    """

    front: np.ndarray
    middle: np.ndarray
    rear: np.ndarray
    smoothed: tuple[np.ndarray, np.ndarray, np.ndarray]
    changes: dict


def _cumulative(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _dedupe(points: np.ndarray) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 0])
    return points[keep]


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Signed turn (rad) from direction a to direction b."""
    return float(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))


def split_sections(points: np.ndarray, split_deg: float) -> list[int]:
    """Indices of the section joints, first and last point included."""
    limit = np.radians(split_deg)
    joints, start = [0], 0
    for i in range(1, len(points) - 1):
        if abs(_angle(points[start + 1] - points[start], points[i + 1] - points[i])) > limit:
            joints.append(i)
            start = i
    joints.append(len(points) - 1)
    return joints


def resample(points: np.ndarray, count: int) -> np.ndarray:
    """count points evenly spaced in arc length along a polyline (count, 2)."""
    s = _cumulative(points)
    t = np.linspace(0.0, s[-1], count)
    return np.column_stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])])


def densify(points: np.ndarray, step: float) -> np.ndarray:
    """The polyline resampled so consecutive points are at most step apart."""
    length = _cumulative(points)[-1]
    return resample(points, max(2, int(np.ceil(length / step)) + 1))


class _Checker:
    """Accepts a replacement of points[i:j+1] only if it keeps the clearance rule."""

    def __init__(self, space: FreeSpace, tau: float, step: float):
        self.space, self.tau, self.step = space, tau, step

    def ok(self, old: np.ndarray, new: np.ndarray) -> bool:
        before = float(self.space.clearance(densify(old, self.step)).min())
        after = float(self.space.clearance(densify(new, self.step)).min())
        return after >= min(self.tau, before)


def _merge_phase(points: np.ndarray, params: Params, checker: _Checker, spacing: float):
    joints = split_sections(points, params.planning.route.section_split_deg)
    dirs = [points[b] - points[a] for a, b in zip(joints[:-1], joints[1:])]
    beta_max = np.radians(params.planning.route.merge_angle_deg)
    parallel = [abs(_angle(dirs[j], dirs[j + 1])) < beta_max for j in range(len(dirs) - 1)]
    runs, j = [], 0
    while j < len(parallel):
        if parallel[j]:
            k = j
            while k < len(parallel) and parallel[k]:
                k += 1
            runs.append((j, k))  # sections j..k merge
            j = k
        else:
            j += 1
    out, last, merged, reverted = [], 0, 0, 0
    for first, final in runs:
        a, b = joints[first], joints[final + 1]
        knots = points[joints[first : final + 2]]
        old = points[a : b + 1]
        t = _cumulative(knots)
        start_dir = dirs[first] / np.linalg.norm(dirs[first])
        end_dir = dirs[final] / np.linalg.norm(dirs[final])
        spline = CubicSpline(t, knots, bc_type=((1, start_dir), (1, end_dir)))
        count = max(2, int(np.ceil(t[-1] / spacing)) + 1)
        new = spline(np.linspace(0.0, t[-1], count))
        out.append(points[last:a])
        if checker.ok(old, new):
            out.append(new[:-1])
            merged += 1
        else:
            out.append(old[:-1])
            reverted += 1
        last = b
    out.append(points[last:])
    return _dedupe(np.vstack(out)), merged, reverted


def _zigzag_phase(points: np.ndarray, params: Params, checker: _Checker, spacing: float):
    joints = split_sections(points, params.planning.route.section_split_deg)
    dirs = [points[b] - points[a] for a, b in zip(joints[:-1], joints[1:])]
    limit = np.radians(params.planning.route.zigzag_angle_deg)
    out, last, j, replaced, reverted = [], 0, 0, 0, 0
    while j + 2 < len(dirs):
        turn1, turn2 = _angle(dirs[j], dirs[j + 1]), _angle(dirs[j + 1], dirs[j + 2])
        if turn1 * turn2 < 0 and abs(abs(turn1) - abs(turn2)) < limit:
            a, b = joints[j], joints[j + 3]
            old = points[a : b + 1]
            count = max(2, int(np.ceil(np.linalg.norm(points[b] - points[a]) / spacing)) + 1)
            new = points[a] + np.linspace(0.0, 1.0, count)[:, None] * (points[b] - points[a])
            if checker.ok(old, new):
                out.extend([points[last:a], new[:-1]])
                last = b
                replaced += 1
                j += 3
                continue
            reverted += 1
        j += 1
    out.append(points[last:])
    return _dedupe(np.vstack(out)), replaced, reverted


def smooth_path(points: np.ndarray, space: FreeSpace, params: Params) -> tuple[np.ndarray, tuple]:
    """One path through both phases; returns it and (merges, zigzags, reverted)."""
    checker = _Checker(space, clearance_threshold(params), params.planning.voronoi.curve_step_m)
    spacing = params.planning.route.rear_sample_spacing_m
    path = _dedupe(np.asarray(points, dtype=float))
    if len(path) < 3:
        return path, (0, 0, 0)
    path, merged, rev1 = _merge_phase(path, params, checker, spacing)
    path, zigzags, rev2 = _zigzag_phase(path, params, checker, spacing)
    return path, (merged, zigzags, rev1 + rev2)


def _arc_position(path: np.ndarray, point: np.ndarray) -> float:
    """Arc length (m) along a polyline of its point nearest to point."""
    seg = np.diff(path, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    t = np.clip(
        np.einsum("ij,ij->i", point - path[:-1], seg)
        / np.maximum(lengths**2, np.finfo(float).tiny),
        0.0,
        1.0,
    )
    dist = np.linalg.norm(path[:-1] + t[:, None] * seg - point, axis=1)
    i = int(np.argmin(dist))
    return float(np.sum(lengths[:i]) + t[i] * lengths[i])


def _cut(path: np.ndarray, s_cut: float) -> tuple[np.ndarray, np.ndarray]:
    """The polyline split at arc length s_cut; both halves contain the cut point."""
    s = _cumulative(path)
    cut = np.array([np.interp(s_cut, s, path[:, 0]), np.interp(s_cut, s, path[:, 1])])
    inner = s < s_cut
    return (np.vstack([path[inner], cut]), np.vstack([cut, path[~inner & (s > s_cut)]]))


def smooth_paths(
    front, middle, rear, space: FreeSpace, params: Params, split_index: int | None = None
) -> SmoothedPaths:
    """Stage 5: smooth the three paths, then resample them to one count at uniform spacing.

    Sample k of the three input paths belongs to one robot placement. Resampling each path
    uniformly over its whole length would let that correspondence drift wherever the paths
    differ in length (the docking steps do), so with ``split_index`` (the first docking
    sample) each path is cut where that sample lands on its smoothed version and the two parts
    are resampled separately: every part to one shared count, set by the longest of them at
    ``planning.route.rear_sample_spacing_m``, evenly spaced along each path.
    """
    raw = (
        np.asarray(front, dtype=float),
        np.asarray(middle, dtype=float),
        np.asarray(rear, dtype=float),
    )
    smoothed, changes = [], {}
    for name, path in zip(("front", "middle", "rear"), raw):
        p, c = smooth_path(path, space, params)
        smoothed.append(p)
        changes[name] = c
    spacing = params.planning.route.rear_sample_spacing_m
    if split_index is None or not 0 < split_index < len(raw[1]):
        parts = [[p] for p in smoothed]
    else:
        parts = [
            list(_cut(p, _arc_position(p, r[split_index]))) if len(p) > 1 else [p, p]
            for p, r in zip(smoothed, raw)
        ]
    out: list[list[np.ndarray]] = [[] for _ in smoothed]
    for j in range(len(parts[0])):
        count = max(2, max(int(np.ceil(_cumulative(part[j])[-1] / spacing)) + 1 for part in parts))
        for i, part in enumerate(parts):
            piece = resample(part[j], count) if len(part[j]) > 1 else np.repeat(part[j], count, 0)
            out[i].append(piece if j == 0 else piece[1:])
    f, m, r = (np.vstack(o) for o in out)
    smooth_front, smooth_middle, smooth_rear = smoothed
    return SmoothedPaths(
        front=f,
        middle=m,
        rear=r,
        smoothed=(smooth_front, smooth_middle, smooth_rear),
        changes=changes,
    )


def _turn_arc(
    before: np.ndarray,
    corner: np.ndarray,
    after: np.ndarray,
    radius: float,
    step: float,
    room: tuple[float, float],
) -> np.ndarray | None:
    """Arc (n, 2) of the given radius tangent to both sides of a corner, or None.

    room: the fraction of each side (before, after) the tangent point may use; None when the
    arc needs more.
    """
    d_in, d_out = corner - before, after - corner
    l_in, l_out = float(np.linalg.norm(d_in)), float(np.linalg.norm(d_out))
    u_in, u_out = d_in / l_in, d_out / l_out
    turn = _angle(u_in, u_out)
    reach = radius * np.tan(abs(turn) / 2.0)
    if reach > min(room[0] * l_in, room[1] * l_out):
        return None
    side = np.sign(turn) * np.array([-u_in[1], u_in[0]])  # towards the arc's centre
    centre = corner - reach * u_in + radius * side
    start = np.arctan2(*(corner - reach * u_in - centre)[::-1])
    count = max(2, int(np.ceil(radius * abs(turn) / step)) + 1)
    angles = start + np.linspace(0.0, turn, count)
    return centre + radius * np.column_stack([np.cos(angles), np.sin(angles)])


def round_corners(
    points: np.ndarray, space: FreeSpace, params: Params
) -> tuple[np.ndarray, int, int]:
    """Corner rounding (module notes); returns the path, corners rounded and corners kept."""
    checker = _Checker(space, clearance_threshold(params), params.planning.voronoi.curve_step_m)
    path = _dedupe(np.asarray(points, dtype=float))
    if len(path) < 3:
        return path, 0, 0
    simple = np.asarray(
        LineString(path)
        .simplify(params.planning.route.corner_simplify_tolerance_m, preserve_topology=False)
        .coords
    )
    if len(simple) < 3 or not checker.ok(path, simple):
        return path, 0, 0
    step = params.planning.voronoi.curve_step_m
    r_max, r_min = params.planning.route.corner_radius_m, 1.0 / params.robot.curvature_limit_per_m
    # Geometric steps from planning.route.corner_radius_m down to 1/kappa_max, both included.
    count = max(2, int(np.ceil(np.log(r_max / r_min) / np.log(1.25))) + 1)
    radii = np.geomspace(r_max, r_min, count) if r_max > r_min else np.array([r_max])
    out, rounded, kept = [simple[:1]], 0, 0
    for i in range(1, len(simple) - 1):
        before, corner, after = simple[i - 1], simple[i], simple[i + 1]
        # A side shared with another corner gives each half of it; the first and the last
        # side end at the route's fixed ends, so their corner may use all of it.
        room = (1.0 if i == 1 else 0.5, 1.0 if i == len(simple) - 2 else 0.5)
        old = np.array(
            [corner + room[0] * (before - corner), corner, corner + room[1] * (after - corner)]
        )
        arc = None
        for radius in radii:
            arc = _turn_arc(before, corner, after, radius, step, room)
            if arc is not None and checker.ok(old, np.vstack([old[:1], arc, old[-1:]])):
                break
            arc = None
        if arc is None:
            out.append(corner[None])
            kept += 1
        else:
            out.append(arc)
            rounded += 1
    out.append(simple[-1:])
    return _dedupe(np.vstack(out)), rounded, kept


def smooth_route(coordinated: CoordinatedPaths, space: FreeSpace, params: Params) -> SmoothedPaths:
    """Stage 5 on the shared route (module notes): both phases, corner rounding, eq. 17 again.

    The phases treat the route up to its approach leg (``coordinated.approach_start``), corner
    rounding the route up to the goal body (``coordinated.body_start``); the goal body stays
    exact, so the last sample is still the goal's control points.
    """
    route = coordinated.route
    path, (merged, zigzags, reverted) = smooth_path(
        route[: coordinated.approach_start + 1], space, params
    )
    path = np.vstack([path, route[coordinated.approach_start + 1 : coordinated.body_start + 1]])
    path, rounded, kept = round_corners(path, space, params)
    body = coordinated.route[coordinated.body_start :]
    body_s = (
        coordinated.route_s[coordinated.body_start :] - coordinated.route_s[coordinated.body_start]
    )
    lead_s = _cumulative(path)
    route = np.vstack([path, body[1:]])
    route_s = np.concatenate([lead_s, lead_s[-1] + body_s[1:]])
    rear_end = float(lead_s[-1])
    front, middle, rear = place_on_route(route, route_s, rear_end, params)
    d_mid, d_front = coordinated.spacing_m
    stretches = []
    for ahead in (d_front, d_mid, 0.0):
        inner = (route_s > ahead) & (route_s < rear_end + ahead)
        ends = point_at(route, route_s, np.array([ahead, rear_end + ahead]))
        stretches.append(np.vstack([ends[:1], route[inner], ends[1:]]))
    ahead_front, ahead_middle, ahead_rear = stretches
    return SmoothedPaths(
        front=front,
        middle=middle,
        rear=rear,
        smoothed=(ahead_front, ahead_middle, ahead_rear),
        changes={"route": (merged, zigzags, rounded, reverted + kept)},
    )
