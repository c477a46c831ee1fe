"""VMMP execution stage (added after stage 7): the controller's waypoints, few reshapes.

Paper 5.1 interpolates between the key configurations Q* and hands each waypoint to the Motion
& Morphology controller, whose sequence per waypoint is heat -> shape -> cool (stationary) ->
move. Interpolating the curvature linearly between keys makes every few waypoints a new shape,
and the supervisor softens a segment whenever |kappa* - kappa| > dkappa_min: a key-to-key change
of 28 1/m in steps of 4 1/m costs about seven melt/solidify cycles (50-180 s each). Moving
rigidly between the keys of Q* with one shape per leg is not enough either: on the heart
scenarios most legs between Q*'s keys collide with either key's shape, because the fitted
sequence bends the body continuously through the passage.

This stage, which is not in the paper, plans the execution on the fitted configurations of
stage 6 (all collision-free) as a sequence of **shape blocks**. In each block the robot
carries one shape, taken from one fitted configuration (or the straight start, or the goal)
except on a segment within dkappa_min of its previous curvature, which the supervisor leaves
as it is; it moves rigidly through the fitted poses of consecutive samples (the pose
interpolated between samples at waypoint_step_m / waypoint_step_rad, the rotation about the
body frame {B} as the rigid MPC drives it). Between blocks it reshapes in place at a fitted
pose. Stage 7 stays as the paper has it: its keys Q* are preferred as shape sources and are
the fallback.

A breadth-first search over (reshape sample, carried shape) finds a sequence with the fewest
reshapes: level k holds the best states after k reshapes (the farthest reach first, shapes of
Q*'s keys preferred on ties, execution_beam_width of them), each extended by every shape of the
samples within execution_shape_window of every sample it can reach. Every footprint of a block
and of a reshape is checked with shapely against the un-inflated obstacles and the walls and
must keep execution_clearance_m. A shape within dkappa_min of the carried one is no reshape
(the supervisor would not reshape for it), so it never starts a block. When no sequence
reaches the goal, the stage falls back to the linear interpolation between Q*'s keys and says
so in ExecutionPlan.fallback.

Addition, rigid shortcuts: a rigid robot moves holonomically (v_x, v_y, omega), so carrying
one shape it may also go from fitted sample n straight to a sample up to
execution_skip_samples ahead, the pose interpolated (translation and rotation together, as the
rigid MPC drives it), where the move from n to n + 1 is blocked. Short ones cut the small
bends the fit makes at every sample (heart_4: 2 reshapes where following every sample takes
6). Where that finds no sequence, a second pass allows execution_fallback_skip_samples and
takes reshape shapes from execution_fallback_shape_window samples around: heart_1's sharp
right turn is crossed so. Its fitted sequence bends a little at every sample through the turn,
no single shape follows more than one or two samples, but the straight robot carried from
sample 12 to 26 clears it. The long shortcuts stay a fallback because they leave the fitted
sequence far behind: with them the straight robot crosses heart_2-4 with no reshape at all. Rigid moves are checked at poses spaced by
execution_check_step_m of body motion, end pose first, then coarse, then every pose.

Speed: footprints are built for many configurations at once (footprint_parts) and checked with
shapely 2 array functions against an STRtree of the obstacles built once; every pose/shape
footprint and every move is memoised, and candidate reshapes are pruned by batched
necessary conditions (the shape must fit at the reshape pose and beyond the current reach)
before any move is checked.

The waypoints end on the scenario's goal itself, whose shape is within dkappa_min of the last
carried one, so the controller's arrival there is arrival at the goal.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import shapely

from twosr_drake.geometry import SIGMA, segment_end, wheel_rectangles_local, wrap_angle
from twosr_drake.control.supervisor import Supervisor
from twosr_drake.params import Params
from twosr_drake.planning.keyconfigs import interpolate_key_configurations


@dc.dataclass(frozen=True)
class ShapeBlock:
    """One stretch of the execution carried in one shape.

    Fields:
        start_row, end_row: candidate rows (0 the start, 1..n the fitted samples, n + 1 the
            goal) between which the robot moves rigidly; it reshapes at start_row's pose
            first (not in the first block).
        shape_row: the candidate row whose curvatures the block asks for.
        shape: the curvatures it carries: shape_row's, except on a segment within dkappa_min
            of the previous block's, which the supervisor leaves as it is.
        clearance_m: smallest distance of the block's footprints (its reshape included) to an
            obstacle or a wall.
        rows: the candidate rows whose poses the block visits, start_row first and end_row
            last; consecutive ones more than one apart are a rigid shortcut.
    """

    start_row: int
    end_row: int
    shape_row: int
    shape: np.ndarray
    clearance_m: float
    rows: tuple = ()


@dc.dataclass(frozen=True)
class ExecutionPlan:
    """The waypoints the controller follows, and how they were made.

    Fields:
        waypoints: (w, 5) every waypoint in order, the start first and the goal last.
        blocks: the shape blocks in order (empty when ``fallback``).
        reshape_waypoints: indices w at which waypoint w's shape differs from waypoint w - 1's
            by more than dkappa_min (where the supervisor reshapes; the pose is unchanged there
            unless ``fallback``).
        min_clearance_m: smallest clearance of every checked footprint.
        fallback: True when no block sequence reached the goal and the waypoints are the
            linear interpolation between the key configurations Q*.
    """

    waypoints: np.ndarray
    blocks: list
    reshape_waypoints: list
    min_clearance_m: float
    fallback: bool

    @property
    def reshape_count(self) -> int:
        return len(self.reshape_waypoints)


def _arc_terms(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sin(phi)/phi and (1 - cos(phi))/phi elementwise, with geometry's series near 0."""
    small = np.abs(phi) < 1e-3
    safe = np.where(small, 1.0, phi)
    p2 = phi * phi
    s = np.where(small, 1.0 - p2 / 6.0 + p2 * p2 / 120.0, np.sin(safe) / safe)
    c = np.where(small, phi / 2.0 - phi * p2 / 24.0 + phi * p2 * p2 / 720.0,
                 (1.0 - np.cos(safe)) / safe)
    return s, c


FOOTPRINT_QUADS = 6
"""Quadrilaterals of one footprint in footprint_parts: [head LU, tail LU, head w1, head w2,
tail w1, tail w2]."""


def footprint_parts(configurations, robot, arc_samples: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """Quadrilateral corners (n, 6, 4, 2) and bridge centrelines (n, m, 2) of many configurations.

    The formulas of geometry.robot_geometry (reference_facts section 2), in numpy over all
    configurations: the footprint is the two LU squares, the four wheel rectangles (order
    FOOTPRINT_QUADS) and the centreline buffered by half the bridge width
    (tests/twosr_drake/planning/test_execution.py compares the two).
    """
    q = np.atleast_2d(np.asarray(configurations, dtype=float))
    x, y, th = q[:, 0:1], q[:, 1:2], q[:, 2:3]
    length, side = robot.segment_length_m, robot.lu_side_m
    ell = np.linspace(0.0, length, arc_samples)[None, :]
    ct, st = np.cos(th), np.sin(th)
    square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) * side / 2.0
    wheels = wheel_rectangles_local(robot)
    corners, wheel_corners, arcs, caps = [], [], [], []
    for j, sigma in ((0, -1.0), (1, 1.0)):
        s, c = _arc_terms(sigma * q[:, 3 + j:4 + j] * ell)
        lx, ly = sigma * ell * s, sigma * ell * c
        px, py = x + ct * lx - st * ly, y + st * lx + ct * ly
        arcs.append(np.stack([px, py], axis=-1))
        heading = th[:, 0] + sigma * q[:, 3 + j] * length
        t = np.column_stack([np.cos(heading), np.sin(heading)])
        n = np.column_stack([-t[:, 1], t[:, 0]])
        connector = np.column_stack([px[:, -1], py[:, -1]]) + sigma * robot.connector_length_m * t
        centre = connector + side / 2.0 * (sigma * t - n)
        for local, out in ((square[None], corners), (wheels[2 * j:2 * j + 2], wheel_corners)):
            out.append(centre[:, None, None, :] + local[None, ..., :1] * t[:, None, None, :]
                       + local[None, ..., 1:] * n[:, None, None, :])
        caps.append(connector + sigma * robot.bridge_width_m / 2.0 * t)
    centreline = np.concatenate([caps[0][:, None], arcs[0][:, ::-1], arcs[1][:, 1:],
                                 caps[1][:, None]], axis=1)
    return np.concatenate([*corners, *wheel_corners], axis=1), centreline


def footprint_clearances(configurations, obstacles, workspace, params: Params,
                         cap_m: float | None = None) -> np.ndarray:
    """Distance (m) of each configuration's footprint to the nearest obstacle or wall.

    Vectorized over the configurations (shapely 2 array functions on footprint_parts, 20x
    faster than one robot_geometry footprint each). The bridge counts as its centreline
    buffered with round ends, which contains the footprint's flat-ended bridge, so the value
    is a lower bound of the footprint's distance, below it by under 1 mm (0.9 mm at most on
    500 random configurations near boxes and walls); the LU squares and wheel rectangles are
    exact. The walls are the box ``workspace``: a convex room, so the smallest distance of a
    part to a wall is at one of its vertices.

    Args:
        configurations: (n, 5) configurations.
        obstacles: shapely polygons, un-inflated, or one (prepared) geometry, or None; with
            cap_m a shapely STRtree of the polygons.
        workspace: (x_min, y_min, x_max, y_max) of the walls.
        cap_m: when given, distances are exact up to cap_m and cap_m beyond it: only the
            obstacles within cap_m of a part (an STRtree query) are measured, which keeps the
            cost per footprint flat in the number of obstacles.

    Returns:
        (n,) distances, 0 for a footprint that touches or crosses an obstacle or a wall.
    """
    robot = params.robot
    corners, centreline = footprint_parts(configurations, robot)
    half_w = robot.bridge_width_m / 2.0
    x0, y0, x1, y1 = workspace

    def wall(points):
        return np.minimum.reduce([points[..., 0] - x0, x1 - points[..., 0],
                                  points[..., 1] - y0, y1 - points[..., 1]])

    clearance = np.minimum(wall(corners).min(axis=(1, 2)), wall(centreline).min(axis=1) - half_w)
    if cap_m is not None:
        clearance = np.minimum(clearance, cap_m)
        if obstacles is None:
            return np.maximum(clearance, 0.0)
        quads = corners.shape[0] * corners.shape[1]
        parts = np.concatenate([shapely.polygons(corners.reshape(-1, 4, 2)),
                                shapely.linestrings(centreline)])
        near_part, near_obstacle = obstacles.query(parts, predicate="dwithin",
                                                   distance=cap_m + half_w)
        d = np.full(len(parts), cap_m + half_w)
        np.minimum.at(d, near_part, shapely.distance(parts[near_part],
                                                     obstacles.geometries[near_obstacle]))
        d[:quads] = np.minimum(d[:quads], cap_m)
        return np.maximum(np.minimum.reduce([
            clearance, d[:quads].reshape(corners.shape[:2]).min(axis=1), d[quads:] - half_w]), 0.0)
    union = obstacles
    if isinstance(obstacles, (list, tuple)):
        union = shapely.union_all(obstacles) if obstacles else None
    if union is not None and not union.is_empty:
        quads = corners.shape[0] * corners.shape[1]
        parts = np.concatenate([shapely.polygons(corners.reshape(-1, 4, 2)),
                                shapely.linestrings(centreline)])
        d = shapely.distance(parts, union)
        clearance = np.minimum.reduce([clearance, d[:quads].reshape(corners.shape[:2]).min(axis=1),
                                       d[quads:] - half_w])
    return np.maximum(clearance, 0.0)


def rigid_poses(pose_from, pose_to, params: Params) -> np.ndarray:
    """(m, 3) poses from pose_from (excluded) to pose_to (included) at the waypoint steps.

    m = max(ceil(|dp| / waypoint_step_m), ceil(|dtheta| / waypoint_step_rad)), at least 1;
    the heading goes along the wrapped difference.
    """
    plan = params.planning
    a = np.asarray(pose_from, dtype=float)[:3]
    delta = np.asarray(pose_to, dtype=float)[:3] - a
    delta[2] = wrap_angle(delta[2])
    steps = max(1, int(max(np.ceil(np.hypot(delta[0], delta[1]) / plan.waypoint_step_m),
                           np.ceil(abs(delta[2]) / plan.waypoint_step_rad))))
    poses = a + np.outer(np.arange(1, steps + 1) / steps, delta)
    poses[:, 2] = wrap_angle(poses[:, 2])
    return poses


def end_fixed_configuration(q, segment: int, shape_new, params: Params) -> np.ndarray:
    """q reshaped to shape_new = (kappa1, kappa2) with segment's LU end held still.

    The soft-mode inputs that swing the body bend this way (twosr_drake.kinematics: the far
    LU drags {B} around the still one; in mode 11 both curvatures change so), so {B} and the
    rest of the body swing about the end E_j.
    """
    q = np.asarray(q, dtype=float)
    end, heading = segment_end(q, segment, params.robot)
    moved = q.copy()
    moved[3:5] = shape_new
    moved[2] = heading - SIGMA[segment - 1] * moved[2 + segment] * params.robot.segment_length_m
    moved[:2] = 0.0
    moved[:2] = end - segment_end(moved, segment, params.robot)[0]
    return moved


def reshape_configurations(pose, shape_from, shape_to, params: Params) -> np.ndarray:
    """Configurations the robot may pass through when it reshapes at ``pose``.

    The order is the supervisor's (twosr_drake.control.supervisor): the segments it softens
    first (the one with the larger error, or both in mode 11, checked along the straight line
    in curvature) reach their target, then the rest; each curvature stepped at
    waypoint_step_per_m. A soft segment is bent by two inputs, one with {B} still and one
    swinging {B} about that segment's LU end; the soft MPC holds {B} only as well as its pose
    weights let it, so each step is checked with {B} still and with the last
    execution_reshape_swing fraction of the bend done by a swing about either LU end (about
    the end of a segment that does not bend, the swing is no motion).
    """
    step = params.planning.waypoint_step_per_m
    swing = params.planning.execution_reshape_swing
    a = np.asarray(shape_from, dtype=float)
    b = np.asarray(shape_to, dtype=float)
    pose = np.asarray(pose, dtype=float)[:3]
    first = Supervisor(params.robot, params.control).segments_to_soften(np.r_[pose, a], np.r_[pose, b])
    corner = np.where(first > 0.5, b, a)
    out = []
    for start, end in ((a, corner), (corner, b)):
        n = int(np.ceil(np.abs(end - start).max() / step))
        for i in range(1, n + 1):
            shape = start + (end - start) * (i / n)
            out.append(np.r_[pose, shape])
            still_part = np.r_[pose, start + (1.0 - swing) * (shape - start)]
            for segment in (1, 2):
                out.append(end_fixed_configuration(still_part, segment, shape, params))
    if not out:
        out.append(np.r_[pose, b])
    return np.array(out)


def needs_reshape(shape_from, shape_to, params: Params) -> bool:
    """True when the supervisor would reshape: some segment differs by more than dkappa_min."""
    return bool(np.abs(np.asarray(shape_to) - np.asarray(shape_from)).max()
                > params.control.dkappa_min_per_m)


def supervised_shape(shape_from, shape_to, params: Params) -> np.ndarray:
    """The shape the supervisor leaves when asked for shape_to from shape_from.

    It reshapes only the segments whose error exceeds dkappa_min (and then to within its
    shape tolerance); the others keep their curvature.
    """
    shape_from = np.asarray(shape_from, dtype=float)
    shape_to = np.asarray(shape_to, dtype=float)
    return np.where(np.abs(shape_to - shape_from) > params.control.dkappa_min_per_m,
                    shape_to, shape_from)


_COARSE = 4
"""The execution stage checks every _COARSE**2-th, then every _COARSE-th pose of a rigid move
first (a pruning order, not a tolerance: a move that clears there is checked at every pose)."""


_CHUNK = 32
"""Sample-to-sample moves a reach checks per batch (a batching size, not a tolerance: the
reach is the same for any value; larger batches cut the per-call overhead on long routes)."""


def check_poses(pose_from, pose_to, params: Params, body_radius_m: float) -> np.ndarray:
    """(m, 3) poses from pose_from (excluded) to pose_to (included) at which to check a move.

    The same straight interpolation in (x, y, wrapped theta) as rigid_poses, stepped so that no
    point within body_radius_m of {B} moves more than execution_check_step_m between two of
    them (translation plus the rotation's lever arm).
    """
    a = np.asarray(pose_from, dtype=float)[:3]
    delta = np.asarray(pose_to, dtype=float)[:3] - a
    delta[2] = wrap_angle(delta[2])
    travel = np.hypot(delta[0], delta[1]) + abs(delta[2]) * body_radius_m
    steps = max(1, int(np.ceil(travel / params.planning.execution_check_step_m)))
    poses = a + np.outer(np.arange(1, steps + 1) / steps, delta)
    poses[:, 2] = wrap_angle(poses[:, 2])
    return poses


@dc.dataclass(frozen=True)
class _State:
    """A search state: reshaped at ``row`` into ``shape`` (taken from ``shape_row``).

    ``rows`` are the candidate rows the shape carries the robot to from ``row`` (sorted), the
    farthest of them ``reach``.
    """

    row: int
    shape_row: int
    shape: tuple
    reach: int
    rows: tuple
    clearance_m: float
    parent: object


@dc.dataclass(frozen=True)
class _Reach:
    """Rows reachable rigidly from one row in one shape: row -> (previous row, clearance)."""

    start: int
    came_from: dict

    @property
    def farthest(self) -> int:
        return max(self.came_from)

    def path(self, row: int) -> list:
        """Rows visited from ``start`` to ``row``, both included."""
        out = [row]
        while out[-1] != self.start:
            out.append(self.came_from[out[-1]][0])
        return out[::-1]

    def clearance(self, row: int) -> float:
        """Smallest clearance of the moves from ``start`` to ``row``."""
        return min((self.came_from[r][1] for r in self.path(row)[1:]), default=np.inf)


class _Checker:
    """Memoised clearance queries of one search; shapes are (kappa1, kappa2) tuples.

    Every query is answered by one vectorized footprint_clearances call over all its
    footprints, against an STRtree of the obstacles built once (clearances capped at
    execution_clearance_cap_m); every rigid move (i, j, shape) and every reshape is checked
    once per search.
    """

    def __init__(self, candidates, obstacles, workspace, params: Params):
        self.candidates = candidates
        self.tree = shapely.STRtree(list(obstacles)) if obstacles else None
        self.cap = params.planning.execution_clearance_cap_m
        self.workspace = workspace
        self.params = params
        self.margin = params.planning.execution_clearance_m
        corners, centreline = footprint_parts(np.zeros((1, 5)), params.robot)
        self.body_radius = float(max(np.linalg.norm(corners, axis=-1).max(),
                                     np.linalg.norm(centreline, axis=-1).max()))
        self._moves: dict = {}
        self._screens: dict = {}
        self._static: dict = {}
        self._reaches: dict = {}
        self.skip = params.planning.execution_skip_samples
        self.fallback = False
        self._reshapes: dict = {}
        self.footprints = 0

    def clearance(self, configurations) -> float:
        return float(self.clearances(configurations).min())

    def clearances(self, configurations) -> np.ndarray:
        self.footprints += len(configurations)
        return footprint_clearances(configurations, self.tree, self.workspace, self.params,
                                    cap_m=self.cap)

    def moves(self, shape: tuple, pairs) -> np.ndarray:
        """Clearances of the rigid moves row i -> row j carrying ``shape``, for (i, j) in pairs."""
        return self.many_moves([(shape, i, j) for i, j in pairs])

    def many_moves(self, moves, screen: bool = False) -> np.ndarray:
        """Clearances of rigid moves (shape, i, j), all unknown ones in one vectorized call.

        With ``screen``, only the end pose and the coarse poses are checked: an upper bound
        of the clearance, which prunes moves before the full check (not memoised as a move).
        """
        memo = self._screens if screen else self._moves
        todo = list(dict.fromkeys(m for m in moves if m not in memo and m not in self._moves))
        if todo:
            # The end pose first (memoised, shared by every move ending there), then every
            # _COARSE**2-th and every _COARSE-th pose before it, then every pose, each for the
            # moves still clear (poses checked twice cost a little, and change nothing).
            values = list(self.static([(j, shape) for shape, _, j in todo]))
            poses = [check_poses(self.candidates[i], self.candidates[j], self.params,
                                 self.body_radius)[:-1] for _, i, j in todo]
            picks = [lambda p: p[::-1][_COARSE**2 - 1::_COARSE**2],
                     lambda p: p[::-1][_COARSE - 1::_COARSE], lambda p: p]
            for pick in picks[:2] if screen else picks:
                live = [k for k, v in enumerate(values) if v >= self.margin and len(pick(poses[k]))]
                if live:
                    for k, v in zip(live, self._batch([todo[k][0] for k in live],
                                                      [pick(poses[k]) for k in live])):
                        values[k] = min(values[k], v)
            memo.update(zip(todo, values))
        return np.array([self._moves[m] if m in self._moves else memo[m] for m in moves])

    def _batch(self, shapes, poses) -> list:
        """Smallest clearance per move: shapes[k] carried through the poses[k], one call."""
        counts = [len(p) for p in poses]
        carried = np.repeat(np.array(shapes, dtype=float), counts, axis=0)
        values = self.clearances(np.column_stack([np.vstack(poses), carried]))
        return [float(chunk.min()) for chunk in np.split(values, np.cumsum(counts)[:-1])]

    def static(self, placements) -> np.ndarray:
        """Clearances of the footprints (row, shape): row's pose carrying shape, batched."""
        todo = list(dict.fromkeys(p for p in placements if p not in self._static))
        if todo:
            rows = np.array([r for r, _ in todo])
            values = self.clearances(np.column_stack([self.candidates[rows, :3],
                                                      np.array([s for _, s in todo])]))
            self._static.update(zip(todo, values.tolist()))
        return np.array([self._static[p] for p in placements])

    def reach(self, row: int, shape: tuple) -> _Reach:
        """Rows reachable rigidly from ``row`` carrying ``shape`` (module notes).

        Sample to sample in chunks while the moves clear; where the next sample is blocked
        (with self.skip > 1), a rigid shortcut from the blocked row to the farthest row up to
        skip ahead that clears, the rows whose own pose collides in this shape skipped
        unchecked.
        """
        skip = self.skip
        key = (row, shape, skip)
        if key in self._reaches:
            return self._reaches[key]
        last = len(self.candidates) - 1
        came_from = {row: (row, np.inf)}
        far = row
        while far < last:
            pairs = [(i, i + 1) for i in range(far, min(far + _CHUNK, last))]
            values = self.moves(shape, pairs)
            clear = values >= self.margin
            if clear[0] or skip < 2:
                for (i, j), value, ok in zip(pairs, values, clear):
                    if not ok:
                        break
                    came_from[j] = (i, value)
                    far = j
                if clear[0]:
                    continue
                break
            # Blocked at far -> far + 1: the farthest shortcut from a reached row.
            ahead = np.arange(far + 1, min(far + skip, last) + 1)
            ends = self.static([(int(j), shape) for j in ahead])
            targets = [int(j) for j in ahead[ends >= self.margin]]
            # From the blocked row, the farthest row a shortcut clears (screened first).
            screened = self.many_moves([(shape, far, j) for j in targets], screen=True)
            found = False
            for j in sorted((j for j, v in zip(targets, screened) if v >= self.margin),
                            reverse=True):
                value = float(self.moves(shape, [(far, j)])[0])
                if value >= self.margin:
                    came_from[j] = (far, value)
                    far, found = j, True
                    break
            if not found:
                break
        self._reaches[key] = _Reach(row, came_from)
        return self._reaches[key]

    def reshape(self, row: int, shape_from: tuple, shape_to: tuple) -> float:
        """Clearance of reshaping at row's pose from shape_from to shape_to."""
        key = (row, shape_from, shape_to)
        if key not in self._reshapes:
            self._reshapes[key] = self.clearance(
                reshape_configurations(self.candidates[row], shape_from, shape_to, self.params))
        return self._reshapes[key]


def _search(checker: _Checker, key_rows: set, params: Params):
    """Fewest-reshape block sequence (module docstring); the final state or None."""
    c = checker.candidates
    goal_row = len(c) - 1
    plan = params.planning
    start_shape = tuple(c[0, 3:5])
    first = checker.reach(0, start_shape)
    level = [_State(0, 0, start_shape, first.farthest, tuple(sorted(first.came_from)),
                    first.clearance(first.farthest), None)]
    for _ in range(goal_row + 1):
        for state in level:
            if state.reach == goal_row and not needs_reshape(state.shape, c[goal_row, 3:5], params):
                return state
        # Group the candidate reshapes by (state, shape): the rows it may happen at.
        window = (plan.execution_fallback_shape_window if checker.fallback
                  else plan.execution_shape_window)
        groups = {}
        for state in level:
            for row in state.rows:
                low = max(0, row - window)
                high = min(goal_row, row + window)
                for shape_row in {0, *range(low, high + 1)}:
                    if not needs_reshape(state.shape, c[shape_row, 3:5], params):
                        continue
                    shape = tuple(supervised_shape(state.shape, c[shape_row, 3:5], params))
                    groups.setdefault((id(state), shape), (state, {}))[1].setdefault(
                        row, []).append(shape_row)
        # Pruning before any move is checked, by batched footprint queries of necessary
        # conditions: the shape must fit beyond the state's reach (at the first row it did not
        # reach, or with shortcuts at one of the next execution_skip_samples), and at the
        # reshape row; without shortcuts also at every row from there to beyond the reach.
        skip = checker.skip
        beyond = [[(min(state.reach + k, goal_row), shape) for k in range(1, skip + 1)]
                  for (_, shape), (state, _) in groups.items()]
        fit = checker.static([p for b in beyond for p in b]) >= checker.margin
        alive = [g for g, ok in zip(groups.items(), fit.reshape(len(groups), skip).any(axis=1)) if ok]
        spans = []
        for (_, shape), (state, rows) in alive:
            first = min(rows) if skip < 2 else None
            span = range(first, state.reach + 1) if skip < 2 else sorted(rows)
            spans.append([(r, shape) for r in span])
        fit = iter(checker.static([p for span in spans for p in span]) >= checker.margin)
        wanted = {}
        for ((_, shape), (state, rows)), span in zip(alive, spans):
            ok = {r: bool(next(fit)) for r, _ in span}
            for row, shape_rows in rows.items():
                if ok[row] and (skip >= 2 or all(ok[r] for r in range(row, state.reach + 1))):
                    for shape_row in shape_rows:
                        wanted.setdefault((row, shape), []).append((state, shape_row))
        keys = list(wanted)
        # The moves every key's reach starts with, in one batch: up to the first row beyond
        # its state's reach (or _CHUNK samples with shortcuts).
        ahead = {(row, shape): (min(wanted[(row, shape)][0][0].reach + 1, goal_row)
                                if skip < 2 else min(row + _CHUNK, goal_row)) for row, shape in keys}
        checker.many_moves([(shape, i, i + 1) for (row, shape), end in ahead.items()
                            for i in range(row, end)])
        options = {}
        for row, shape in keys:
            reach = checker.reach(row, shape)
            end = reach.farthest
            for state, shape_row in wanted[(row, shape)]:
                if end > state.reach or (end == goal_row and shape_row == goal_row):
                    options.setdefault((row, shape), []).append(
                        (state, shape_row, end, reach.clearance(end), reach))
        ranked = sorted(options.items(), key=lambda item: (
            -item[1][0][2], item[1][0][1] not in key_rows, item[0][0], -item[1][0][3]))
        level, seen = [], set()
        for (row, shape), parents in ranked:
            # The earliest reshape sample of a (shape, reach) pair leaves the next reshape the
            # most samples to happen at: later ones add nothing.
            if (shape, parents[0][2]) in seen:
                continue
            for parent, shape_row, end, value, reach in parents:
                reshape = checker.reshape(row, parent.shape, shape)
                if reshape >= checker.margin:
                    level.append(_State(row, shape_row, shape, end, tuple(sorted(reach.came_from)),
                                        min(value, reshape), parent))
                    seen.add((shape, end))
                    break
            if len(level) >= plan.execution_beam_width:
                break
        if not level:
            return None
    return None


def plan_execution(configurations, key_indices, start_configuration, goal_configuration,
                   obstacles, workspace, params: Params) -> ExecutionPlan:
    """Waypoints for the controller (module docstring).

    Args:
        configurations: (n, 5) the fitted configurations of stage 6 (collision-free).
        key_indices: rows of ``configurations`` that are Q* after its start (stage 7).
        start_configuration: the robot's start pose; executed in the straight default shape.
        goal_configuration: the scenario's goal [x, y, theta, k1, k2], the last waypoint.
        obstacles: shapely polygons, un-inflated (the manipulandum included).
        workspace: (x_min, y_min, x_max, y_max).
        params: waypoint steps and execution_* from ``planning``; dkappa_min, position and
            angle tolerances from ``control``.
    """
    fitted = np.asarray(configurations, dtype=float)
    if fitted.ndim != 2 or fitted.shape[1] != 5 or len(fitted) == 0:
        raise ValueError(f"configurations must be an (n, 5) array with n >= 1, got {fitted.shape}")
    start = np.r_[np.asarray(start_configuration, dtype=float)[:3], 0.0, 0.0]
    goal = np.asarray(goal_configuration, dtype=float)[:5]
    # Candidate rows in path order: the start, every fitted configuration, the goal.
    candidates = np.vstack([start, fitted, goal])
    key_rows = {0, len(candidates) - 1, *(int(n) + 1 for n in key_indices)}
    checker = _Checker(candidates, obstacles, workspace, params)
    state = _search(checker, key_rows, params)
    if state is None:
        # Second pass with long rigid shortcuts and a wider shape window (module notes).
        checker.skip = params.planning.execution_fallback_skip_samples
        checker.fallback = True
        state = _search(checker, key_rows, params)
    if state is None:
        keys = np.vstack([start, fitted[list(key_indices)], goal])
        waypoints = _distinct_waypoints(interpolate_key_configurations(keys, params=params), params)
        return ExecutionPlan(waypoints=waypoints, blocks=[], reshape_waypoints=_reshape_rows(
            waypoints, params), min_clearance_m=checker.clearance(waypoints), fallback=True)
    chain = []
    while state is not None:
        chain.append(state)
        state = state.parent
    chain.reverse()
    ends = [s.row for s in chain[1:]] + [len(candidates) - 1]
    blocks = []
    for s, end in zip(chain, ends):
        reach = checker.reach(s.row, s.shape)
        blocks.append(ShapeBlock(s.row, end, s.shape_row, np.array(s.shape),
                                 min(s.clearance_m, reach.clearance(end)),
                                 tuple(reach.path(end))))
    rows = [start]
    for block in blocks:
        shape = block.shape
        rows.append(np.r_[candidates[block.start_row, :3], shape])
        for a, b in zip(block.rows[:-1], block.rows[1:]):
            for pose in rigid_poses(candidates[a], candidates[b], params):
                rows.append(np.r_[pose, shape])
    rows.append(goal)
    waypoints = _distinct_waypoints(np.array(rows), params)
    return ExecutionPlan(waypoints=waypoints, blocks=blocks,
                         reshape_waypoints=_reshape_rows(waypoints, params),
                         min_clearance_m=min(b.clearance_m for b in blocks), fallback=False)


def _reshape_rows(waypoints, params: Params) -> list:
    return [w for w in range(1, len(waypoints))
            if needs_reshape(waypoints[w - 1, 3:5], waypoints[w, 3:5], params)]


def _distinct_waypoints(waypoints, params: Params) -> np.ndarray:
    """Drop waypoints the controller would count as reached at the previous one.

    The trajectory source advances on a rising target_reached, so a waypoint within the
    arrival tolerances (position, angle, dkappa_min) of the previous one would never be
    reached anew. The last waypoint, the goal, replaces such a predecessor instead.
    """
    c = params.control

    def apart(a, b) -> bool:
        return bool(np.hypot(*(b[:2] - a[:2])) > c.position_tolerance_m
                    or abs(wrap_angle(b[2] - a[2])) > c.angle_tolerance_rad
                    or needs_reshape(a[3:5], b[3:5], params))

    kept = [waypoints[0]]
    for w, q in enumerate(waypoints[1:], start=1):
        if apart(kept[-1], q):
            kept.append(q)
        elif w == len(waypoints) - 1 and len(kept) > 1:
            kept[-1] = q
    return np.array(kept)
