"""Rigid moves of one fixed shape: holonomic SE(2) motion planned with OMPL.

A rigid 2SR robot moves like an omnidirectional base (paper eq. 1): v_x, v_y and omega in its
body frame {B}, its shape held. For one shape the footprint is one fixed outline in {B}, so a
rigid move is a path in SE(2) for that outline:

    check = ShapeCheck(shape, tree, workspace, params, margin_m=0.005)
    poses = plan_rigid_move(check, pose_from, pose_to, params, region=corridor)

``plan_rigid_move`` tries the straight interpolation first (the move the MPC makes between two
waypoints); where it is blocked, OMPL's RRTConnect plans in ``SE2StateSpace``, first bounded to
``region`` (a corridor around the Voronoi route, when given), then in the whole workspace, each
query bounded by a count of RRTConnect iterations and seeded from the query itself, so the
same query gives the same path in any process at any machine load. The path is shortcut by
OMPL's PathSimplifier. ``push_from_obstacles``
then moves the interior poses of a densified path away from the obstacles (a few steps up the
clearance's finite-difference gradient, each kept only while the moves on both sides still
clear), for the controller's tracking error between waypoints.

The footprint is robot_geometry(...).footprint() of the shape (everything it covers on the
floor), grown by the margin in {B} once; a pose is free when the moved outline touches no
obstacle (an STRtree query) and stays inside the workspace walls.
"""

from __future__ import annotations

import dataclasses as dc
import math
import zlib

import numpy as np
import shapely

from twosr_drake.geometry import robot_geometry, wrap_angle
from twosr_drake.params import Params


def body_radius_m(shape, params: Params) -> float:
    """Largest distance of the footprint of ``shape`` from its body frame origin {B} (m)."""
    outline = robot_geometry(np.r_[0.0, 0.0, 0.0, shape], params.robot).footprint()
    points = np.vstack([np.asarray(g.exterior.coords) for g in getattr(outline, "geoms", [outline])])
    return float(np.linalg.norm(points, axis=1).max())


class ShapeCheck:
    """Is the footprint of one fixed shape free, with a margin, at many poses (vectorized)?

    Args:
        shape: (kappa1, kappa2) held during the moves (1/m).
        tree: shapely STRtree of the un-inflated obstacles, or None.
        workspace: (x_min, y_min, x_max, y_max) of the walls.
        params: robot geometry.
        margin_m: distance every footprint must keep from obstacles and walls.
    """

    def __init__(self, shape, tree, workspace, params: Params, margin_m: float):
        self.shape = tuple(float(k) for k in shape)
        self.tree = tree
        self.workspace = workspace
        self.margin_m = margin_m
        outline = robot_geometry(np.r_[0.0, 0.0, 0.0, self.shape], params.robot).footprint()
        # quad_segs=2: the rounded corners lie inside the true offset by under 0.08 margin;
        # every final waypoint is measured exactly again (execution.footprint_clearances).
        grown = outline.buffer(margin_m, quad_segs=2) if margin_m > 0 else outline
        grown = max(getattr(grown, "geoms", [grown]), key=lambda g: g.area)
        self._outline = np.asarray(grown.exterior.coords)[:-1]
        self.radius_m = float(np.linalg.norm(self._outline, axis=1).max())
        self.calls = 0

    def outlines(self, poses) -> np.ndarray:
        """(m, V, 2) the grown outline moved to each pose."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        ox, oy = self._outline[None, :, 0], self._outline[None, :, 1]
        x = poses[:, 0:1] + c[:, None] * ox - s[:, None] * oy
        y = poses[:, 1:2] + s[:, None] * ox + c[:, None] * oy
        return np.stack([x, y], axis=-1)

    def free(self, poses) -> np.ndarray:
        """(m,) True where the grown footprint touches no obstacle and no wall."""
        self.calls += 1
        pts = self.outlines(poses)
        x0, y0, x1, y1 = self.workspace
        ok = ((pts[..., 0] >= x0) & (pts[..., 0] <= x1)
              & (pts[..., 1] >= y0) & (pts[..., 1] <= y1)).all(axis=1)
        if self.tree is not None and ok.any():
            live = np.flatnonzero(ok)
            hits = self.tree.query(shapely.polygons(pts[live]), predicate="intersects")[0]
            ok[live[hits]] = False
        return ok

    def free_one(self, x: float, y: float, theta: float) -> bool:
        return bool(self.free(np.array([[x, y, theta]]))[0])


def interpolate_poses(pose_from, pose_to, step_m: float, radius_m: float) -> np.ndarray:
    """(m, 3) poses from pose_from (excluded) to pose_to (included), straight in (x, y, theta).

    The heading goes along the wrapped difference, as the rigid MPC turns; steps are so small
    that no point within radius_m of {B} moves more than step_m between two of them.
    """
    a = np.asarray(pose_from, dtype=float)[:3]
    delta = np.asarray(pose_to, dtype=float)[:3] - a
    delta[2] = wrap_angle(delta[2])
    travel = math.hypot(delta[0], delta[1]) + abs(delta[2]) * radius_m
    steps = max(1, int(math.ceil(travel / step_m)))
    poses = a + np.outer(np.arange(1, steps + 1) / steps, delta)
    poses[:, 2] = wrap_angle(poses[:, 2])
    return poses


def path_is_free(check: ShapeCheck, poses, step_m: float) -> bool:
    """True when every straight move between consecutive poses keeps the check's margin."""
    poses = np.asarray(poses, dtype=float)
    dense = [poses[:1]] + [interpolate_poses(a, b, step_m, check.radius_m)
                           for a, b in zip(poses[:-1], poses[1:])]
    return bool(check.free(np.vstack(dense)).all())


def moves_free(check: ShapeCheck, starts, ends, step_m: float) -> np.ndarray:
    """(m,) True where the straight move starts[k] -> ends[k] keeps the check's margin.

    Vectorized over all moves, coarse to fine: every move is checked at 8 step_m first and
    only the ones still free at step_m (a pruning order; the answer is the fine check's).
    """
    starts = np.atleast_2d(np.asarray(starts, dtype=float))
    ends = np.atleast_2d(np.asarray(ends, dtype=float))
    ok = check.free(starts) & check.free(ends)
    for step in (8.0 * step_m, step_m):
        live = np.flatnonzero(ok)
        if not len(live):
            break
        poses = [interpolate_poses(starts[k], ends[k], step, check.radius_m) for k in live]
        counts = np.array([len(p) for p in poses])
        free = check.free(np.vstack(poses))
        ok[live] = np.minimum.reduceat(free, np.cumsum(counts) - counts)
    return ok


def query_seed(base_seed: int, shape, pose_from, pose_to, bounds) -> int:
    """OMPL seed of one rigid-move query: a hash of base_seed and the query (1 .. 2**31 - 1).

    A function of the query alone, so a move planned for one scenario gets the same path in
    any process, after any other queries, whatever order the search asks in (OMPL reads 0 as
    "draw a seed from the clock").
    """
    values = np.round(np.r_[np.asarray(shape, float), np.asarray(pose_from, float)[:3],
                            np.asarray(pose_to, float)[:3], np.asarray(bounds, float)], 9)
    digest = zlib.crc32(values.tobytes(), int(base_seed) & 0xFFFFFFFF)
    return digest % (2**31 - 2) + 1


@dc.dataclass
class RigidQueryStats:
    """Work done by the rigid-move queries of one search (a mutable tally).

    Fields:
        queries: OMPL queries run (a blocked straight move costs one or two).
        iterations: RRTConnect iterations over all of them.
    """

    queries: int = 0
    iterations: int = 0


def _ompl_path(check: ShapeCheck, pose_from, pose_to, bounds, region, iterations: int,
               params: Params, stats: RigidQueryStats | None = None):
    """RRTConnect in SE2StateSpace within bounds (and region), at most ``iterations`` of it;
    simplified (m, 3) or None.

    Reproducible: OMPL's seed generator is reset (query_seed) before this query makes its
    planner, samplers and simplifier, and the query ends after a count of iterations, never
    on the clock; the PathSimplifier then runs to its fixed point (simplifyMax).
    """
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    # OMPL logs an error when the seed is set again after its first draw; setting it anew
    # is what makes each query independent of the ones before, so the log stays quiet.
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(query_seed(params.planning.rigid_ompl_seed, check.shape, pose_from, pose_to,
                              bounds))
    space = ob.SE2StateSpace()
    box = ob.RealVectorBounds(2)
    box.setLow(0, bounds[0])
    box.setLow(1, bounds[1])
    box.setHigh(0, bounds[2])
    box.setHigh(1, bounds[3])
    space.setBounds(box)
    # Distance |dp| + r |dtheta|: how far a point of the body moves, the motion-check metric.
    space.setSubspaceWeight(1, check.radius_m)
    setup = og.SimpleSetup(space)
    prepared = region
    if prepared is not None:
        shapely.prepare(prepared)

        def valid(state) -> bool:
            x, y = state.getX(), state.getY()
            return bool(shapely.contains_xy(prepared, x, y)) and check.free_one(x, y, state.getYaw())
    else:
        def valid(state) -> bool:
            return check.free_one(state.getX(), state.getY(), state.getYaw())

    setup.setStateValidityChecker(valid)
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(
        params.planning.execution_check_step_m / space.getMaximumExtent())
    step = params.planning.execution_check_step_m

    class Motions(ob.MotionValidator):
        """A motion's poses checked in one vectorized call (OMPL's default checks one by one)."""

        def checkMotion(self, a, b, *_):
            poses = interpolate_poses((a.getX(), a.getY(), a.getYaw()),
                                      (b.getX(), b.getY(), b.getYaw()), step, check.radius_m)
            if prepared is not None and not shapely.contains_xy(prepared, poses[-1, 0],
                                                                poses[-1, 1]):
                return False
            return bool(check.free(poses).all())

    motions = Motions(info)
    info.setMotionValidator(motions)
    start, goal = space.allocState(), space.allocState()
    for state, pose in ((start, pose_from), (goal, pose_to)):
        state.setX(float(pose[0]))
        state.setY(float(pose[1]))
        state.setYaw(float(wrap_angle(pose[2])))
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(og.RRTConnect(info))
    done = [0]

    def spent() -> bool:  # RRTConnect asks once per iteration
        done[0] += 1
        return done[0] > iterations

    solved = setup.solve(ob.PlannerTerminationCondition(spent))
    if stats is not None:
        stats.queries += 1
        stats.iterations += min(done[0], iterations)
    if not (solved and setup.haveExactSolutionPath()):
        return None
    path = setup.getSolutionPath()
    og.PathSimplifier(info).simplifyMax(path)
    poses = np.array([[s.getX(), s.getY(), s.getYaw()] for s in
                      (path.getState(i) for i in range(path.getStateCount()))])
    poses[0], poses[-1] = np.asarray(pose_from)[:3], np.asarray(pose_to)[:3]
    return poses


def plan_rigid_move(check: ShapeCheck, pose_from, pose_to, params: Params, region=None,
                    stats: RigidQueryStats | None = None):
    """(m, 3) poses from pose_from to pose_to (both included) carrying check's shape, or None.

    The straight move first; then OMPL RRTConnect within ``region`` (a shapely polygon the body
    frame origin stays in, e.g. a corridor around the Voronoi route) for at most
    rigid_corridor_iterations, then in the whole workspace for rigid_free_iterations. The
    work is tallied in ``stats``.
    """
    plan = params.planning
    a = np.asarray(pose_from, dtype=float)[:3]
    b = np.asarray(pose_to, dtype=float)[:3]
    if not check.free(np.vstack([a, b])).all():
        return None
    step = plan.execution_check_step_m
    if path_is_free(check, [a, b], step):
        return np.vstack([a, b])
    x0, y0, x1, y1 = check.workspace
    tries = []
    if region is not None and plan.rigid_corridor_iterations > 0:
        rx0, ry0, rx1, ry1 = region.bounds
        tries.append(((max(x0, rx0), max(y0, ry0), min(x1, rx1), min(y1, ry1)), region,
                      plan.rigid_corridor_iterations))
    tries.append(((x0, y0, x1, y1), None, plan.rigid_free_iterations))
    for bounds, within, iterations in tries:
        poses = _ompl_path(check, a, b, bounds, within, iterations, params, stats)
        if poses is not None and path_is_free(check, poses, step):
            return poses
    return None


def densify(poses, step_m: float, step_rad: float) -> np.ndarray:
    """The poses with straight interpolations inserted: no step longer than step_m, step_rad."""
    poses = np.asarray(poses, dtype=float)
    out = [poses[:1]]
    for a, b in zip(poses[:-1], poses[1:]):
        delta = b - a
        delta[2] = wrap_angle(delta[2])
        n = max(1, int(math.ceil(max(math.hypot(delta[0], delta[1]) / step_m,
                                     abs(delta[2]) / step_rad))))
        seg = a + np.outer(np.arange(1, n + 1) / n, delta)
        seg[:, 2] = wrap_angle(seg[:, 2])
        out.append(seg)
    return np.vstack(out)


def push_from_obstacles(check: ShapeCheck, poses, clearance, params: Params) -> np.ndarray:
    """Interior poses moved up the clearance gradient while the path stays free.

    Args:
        check: the shape's check (its margin is the one the moves must keep).
        poses: (m, 3) a free path; the first and last poses stay.
        clearance: f((n, 3) poses) -> (n,) footprint clearance of the shape (m).
        params: rigid_push_* of ``planning``.

    Each round evaluates every interior pose displaced by +-h along x, y and (scaled by the
    body radius) theta, steps each by rigid_push_step_m along the clearance's gradient where
    its own clearance is below rigid_push_target_m, and keeps a step only where the moves to
    both neighbours stay free.
    """
    plan = params.planning
    poses = np.array(poses, dtype=float)
    if len(poses) < 3 or plan.rigid_push_rounds < 1:
        return poses
    h = plan.rigid_push_step_m / 2.0
    scale = np.array([1.0, 1.0, 1.0 / check.radius_m])
    offsets = np.vstack([np.eye(3), -np.eye(3)]) * h * scale
    step = plan.execution_check_step_m
    for _ in range(plan.rigid_push_rounds):
        inner = poses[1:-1]
        probes = (inner[:, None, :] + offsets[None]).reshape(-1, 3)
        values = clearance(np.vstack([inner, probes]))
        here, around = values[:len(inner)], values[len(inner):].reshape(len(inner), 6)
        grad = (around[:, :3] - around[:, 3:]) / (2.0 * h)
        norm = np.linalg.norm(grad, axis=1)
        wants = (here < plan.rigid_push_target_m) & (norm > 1e-9)
        if not wants.any():
            break
        moved = poses.copy()
        direction = grad / np.where(norm > 0, norm, 1.0)[:, None]
        moved[1:-1][wants] += plan.rigid_push_step_m * direction[wants] * scale
        moved[:, 2] = wrap_angle(moved[:, 2])
        changed = False
        for i in np.flatnonzero(wants) + 1:
            trial = moved[i]
            if (check.free(trial[None])[0]
                    and path_is_free(check, [poses[i - 1], trial, poses[i + 1]], step)):
                poses[i] = trial
                changed = True
        if not changed:
            break
    return poses
