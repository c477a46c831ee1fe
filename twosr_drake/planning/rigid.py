"""Rigid moves of one fixed shape: holonomic SE(2) motion planned with OMPL.

A rigid 2SR robot moves like an omnidirectional base (paper eq. 1): v_x, v_y and omega in its
body frame {B}, its shape held. For one shape the footprint is one fixed outline in {B}, so a
rigid move is a path in SE(2) for that outline:

    check = ShapeCheck(shape, tree, workspace, params, margin_m=0.005)
    poses = RigidMove(check, pose_from, pose_to, params, region=corridor).plan(iterations)

``RigidMove.plan`` tries the straight interpolation first
(the move the MPC makes between two waypoints), then a turn in place and a slide; where those
are blocked, OMPL's RRTConnect plans in ``SE2StateSpace``, first bounded to ``region`` (a
corridor around the Voronoi route, when given), then in the whole workspace, each query
bounded by a count of RRTConnect iterations and seeded from the query itself, so the same
query gives the same path in any process at any machine load (a RigidMove asked again resumes
its whole-workspace query). The path is shortcut by OMPL's PathSimplifier. ``push_from_obstacles``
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


class ShapeCheck:
    """Is the footprint of one fixed shape free, with a margin, at many poses (vectorized)?

    Args:
        shape: (kappa1, kappa2) held during the moves (1/m).
        tree: shapely STRtree of the un-inflated obstacles, or None.
        workspace: (x_min, y_min, x_max, y_max) of the walls.
        params: robot geometry.
        margin_m: distance every footprint must keep from obstacles and walls.
    """

    CORNER_FACTOR = math.cos(math.pi / 8.0)
    """A free pose's footprint keeps at least this times margin_m: the grown outline's round
    corners are chords of 45 degrees (quad_segs=2), cos(22.5 deg) of the margin from it."""

    def __init__(self, shape, tree, workspace, params: Params, margin_m: float):
        self.shape = tuple(float(k) for k in shape)
        self.tree = tree
        self.workspace = workspace
        self.margin_m = margin_m
        outline = robot_geometry(np.r_[0.0, 0.0, 0.0, self.shape], params.robot).footprint()
        # quad_segs=2: the rounded corners lie inside the true offset by under 0.08 margin (a
        # free pose keeps CORNER_FACTOR x margin_m); every final waypoint is measured exactly
        # again (execution.footprint_clearances).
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
        ok = (
            (pts[..., 0] >= x0) & (pts[..., 0] <= x1) & (pts[..., 1] >= y0) & (pts[..., 1] <= y1)
        ).all(axis=1)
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
    dense = [poses[:1]] + [
        interpolate_poses(a, b, step_m, check.radius_m) for a, b in zip(poses[:-1], poses[1:])
    ]
    return bool(check.free(np.vstack(dense)).all())


def moves_free(check: ShapeCheck, starts, ends, step_m: float) -> np.ndarray:
    """(m,) True where the straight move starts[k] -> ends[k] keeps the check's margin.

    Vectorized over all moves, coarse to fine: every move is checked at 32 and 8 step_m first
    and only the ones still free at step_m (a pruning order; the answer is the fine check's:
    among clutter most long moves are blocked, and a coarse pose finds that).
    """
    starts = np.atleast_2d(np.asarray(starts, dtype=float))
    ends = np.atleast_2d(np.asarray(ends, dtype=float))
    ok = check.free(starts) & check.free(ends)
    for step in (32.0 * step_m, 8.0 * step_m, step_m):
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
    values = np.round(
        np.r_[
            np.asarray(shape, float),
            np.asarray(pose_from, float)[:3],
            np.asarray(pose_to, float)[:3],
            np.asarray(bounds, float),
        ],
        9,
    )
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


class _OmplQuery:
    """RRTConnect in SE2StateSpace for one move within bounds (and region), resumable.

    Reproducible: OMPL's seed generator is reset (query_seed) before this query makes its
    planner and samplers, and again before its simplifier; each run ends after a count of
    iterations, never on the clock, and a later run continues the same two trees (OMPL keeps
    them between solves) with the same random stream.
    """

    def __init__(self, check: ShapeCheck, pose_from, pose_to, bounds, region, params: Params):
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou

        self._ob, self._og, self._ou = ob, og, ou
        self.check = check
        self.pose_from = np.asarray(pose_from, dtype=float)[:3]
        self.pose_to = np.asarray(pose_to, dtype=float)[:3]
        self.seed = query_seed(
            params.planning.rigid.ompl_seed, check.shape, pose_from, pose_to, bounds
        )
        # OMPL logs an error when the seed is set again after its first draw; setting it
        # anew is what makes each query independent of the ones before, so the log stays quiet.
        ou.setLogLevel(ou.LOG_NONE)
        ou.RNG.setSeed(self.seed)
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
                return bool(shapely.contains_xy(prepared, x, y)) and check.free_one(
                    x, y, state.getYaw()
                )
        else:

            def valid(state) -> bool:
                return check.free_one(state.getX(), state.getY(), state.getYaw())

        setup.setStateValidityChecker(valid)
        info = setup.getSpaceInformation()
        step = params.planning.execution.check_step_m
        info.setStateValidityCheckingResolution(step / space.getMaximumExtent())

        class Motions(ob.MotionValidator):
            """A motion's poses checked in vectorized calls, every fourth pose first (most
            motions that collide are caught at a quarter of the cost)."""

            def checkMotion(self, a, b, *_):
                poses = interpolate_poses(
                    (a.getX(), a.getY(), a.getYaw()),
                    (b.getX(), b.getY(), b.getYaw()),
                    step,
                    check.radius_m,
                )
                if prepared is not None and not shapely.contains_xy(
                    prepared, poses[-1, 0], poses[-1, 1]
                ):
                    return False
                coarse = np.zeros(len(poses), dtype=bool)
                coarse[3::4] = True
                coarse[-1] = True
                return bool(check.free(poses[coarse]).all() and check.free(poses[~coarse]).all())

        self._motions = Motions(info)  # kept: OMPL holds it by reference
        info.setMotionValidator(self._motions)
        start, goal = space.allocState(), space.allocState()
        for state, pose in ((start, self.pose_from), (goal, self.pose_to)):
            state.setX(float(pose[0]))
            state.setY(float(pose[1]))
            state.setYaw(float(wrap_angle(pose[2])))
        setup.setStartAndGoalStates(start, goal)
        planner = og.RRTConnect(info)
        planner.setRange(params.planning.rigid.ompl_range_m)
        setup.setPlanner(planner)
        setup.setup()
        self._space, self._setup, self._info = space, setup, info
        self.spent = 0

    def run(self, iterations: int, stats: RigidQueryStats | None = None):
        """Up to ``iterations`` more RRTConnect iterations; the simplified (m, 3) path or None."""
        done = [0]

        def spent() -> bool:  # RRTConnect asks once per iteration
            done[0] += 1
            return done[0] > iterations

        solved = self._setup.solve(self._ob.PlannerTerminationCondition(spent))
        used = min(done[0], iterations)
        self.spent += used
        if stats is not None:
            stats.iterations += used
        if not (solved and self._setup.haveExactSolutionPath()):
            return None
        path = self._setup.getSolutionPath()
        self._ou.RNG.setSeed(self.seed)
        self._og.PathSimplifier(self._info).simplifyMax(path)
        poses = np.array(
            [
                [s.getX(), s.getY(), s.getYaw()]
                for s in (path.getState(i) for i in range(path.getStateCount()))
            ]
        )
        poses[0], poses[-1] = self.pose_from, self.pose_to
        return poses


class RigidMove:
    """A rigid move of one shape from pose_from to pose_to, planned as far as asked.

    ``plan(iterations)`` tries, cheapest first: the straight move; a turn in place at one end
    and a slide (the two orders); OMPL RRTConnect within ``region`` (a shapely polygon the
    body frame origin stays in, e.g. a corridor around the Voronoi route) for
    planning.rigid.corridor_iterations; then RRTConnect in the whole workspace for ``iterations``.
    A move not found can be asked again: the whole-workspace query resumes where it
    stopped. ``poses`` is the (m, 3) path once found (both ends included); ``impossible`` is
    True when an end pose itself collides.
    """

    def __init__(self, check: ShapeCheck, pose_from, pose_to, params: Params, region=None):
        self.check = check
        self.params = params
        self.region = region
        self.pose_from = np.asarray(pose_from, dtype=float)[:3]
        self.pose_to = np.asarray(pose_to, dtype=float)[:3]
        self.poses = None
        self.impossible = not check.free(np.vstack([self.pose_from, self.pose_to])).all()
        self.attempts = 0
        self._free_query: _OmplQuery | None = None

    def _cheap(self):
        a, b = self.pose_from, self.pose_to
        candidates = [
            np.vstack([a, b]),
            np.vstack([a, [a[0], a[1], b[2]], b]),  # turn, then slide
            np.vstack([a, [b[0], b[1], a[2]], b]),
        ]  # slide, then turn
        starts = np.vstack([c[:-1] for c in candidates])
        ends = np.vstack([c[1:] for c in candidates])
        free = moves_free(self.check, starts, ends, self.params.planning.execution.check_step_m)
        k = 0
        for c in candidates:
            if free[k : k + len(c) - 1].all():
                return c
            k += len(c) - 1
        return None

    def plan(self, iterations: int, stats: RigidQueryStats | None = None):
        """The path, planning with up to ``iterations`` more whole-workspace iterations."""
        if self.poses is not None or self.impossible:
            return self.poses
        plan = self.params.planning
        step = plan.execution.check_step_m
        self.attempts += 1
        if self.attempts == 1:
            self.poses = self._cheap()
            if self.poses is not None:
                return self.poses
            if self.region is not None and plan.rigid.corridor_iterations > 0:
                x0, y0, x1, y1 = self.check.workspace
                rx0, ry0, rx1, ry1 = self.region.bounds
                bounds = (max(x0, rx0), max(y0, ry0), min(x1, rx1), min(y1, ry1))
                if bounds[0] < bounds[2] and bounds[1] < bounds[3]:
                    if stats is not None:
                        stats.queries += 1
                    poses = _OmplQuery(
                        self.check, self.pose_from, self.pose_to, bounds, self.region, self.params
                    ).run(plan.rigid.corridor_iterations, stats)
                    if poses is not None and path_is_free(self.check, poses, step):
                        self.poses = poses
                        return poses
        if self._free_query is None:
            if stats is not None:
                stats.queries += 1
            self._free_query = _OmplQuery(
                self.check, self.pose_from, self.pose_to, self.check.workspace, None, self.params
            )
        poses = self._free_query.run(iterations, stats)
        if poses is not None and path_is_free(self.check, poses, step):
            self.poses = poses
        return self.poses


def densify(poses, step_m: float, step_rad: float) -> np.ndarray:
    """The poses with straight interpolations inserted: no step longer than step_m, step_rad."""
    poses = np.asarray(poses, dtype=float)
    out = [poses[:1]]
    for a, b in zip(poses[:-1], poses[1:]):
        delta = b - a
        delta[2] = wrap_angle(delta[2])
        n = max(
            1,
            int(math.ceil(max(math.hypot(delta[0], delta[1]) / step_m, abs(delta[2]) / step_rad))),
        )
        seg = a + np.outer(np.arange(1, n + 1) / n, delta)
        seg[:, 2] = wrap_angle(seg[:, 2])
        out.append(seg)
    return np.vstack(out)


def push_from_obstacles(
    check: ShapeCheck, poses, clearance, params: Params, target_m: float | None = None
) -> np.ndarray:
    """Interior poses moved up the clearance gradient while the path stays free.

    Args:
        check: the shape's check (its margin is the one the moves must keep).
        poses: (m, 3) a free path; the first and last poses stay.
        clearance: f((n, 3) poses) -> (n,) footprint clearance of the shape (m).
        params: rigid_push_* of ``planning``.

    Each round evaluates every interior pose displaced by +-h along x, y and (scaled by the
    body radius) theta, steps each by planning.rigid.push_step_m along the clearance's gradient
    where its own clearance is below target_m (default planning.rigid.push_target_m; the mode-graph
    search asks for the plan's margin plus it, modegraph._assemble), and keeps a step only where the
    moves to both neighbours stay free.
    """
    plan = params.planning
    poses = np.array(poses, dtype=float)
    if len(poses) < 3 or plan.rigid.push_rounds < 1:
        return poses
    target = plan.rigid.push_target_m if target_m is None else target_m
    h = plan.rigid.push_step_m / 2.0
    scale = np.array([1.0, 1.0, 1.0 / check.radius_m])
    offsets = np.vstack([np.eye(3), -np.eye(3)]) * h * scale
    step = plan.execution.check_step_m
    for _ in range(plan.rigid.push_rounds):
        inner = poses[1:-1]
        probes = (inner[:, None, :] + offsets[None]).reshape(-1, 3)
        values = clearance(np.vstack([inner, probes]))
        here, around = values[: len(inner)], values[len(inner) :].reshape(len(inner), 6)
        grad = (around[:, :3] - around[:, 3:]) / (2.0 * h)
        norm = np.linalg.norm(grad, axis=1)
        wants = (here < target) & (norm > 1e-9)
        if not wants.any():
            break
        moved = poses.copy()
        direction = grad / np.where(norm > 0, norm, 1.0)[:, None]
        moved[1:-1][wants] += plan.rigid.push_step_m * direction[wants] * scale
        moved[:, 2] = wrap_angle(moved[:, 2])
        changed = False
        for i in np.flatnonzero(wants) + 1:
            trial = moved[i]
            if check.free(trial[None])[0] and path_is_free(
                check, [poses[i - 1], trial, poses[i + 1]], step
            ):
                poses[i] = trial
                changed = True
        if not changed:
            break
    return poses
