"""Stage 5 of VMMP: path smoothing and uniform resampling (paper section 4.0.4, eq. 18-19).

A path is read as a chain of straight sections: a new section starts where the direction
leaves the section's first direction by more than ``section_split_deg``.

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
docking steps next to the object).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from scipy.interpolate import CubicSpline

from twosr_drake.params import Params
from twosr_drake.planning.traversable import clearance_threshold
from twosr_drake.planning.voronoi import FreeSpace


@dc.dataclass
class SmoothedPaths:
    """Output of stage 5.

    Fields:
        front, middle, rear: (n, 2) resampled paths, equal counts, uniform spacing each (m).
        smoothed: (front, middle, rear) smoothed paths before resampling.
        changes: name -> (merges accepted, zigzags accepted, changes reverted).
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
    joints = split_sections(points, params.planning.section_split_deg)
    dirs = [points[b] - points[a] for a, b in zip(joints[:-1], joints[1:])]
    beta_max = np.radians(params.planning.merge_angle_deg)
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
        knots = points[joints[first:final + 2]]
        old = points[a:b + 1]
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
    joints = split_sections(points, params.planning.section_split_deg)
    dirs = [points[b] - points[a] for a, b in zip(joints[:-1], joints[1:])]
    limit = np.radians(params.planning.zigzag_angle_deg)
    out, last, j, replaced, reverted = [], 0, 0, 0, 0
    while j + 2 < len(dirs):
        turn1, turn2 = _angle(dirs[j], dirs[j + 1]), _angle(dirs[j + 1], dirs[j + 2])
        if turn1 * turn2 < 0 and abs(abs(turn1) - abs(turn2)) < limit:
            a, b = joints[j], joints[j + 3]
            old = points[a:b + 1]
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
    checker = _Checker(space, clearance_threshold(params), params.planning.voronoi_curve_step_m)
    spacing = params.planning.rear_sample_spacing_m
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
    t = np.clip(np.einsum("ij,ij->i", point - path[:-1], seg)
                / np.maximum(lengths**2, np.finfo(float).tiny), 0.0, 1.0)
    dist = np.linalg.norm(path[:-1] + t[:, None] * seg - point, axis=1)
    i = int(np.argmin(dist))
    return float(np.sum(lengths[:i]) + t[i] * lengths[i])


def _cut(path: np.ndarray, s_cut: float) -> tuple[np.ndarray, np.ndarray]:
    """The polyline split at arc length s_cut; both halves contain the cut point."""
    s = _cumulative(path)
    cut = np.array([np.interp(s_cut, s, path[:, 0]), np.interp(s_cut, s, path[:, 1])])
    inner = s < s_cut
    return (np.vstack([path[inner], cut]), np.vstack([cut, path[~inner & (s > s_cut)]]))


def smooth_paths(front, middle, rear, space: FreeSpace, params: Params,
                 split_index: int | None = None) -> SmoothedPaths:
    """Stage 5: smooth the three paths, then resample them to one count at uniform spacing.

    Sample k of the three input paths belongs to one robot placement. Resampling each path
    uniformly over its whole length would let that correspondence drift wherever the paths
    differ in length (the docking steps do), so with ``split_index`` (the first docking
    sample) each path is cut where that sample lands on its smoothed version and the two parts
    are resampled separately: every part to one shared count, set by the longest of them at
    ``rear_sample_spacing_m``, evenly spaced along each path.
    """
    raw = (np.asarray(front, dtype=float), np.asarray(middle, dtype=float),
           np.asarray(rear, dtype=float))
    smoothed, changes = [], {}
    for name, path in zip(("front", "middle", "rear"), raw):
        p, c = smooth_path(path, space, params)
        smoothed.append(p)
        changes[name] = c
    spacing = params.planning.rear_sample_spacing_m
    if split_index is None or not 0 < split_index < len(raw[1]):
        parts = [[p] for p in smoothed]
    else:
        parts = [list(_cut(p, _arc_position(p, r[split_index]))) if len(p) > 1 else [p, p]
                 for p, r in zip(smoothed, raw)]
    out = [[] for _ in smoothed]
    for j in range(len(parts[0])):
        count = max(2, max(int(np.ceil(_cumulative(part[j])[-1] / spacing)) + 1 for part in parts))
        for i, part in enumerate(parts):
            piece = resample(part[j], count) if len(part[j]) > 1 else np.repeat(part[j], count, 0)
            out[i].append(piece if j == 0 else piece[1:])
    f, m, r = (np.vstack(o) for o in out)
    return SmoothedPaths(front=f, middle=m, rear=r, smoothed=tuple(smoothed), changes=changes)
