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

The waypoints end on the scenario's goal itself, whose shape is within dkappa_min of the last
carried one, so the controller's arrival there is arrival at the goal.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import shapely

from twosr_drake.geometry import SIGMA, robot_geometry, segment_end, wrap_angle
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
    """

    start_row: int
    end_row: int
    shape_row: int
    shape: np.ndarray
    clearance_m: float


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


def footprint_clearances(configurations, obstacles, workspace, params: Params) -> np.ndarray:
    """Distance (m) of each configuration's footprint to the nearest obstacle or wall.

    Args:
        configurations: (n, 5) configurations.
        obstacles: shapely polygons, un-inflated.
        workspace: (x_min, y_min, x_max, y_max) of the walls.

    Returns:
        (n,) distances, 0 for a footprint that touches or crosses an obstacle or a wall.
    """
    footprints = np.array([robot_geometry(q, params.robot).footprint() for q in configurations])
    room = shapely.box(*workspace)
    clearance = np.where(shapely.within(footprints, room),
                         shapely.distance(footprints, room.exterior), 0.0)
    if obstacles:
        clearance = np.minimum(clearance, shapely.distance(footprints, shapely.union_all(obstacles)))
    return clearance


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


@dc.dataclass(frozen=True)
class _State:
    """A search state: reshaped at ``row`` into ``shape`` (taken from ``shape_row``)."""

    row: int
    shape_row: int
    shape: tuple
    reach: int
    clearance_m: float
    parent: object


class _Checker:
    """Memoised clearance queries of one search; shapes are (kappa1, kappa2) tuples."""

    def __init__(self, candidates, obstacles, workspace, params: Params):
        self.candidates = candidates
        self.obstacles = obstacles
        self.workspace = workspace
        self.params = params
        self.margin = params.planning.execution_clearance_m
        self._steps: dict = {}
        self._reaches: dict = {}
        self._reshapes: dict = {}

    def clearance(self, configurations) -> float:
        return float(footprint_clearances(configurations, self.obstacles, self.workspace,
                                          self.params).min())

    def step(self, shape: tuple, row: int) -> float:
        """Clearance of the rigid move from row - 1 to row carrying ``shape``."""
        key = (shape, row)
        if key not in self._steps:
            poses = rigid_poses(self.candidates[row - 1], self.candidates[row], self.params)
            self._steps[key] = self.clearance(np.column_stack([poses, np.tile(shape, (len(poses), 1))]))
        return self._steps[key]

    def reach(self, row: int, shape: tuple) -> tuple[int, float]:
        """Farthest row reachable rigidly from ``row`` carrying ``shape``, and the clearance."""
        key = (row, shape)
        if key not in self._reaches:
            end, worst = row, np.inf
            while end + 1 < len(self.candidates):
                value = self.step(shape, end + 1)
                if value < self.margin:
                    break
                end, worst = end + 1, min(worst, value)
            self._reaches[key] = (end, worst)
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
    reach, worst = checker.reach(0, start_shape)
    level = [_State(0, 0, start_shape, reach, worst, None)]
    for _ in range(goal_row + 1):
        for state in level:
            if state.reach == goal_row and not needs_reshape(state.shape, c[goal_row, 3:5], params):
                return state
        options = {}
        for state in level:
            for row in range(state.row, state.reach + 1):
                low = max(0, row - plan.execution_shape_window)
                high = min(goal_row, row + plan.execution_shape_window)
                for shape_row in {0, *range(low, high + 1)}:
                    if not needs_reshape(state.shape, c[shape_row, 3:5], params):
                        continue
                    shape = tuple(supervised_shape(state.shape, c[shape_row, 3:5], params))
                    end, value = checker.reach(row, shape)
                    if end > state.reach or (end == goal_row and shape_row == goal_row):
                        options.setdefault((row, shape), []).append((state, shape_row, end, value))
        ranked = sorted(options.items(), key=lambda item: (
            -item[1][0][2], item[1][0][1] not in key_rows, item[0][0], -item[1][0][3]))
        level, seen = [], set()
        for (row, shape), parents in ranked:
            # The earliest reshape sample of a (shape, reach) pair leaves the next reshape the
            # most samples to happen at: later ones add nothing.
            if (shape, parents[0][2]) in seen:
                continue
            for parent, shape_row, end, value in parents:
                reshape = checker.reshape(row, parent.shape, shape)
                if reshape >= checker.margin:
                    level.append(_State(row, shape_row, shape, end, min(value, reshape), parent))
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
    blocks = [ShapeBlock(s.row, end, s.shape_row, np.array(s.shape), s.clearance_m)
              for s, end in zip(chain, ends)]
    rows = [start]
    for block in blocks:
        shape = block.shape
        rows.append(np.r_[candidates[block.start_row, :3], shape])
        for row in range(block.start_row + 1, block.end_row + 1):
            for pose in rigid_poses(candidates[row - 1], candidates[row], params):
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
