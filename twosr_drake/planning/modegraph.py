"""The execution stage: a (pose, shape) mode graph searched for the shortest expected time.

The robot has two kinds of motion, and this search is over exactly those:

- a **rigid move**: one shape held, holonomic SE(2) motion (v_x, v_y, omega in {B}); it may
  slide sideways into a pocket, rotate in place, go head- or tail-first
  (twosr_drake.planning.rigid: the straight move, else OMPL RRTConnect in SE2StateSpace, in a
  corridor around the Voronoi route first and the whole workspace second);
- a **reshape** at one pose: the supervisor softens the segments whose curvature error exceeds
  dkappa_min, bends them (the body frame swinging about a standing LU as the soft kinematics
  say: execution.reshape_configurations) and solidifies them again.

Nodes are (anchor pose, shape). The anchors are the start, the goal and poses of VMMP's fitted
configurations (stage 6) along the route, at most planning.search.max_anchors of them spaced
evenly; the shapes are the start's, the goal's and those of the key configurations Q* (stage 7)
and of the fitted configurations, as the supervisor would leave them (a segment within
dkappa_min of its curvature is not reshaped). A fit that failed still proposes its poses and
shapes; the ones whose footprint collides are no nodes.

Costs are expected execution times: a rigid move takes its motion time at the MPC's velocity
limits (ControlParams.rigid_velocity_limits, in {B}); a reshape takes the stiffness FSM's melt
time from the segment's current temperature (thermal.transition_duration_s; the scenario's
start temperatures first, then cooling from the solidify threshold with the segment's time
constant), the bending time at the soft speed limit along the cardioid rate law (eq. 4) and the
solidify time, segment after segment or pipelined as ControlParams.shape_strategy says. So a
detour is taken where it is faster than a reshape.

The search is lazy (LazySP): Dijkstra over the graph (A*, the straight-line time to the goal its
heuristic) with every unchecked rigid move costed at its straight-line motion time (a lower
bound), then the moves on the best path are checked in order (rigid.RigidMove: the straight
move, a turn and a slide, else OMPL; a move whose straight line is blocked is an edge only
between anchors at most planning.search.ompl_neighbours apart along the route, counting the
anchors valid in its shape and those proposed for another shape (a narrow stretch's bent
anchors: the straight robot is not asked to sample its way through the passage), so the sampling
planner gets short queries); a move not found leaves the graph, a found one gets its planned
path's time (one move serves both directions), and the search repeats until the best path is
checked throughout, or a checked path is within planning.search.suboptimality of the best bound,
or the OMPL queries have spent planning.search.max_ompl_iterations (a budget of work: the plan
is the same at any machine load, and every OMPL query is seeded from itself, rigid.query_seed;
the budget decides whether a query starts, and one started runs whole, so the search may
overrun it by one query's planning.rigid.free_iterations).
When no path is left, the moves not found so far come back (at their estimates) and the ones on
the best path are asked again: each resumes its OMPL query for planning.rigid.free_iterations
more, so a narrow passage gets the work it needs while the easy alternatives are tried first.
Every rigid path found is densified to the waypoint steps, and timed so; the chosen path's moves
are then pushed away from the obstacles (rigid.push_from_obstacles), so the waypoints the
controller gets keep the margin along the straight MPC moves between them, and the plan's
expected duration is the time along those waypoints.

In the code: SearchProblem holds what is asked and proposes the anchors and the reshape
targets; a Node is (anchor, shape), an Edge a rigid move or a reshape between two nodes, and
a MoveRecord what the search knows of a rigid move (MoveState: unasked, pending, found,
impossible). ModeGraphSearch is one search at one share of the tracking envelope: steps_from
generates a node's edges and their costs, shortest_path is the Dijkstra, run the lazy loop
around it (plan_move checks or resumes a move), assemble the ExecutionPlan. plan_mode_graph
runs it at the shares of the envelope (its docstring).
"""

from __future__ import annotations

import dataclasses as dc
import enum
import functools
import heapq
import math
from collections.abc import Callable

import numpy as np
import shapely
from scipy.integrate import trapezoid

from twosr_drake import thermal
from twosr_drake.geometry import wrap_angle
from twosr_drake.kinematics import curvature_rate_gain
from twosr_drake.params import Params
from twosr_drake.planning.errors import PlanningError
from twosr_drake.planning.execution import (
    footprint_clearances,
    needs_reshape,
    reshape_configurations,
    supervised_shape,
)
from twosr_drake.planning.margin import planning_margin_m, waypoint_clearances_m
from twosr_drake.planning.passages import PassageProposals, route_offsets
from twosr_drake.planning.rigid import (
    RigidMove,
    RigidQueryStats,
    ShapeCheck,
    densify,
    moves_free,
    push_from_obstacles,
)

Shape = tuple[float, ...]
"""A shape label (kappa1, kappa2) in 1/m, rounded by shape_key: nodes, moves and the memos of one
search compare shapes by it."""


def shape_key(shape) -> Shape:
    """The shape's label: its curvatures (1/m) rounded to 1e-6."""
    return tuple(round(float(k), 6) for k in shape)


class LegKind(str, enum.Enum):
    """The two kinds of motion (module docstring)."""

    RIGID = "rigid"
    RESHAPE = "reshape"


@dc.dataclass(frozen=True)
class Leg:
    """One edge of the chosen path: a rigid move (its poses, in one shape) or a reshape at
    poses[0] into ``shape``."""

    kind: LegKind
    shape: Shape
    poses: np.ndarray
    duration_s: float


@dc.dataclass(frozen=True)
class ExecutionPlan:
    """The waypoints the controller follows, and how the search made them.

    Fields:
        waypoints: (w, 5) the start first and the scenario's goal last.
        legs: the rigid moves and reshapes in order.
        reshape_waypoints: indices w where waypoint w's shape differs from w - 1's by more
            than dkappa_min (the pose is unchanged there).
        min_clearance_m: what the plan keeps: the smallest wheel-inclusive clearance (m) of
            every footprint the controller's moves pass through, reshape swings included
            (min of waypoint_clearances_m, uncapped).
        expected_duration_s: the search's estimate of the execution time: motion at the
            velocity limits plus every reshape's thermal and bending time.
        rigid_queries: rigid moves checked (straight or OMPL) during the search.
        ompl_iterations: RRTConnect iterations the search spent on them (its work budget is
            planning.search.max_ompl_iterations).
        margin_m: the smallest clearance (m) a rigid move, stop or reshape of the plan was
            made to keep (margin.planning_margin_m of its shapes, moving and at rest): what
            the plan assumed of the closed loop's tracking.
        waypoint_clearances_m: (w,) wheel-inclusive clearance (m) of each waypoint and of the
            move into it, both its ends included (margin.waypoint_clearances_m).
        envelope_fraction: the share of the tracking envelope the margin took (one of
            PlanningParams.margin.envelope_fractions: plan_mode_graph says which).
    """

    waypoints: np.ndarray
    legs: list[Leg]
    reshape_waypoints: list[int]
    min_clearance_m: float
    expected_duration_s: float
    rigid_queries: int = 0
    ompl_iterations: int = 0
    margin_m: float = 0.0
    waypoint_clearances_m: np.ndarray = dc.field(default_factory=lambda: np.zeros(0))
    envelope_fraction: float = 1.0

    @property
    def reshape_count(self) -> int:
        return len(self.reshape_waypoints)


def rigid_move_durations_s(poses_from, poses_to, params: Params) -> np.ndarray:
    """Times of straight rigid moves from rest to rest at the MPC's limits, vectorized.

    Each displacement is resolved in {B} at the middle heading of its move; each axis (v_x,
    v_y, omega) follows a trapezoidal (or triangular) profile at its velocity limit
    (ControlParams.rigid_velocity_limits) and rate limit (rigid_rate_limits), and the slowest
    axis sets the time. The trajectory source adds its latency: the controller sees the next
    waypoint one source period after the arrival, and reports it one period later
    (PlanningParams.source.update_period_s).
    """
    c = params.control
    a = np.atleast_2d(np.asarray(poses_from, dtype=float))
    b = np.atleast_2d(np.asarray(poses_to, dtype=float))
    dth = wrap_angle(b[:, 2] - a[:, 2])
    mid = a[:, 2] + dth / 2.0
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    distances = np.abs(
        np.stack([np.cos(mid) * dx + np.sin(mid) * dy, -np.sin(mid) * dx + np.cos(mid) * dy, dth])
    )
    v = np.asarray(c.rigid_velocity_limits, dtype=float)[:, None]
    acc = np.asarray(c.rigid_rate_limits, dtype=float)[:, None]
    seconds = np.where(
        distances <= v * v / acc, 2.0 * np.sqrt(distances / acc), distances / v + v / acc
    )
    return seconds.max(axis=0) + 2.0 * params.planning.source.update_period_s


def rigid_move_duration_s(pose_from, pose_to, params: Params) -> float:
    """rigid_move_durations_s of one move."""
    return float(rigid_move_durations_s(pose_from, pose_to, params)[0])


def path_duration_s(poses, params: Params) -> float:
    """Time of the straight moves between consecutive poses (rigid_move_durations_s)."""
    poses = np.asarray(poses, dtype=float)
    if len(poses) < 2:
        return 0.0
    return float(rigid_move_durations_s(poses[:-1], poses[1:], params).sum())


def straight_line_bounds_s(poses, params: Params) -> np.ndarray:
    """(n, n) times of the straight moves between all pairs of poses, as waypoints at the
    waypoint steps (densify).

    No rigid path between two poses is shorter, so this is the search's optimistic cost of a
    move it has not checked yet.
    """
    plan = params.planning
    poses = np.asarray(poses, dtype=float)
    n = len(poses)
    i, j = np.triu_indices(n, 1)
    delta = poses[j] - poses[i]
    delta[:, 2] = wrap_angle(delta[:, 2])
    steps = np.maximum(
        1,
        np.ceil(
            np.maximum(
                np.hypot(delta[:, 0], delta[:, 1]) / plan.waypoint.step_m,
                np.abs(delta[:, 2]) / plan.waypoint.step_rad,
            )
        ),
    ).astype(int)
    pair = np.repeat(np.arange(len(i)), steps)
    k = np.arange(len(pair)) - np.repeat(np.cumsum(steps) - steps, steps)
    start = poses[i][pair] + delta[pair] * (k / steps[pair])[:, None]
    end = poses[i][pair] + delta[pair] * ((k + 1) / steps[pair])[:, None]
    per_pair = np.bincount(pair, rigid_move_durations_s(start, end, params), minlength=len(i))
    out = np.zeros((n, n))
    out[i, j] = out[j, i] = per_pair
    return out


def bending_duration_s(kappa_from: float, kappa_to: float, params: Params) -> float:
    """Time to bend one segment from kappa_from to kappa_to at the soft LU speed limit.

    Paper eq. 4: kappa_dot = K_1(kappa) v with K_1 = pi / (L Delta phi_1 rho_1(kappa)), so
    t = integral of dkappa / (K_1(kappa) v_max), by the trapezoidal rule.
    """
    if kappa_from == kappa_to:
        return 0.0
    kappa = np.linspace(kappa_from, kappa_to, 33)
    gain = curvature_rate_gain(kappa, 1, params.robot)
    return float(abs(trapezoid(1.0 / gain, kappa)) / params.control.soft_velocity_limit_m_s)


class ThermalClock:
    """Segment temperatures along a plan, for the reshape times (memoised FSM durations)."""

    def __init__(self, params: Params, start_degC):
        self.params = params
        self.start = tuple(float(t) for t in start_degC)
        self._melt: dict = {}
        self._reshapes: dict = {}
        self._solidify = tuple(
            thermal.transition_duration_s(j, params.fsm.hold_setpoint_degC, False, params)
            for j in (1, 2)
        )
        self._tau = tuple(s.time_constant_s for s in params.thermal.segments)

    def melt_s(self, segment: int, degC: float) -> float:
        key = (segment, round(degC * 2.0) / 2.0)
        if key not in self._melt:
            self._melt[key] = thermal.transition_duration_s(segment, key[1], True, self.params)
        return self._melt[key]

    def cooled(self, temps, seconds: float) -> tuple:
        ambient = self.params.thermal.ambient_degC
        return tuple(
            ambient + (t - ambient) * math.exp(-seconds / tau) for t, tau in zip(temps, self._tau)
        )

    def reshape(self, shape_from, shape_to, temps) -> tuple[float, tuple]:
        """(duration s, temperatures after) of the supervisor's reshape shape_from -> shape_to.

        Memoised on the shapes and the temperatures to 0.5 degC."""
        key = (tuple(shape_from), tuple(shape_to), tuple(round(t * 2.0) / 2.0 for t in temps))
        if key not in self._reshapes:
            self._reshapes[key] = self._reshape(shape_from, shape_to, temps)
        return self._reshapes[key]

    def _reshape(self, shape_from, shape_to, temps) -> tuple[float, tuple]:
        params = self.params
        dk = params.control.dkappa_min_per_m
        moving = [j for j in (0, 1) if abs(shape_to[j] - shape_from[j]) > dk]
        if not moving:
            return 0.0, temps
        parts = [
            (
                self.melt_s(j + 1, temps[j]),
                bending_duration_s(shape_from[j], shape_to[j], params),
                self._solidify[j],
            )
            for j in moving
        ]
        strategy = params.control.shape_strategy
        if strategy == "simultaneous":
            total = sum(max(p[i] for p in parts) for i in range(3))
        elif strategy == "sequential" or len(parts) == 1:
            total = sum(sum(p) for p in parts)
        else:  # pipelined (and auto, which pipelines unless mode 11 reaches the shape)
            (m1, b1, s1), (m2, b2, s2) = parts
            total = m1 + b1 + max(s1, m2) + b2 + s2
        after = list(self.cooled(temps, total))
        for j in moving:
            after[j] = params.fsm.solidify_threshold_degC
        return total, tuple(after)


class _Space:
    """Memoised footprint queries of one search, at one share of the tracking envelope.

    Each shape's margins are margin.planning_margin_m's: moving for its rigid moves, at rest
    for the anchors it stops at and its reshapes; ``exact_shape`` (the start's) without the
    curvature term (the robot has not bent: plan_mode_graph rejects a plan that bends back
    into it and then keeps less than the bent margin). A check samples the moves at
    planning.execution.check_step_m of body travel, so it asks for the margin plus half of that; a
    rigid move's grown outline keeps ShapeCheck.CORNER_FACTOR of what it is asked.
    """

    def __init__(
        self,
        obstacles,
        workspace,
        params: Params,
        envelope_fraction: float = 1.0,
        exact_shape: Shape | None = None,
    ):
        self.params = params
        self.exact_shape = exact_shape
        self.obstacles = list(obstacles)
        self.tree = shapely.STRtree(self.obstacles) if self.obstacles else None
        self.workspace = workspace
        self.fraction = envelope_fraction
        self.cap = params.planning.execution.clearance_cap_m
        self._checks: dict = {}
        self._margins: dict = {}

    def margin(self, shape: tuple, moving: bool) -> float:
        """planning_margin_m of the shape (m), memoised."""
        key = (shape, moving)
        if key not in self._margins:
            self._margins[key] = planning_margin_m(
                self.params, shape, moving, self.fraction, reshaped=shape != self.exact_shape
            )
        return self._margins[key]

    def plan_margin_m(self, waypoints) -> float:
        """The smallest margin any move or stop of these waypoints is made to keep (m)."""
        return min(
            self.margin(shape_key(q[3:5]), moving) for q in waypoints for moving in (True, False)
        )

    def keeps(self, result: ExecutionPlan) -> bool:
        """True when a plan made at another share keeps this share's margins at every
        waypoint and along every move into it (ExecutionPlan.waypoint_clearances_m), its
        shapes bent from the first reshape on."""
        w = result.waypoints
        first = result.reshape_waypoints[0] if result.reshape_waypoints else len(w)
        return all(
            clearance
            >= max(
                planning_margin_m(
                    self.params,
                    shape_key(q[3:5]),
                    moving,
                    self.fraction,
                    reshaped=i >= first or shape_key(q[3:5]) != self.exact_shape,
                )
                for moving in (True, False)
            )
            for i, (q, clearance) in enumerate(zip(w, result.waypoint_clearances_m))
        )

    def keeps_bent_margin(self, result: ExecutionPlan) -> bool:
        """True when every waypoint from the first reshape on that is in exact_shape (the
        robot bent back into it) keeps that shape's margin with the curvature term too."""
        if not result.reshape_waypoints:
            return True
        w = result.waypoints
        for i in range(result.reshape_waypoints[0], len(w)):
            shape = shape_key(w[i, 3:5])
            if shape == self.exact_shape and result.waypoint_clearances_m[i] < max(
                planning_margin_m(self.params, shape, moving, self.fraction)
                for moving in (True, False)
            ):
                return False
        return True

    def clearances(self, configurations, at_least_m: float = 0.0) -> np.ndarray:
        """Footprint clearances, exact up to the cap or at_least_m, whichever is larger."""
        return footprint_clearances(
            np.atleast_2d(configurations),
            self.tree,
            self.workspace,
            self.params,
            cap_m=max(self.cap, at_least_m),
        )

    def pose_clearances(self, poses, shape: Shape, at_least_m: float) -> np.ndarray:
        """clearances of (m, 3) poses in one shape."""
        poses = np.asarray(poses)
        return self.clearances(
            np.column_stack([poses, np.tile(shape, (len(poses), 1))]), at_least_m
        )

    def swing_clear(self, configurations, shape: tuple) -> bool:
        """True when a reshape's configurations (sampled at planning.execution.check_step_m of body
        travel) keep the rest margin of ``shape`` plus half the step."""
        need = self.margin(shape, False) + self.params.planning.execution.check_step_m / 2.0
        return bool(self.clearances(configurations, need).min() >= need)

    def _shape_check(self, shape: tuple, margin_m: float) -> ShapeCheck:
        key = (shape, margin_m)
        if key not in self._checks:
            self._checks[key] = ShapeCheck(
                shape, self.tree, self.workspace, self.params, margin_m / ShapeCheck.CORNER_FACTOR
            )
        return self._checks[key]

    def check(self, shape: tuple) -> ShapeCheck:
        """The rigid moves' check: the moving margin plus half the check step."""
        return self._shape_check(
            shape, self.margin(shape, True) + self.params.planning.execution.check_step_m / 2.0
        )

    def rest_check(self, shape: tuple) -> ShapeCheck:
        """A pose the robot stops at in this shape: the rest margin."""
        return self._shape_check(shape, self.margin(shape, False))


def _spread(n: int, count: int) -> list[int]:
    """At most ``count`` indices of range(n), spaced evenly, both ends included."""
    if n <= count:
        return list(range(n))
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, count)})


def same_pose(p, q, params: Params) -> bool:
    """True when poses p and q are within the arrival tolerances of each other (the controller
    counts one reached at the other: they are the same anchor)."""
    c = params.control
    return bool(
        np.hypot(*(q[:2] - p[:2])) <= c.position_tolerance_m
        and abs(wrap_angle(q[2] - p[2])) <= c.angle_tolerance_rad
    )


def with_passage_anchors(
    middle: list, passages: PassageProposals | None, ends: list, near: Callable
) -> list:
    """The guide's anchor poses and the passage proposals' (passages.PassageProposals), in
    order along its medial route; a pose near (the arrival tolerances) one of ``ends`` or an
    earlier one is the same node and left out. ``middle`` as it is without proposals."""
    if passages is None or not len(passages.configurations):
        return middle
    along = route_offsets(passages.route, [q[:2] for q in middle]) if middle else np.zeros(0)
    items = sorted(
        [(s, 0, i) for i, s in enumerate(along)]
        + [(s, 1, j) for j, s in enumerate(passages.route_offsets_m)]
    )
    out: list = []
    for _, proposed, i in items:
        q = passages.configurations[i, :3] if proposed else middle[i]
        if not any(near(q, p) for p in [*ends, *out]):
            out.append(np.asarray(q, dtype=float))
    return out


def passage_shapes(passages: PassageProposals | None) -> list[Shape]:
    """The passage proposals' shapes (reshape targets); [] without proposals."""
    return [] if passages is None else [shape_key(s) for s in passages.shapes]


@dc.dataclass(frozen=True)
class SearchProblem:
    """What the execution stage is asked (plan_mode_graph's arguments, as arrays).

    Fields:
        start, goal: the configurations [x, y, theta, k1, k2].
        obstacles: shapely polygons, un-inflated (the manipulandum included).
        workspace: (x_min, y_min, x_max, y_max).
        params: search_*, rigid_*, execution_* of ``planning``; velocity limits, dkappa_min of
            ``control``; the thermal model.
        guide: (n, 5) VMMP's fitted configurations along the route ((0, 5) without a guide).
        key_indices: rows of ``guide`` that are Q* (their shapes are proposed first).
        corridor: shapely polygon around the Voronoi route that bounds the first OMPL query,
            or None.
        start_temperatures_degC: (T1, T2) at the start.
        passages: passages.PassageProposals where the guide sees no passage, or None: their
            poses become anchors (with the guide's, in order along the medial route) and their
            shapes reshape targets, after the goal's and the start's.
    """

    start: np.ndarray
    goal: np.ndarray
    obstacles: list
    workspace: tuple
    params: Params
    guide: np.ndarray
    key_indices: tuple
    corridor: shapely.Geometry | None
    start_temperatures_degC: tuple
    passages: PassageProposals | None

    @property
    def start_shape(self) -> Shape:
        return shape_key(self.start[3:5])

    @property
    def goal_shape(self) -> Shape:
        return shape_key(self.goal[3:5])

    def anchors(self) -> np.ndarray:
        """(n, 3) the graph's anchor poses: the start, the guide's (at most
        planning.search.max_anchors, spread evenly) and the passage proposals' in order along the
        route, the goal; a pose within the arrival tolerances of an earlier one is left out."""
        params = self.params
        ends = [self.start[:3], self.goal[:3]]
        middle: list = []
        spread = _spread(len(self.guide), params.planning.search.max_anchors)
        for q in (self.guide[i, :3] for i in spread):
            if not any(same_pose(q, p, params) for p in [*ends, *middle]):
                middle.append(q)
        middle = with_passage_anchors(
            middle, self.passages, ends, functools.partial(same_pose, params=params)
        )
        return np.array([self.start[:3], *middle, self.goal[:3]])

    def proposed_shapes(self, anchors) -> list[Shape | None]:
        """Per anchor, the shape the passage proposals placed it in (the stretch's bent shape,
        the straight stations, the goal's shape on a retreat); None for the others."""
        if self.passages is None or not len(self.passages.configurations):
            return [None] * len(anchors)
        proposed = self.passages.configurations
        out: list[Shape | None] = []
        for pose in np.asarray(anchors):
            same = np.flatnonzero(np.all(proposed[:, :3] == pose, axis=1))
            out.append(shape_key(proposed[same[0], 3:5]) if len(same) else None)
        return out

    def reshape_targets(self) -> list[Shape]:
        """The shapes reshapes aim at: the goal's, the start's, the passages', Q*'s, then the
        fitted ones (spread), each one a reshape away from those before, at most
        planning.search.max_shapes."""
        params, plan = self.params, self.params.planning
        proposals = [self.goal_shape, self.start_shape] + passage_shapes(self.passages)
        proposals += [shape_key(self.guide[i, 3:5]) for i in self.key_indices]
        proposals += [
            shape_key(self.guide[i, 3:5]) for i in _spread(len(self.guide), plan.search.max_anchors)
        ]
        targets: list[Shape] = []
        for s in proposals:
            if all(needs_reshape(s, t, params) for t in targets):
                targets.append(s)
            if len(targets) >= plan.search.max_shapes:
                break
        return targets


@dc.dataclass(frozen=True)
class Node:
    """A vertex of the mode graph: the robot at rest at anchor ``anchor`` in ``shape``."""

    anchor: int
    shape: Shape


@dc.dataclass(frozen=True)
class Edge:
    """A step of the mode graph from ``source`` to ``target``: a rigid move (one shape, two
    anchors) or a reshape (one anchor, two shapes)."""

    kind: LegKind
    source: Node
    target: Node

    @property
    def move(self) -> tuple[Shape, int, int]:
        """A rigid move's key (shape, lower anchor, higher anchor): one move serves both
        directions."""
        a, b = self.source.anchor, self.target.anchor
        return self.source.shape, min(a, b), max(a, b)


class MoveState(enum.Enum):
    """What the search knows of a rigid move between two anchors in one shape."""

    UNASKED = "unasked"  # not planned yet: its straight-line time is its lower bound
    PENDING = "pending"  # planned without success so far: asking again resumes its query
    FOUND = "found"  # its Leg is known
    IMPOSSIBLE = "impossible"  # an end's footprint collides: no edge


@dc.dataclass(frozen=True)
class MoveRecord:
    """A rigid move's state, its query while PENDING, its Leg (lower anchor to higher) once
    FOUND."""

    state: MoveState
    query: RigidMove | None = None
    leg: Leg | None = None


_UNASKED = MoveRecord(MoveState.UNASKED)


@dc.dataclass(frozen=True)
class Step:
    """An edge out of a node the search expands, its cost (expected s) and the segment
    temperatures after it."""

    edge: Edge
    cost_s: float
    temps_after: tuple


@dc.dataclass(frozen=True)
class Arrival:
    """How the search reached ``node``: from ``parent`` over ``edge`` (None at the start), the
    segment temperatures there."""

    node: Node
    parent: Node | None
    edge: Edge | None
    temps: tuple


@dc.dataclass(frozen=True)
class SearchPath:
    """A path from the start node to a goal node: its edges and its cost (expected s: a lower
    bound while some rigid move on it is unchecked)."""

    edges: list[Edge]
    cost_s: float


class ModeGraphSearch:
    """The lazy search (module docstring) at one share of the tracking envelope, within
    max_ompl_iterations (and max_cost_s: paths whose lower bound exceeds it are not searched).

    The graph is implicit: nodes are (anchor, shape) pairs, valid where the anchor's footprint
    in the shape keeps the rest margin; edges are generated when a node is expanded. What the
    search learns is memoised here: the valid anchors per shape, the straight moves, the
    reshape swings and the state of every rigid move (MoveRecord).

    Not networkx's Dijkstra: an edge's cost depends on the segment temperatures the path
    arrives with (a reshape's melt time), and a reshape's swing is checked only when its node
    comes off the heap.
    """

    def __init__(
        self,
        problem: SearchProblem,
        space: _Space,
        max_ompl_iterations: int,
        max_cost_s: float | None,
    ):
        self.problem = problem
        self.params = problem.params
        self.space = space
        self.max_ompl_iterations = max_ompl_iterations
        self.max_cost_s = max_cost_s
        self.clock = ThermalClock(self.params, problem.start_temperatures_degC)
        self.anchors = problem.anchors()
        self.proposed = problem.proposed_shapes(self.anchors)
        self.goal_anchor = len(self.anchors) - 1
        self.targets = problem.reshape_targets()
        # Optimistic times between anchors, and the time along the guide route between them
        # (the estimate of a blocked straight move).
        self.bounds = straight_line_bounds_s(self.anchors, self.params)
        n = len(self.anchors)
        self.along = np.concatenate(
            [[0.0], np.cumsum(self.bounds[np.arange(n - 1), np.arange(1, n)])]
        )
        self.queries = 0
        self.work = RigidQueryStats()
        self._valid: dict[Shape, np.ndarray] = {}
        self._reshapes: dict[tuple[int, Shape, Shape], bool] = {}
        # shape -> (n, n) int8: 1 where the straight move between two anchors is free, 0
        # blocked, -1 not checked yet.
        self._straight: dict[Shape, np.ndarray] = {}
        self._moves: dict[tuple[Shape, int, int], MoveRecord] = {}

    # The graph, as far as the search has checked it.

    def valid_anchors(self, shape: Shape) -> np.ndarray:
        """(n,) True where the anchor's footprint in this shape keeps the margin (one batch)."""
        if shape not in self._valid:
            self._valid[shape] = self.space.rest_check(shape).free(self.anchors)
        return self._valid[shape]

    def is_node(self, anchor: int, shape: Shape) -> bool:
        return bool(self.valid_anchors(shape)[anchor])

    def route_rank(self, shape: Shape) -> np.ndarray:
        """(n,) each anchor's place along the route among the anchors valid in this shape and
        those the passage proposals placed in another shape: a move in this shape across a
        narrow stretch proposed for a bent one is no short query (the shape does not fit
        there, and the sampling planner would spend the search's budget finding so)."""
        other = np.array(
            [p is not None and needs_reshape(p, shape, self.params) for p in self.proposed]
        )
        return np.cumsum(self.valid_anchors(shape) | other)

    def is_goal(self, node: Node) -> bool:
        return node.anchor == self.goal_anchor and not needs_reshape(
            node.shape, self.problem.goal_shape, self.params
        )

    def reshape_clear(self, edge: Edge) -> bool:
        """True when the reshape's swing keeps the rest margin of its target shape."""
        key = (edge.source.anchor, edge.source.shape, edge.target.shape)
        if key not in self._reshapes:
            configs = reshape_configurations(
                self.anchors[edge.source.anchor], edge.source.shape, edge.target.shape, self.params
            )
            self._reshapes[key] = self.space.swing_clear(configs, edge.target.shape)
        return self._reshapes[key]

    def straight_free(self, shape: Shape, a: int) -> np.ndarray:
        """Row a: the straight moves from anchor a in this shape, the unchecked ones in one batch
        (only the nodes the search expands are checked: among many shapes and anchors most
        never are)."""
        n = len(self.anchors)
        known = self._straight.setdefault(shape, np.full((n, n), -1, dtype=np.int8))
        todo = np.flatnonzero(known[a] < 0)
        todo = todo[todo != a]
        if len(todo):
            ok = moves_free(
                self.space.check(shape),
                np.tile(self.anchors[a], (len(todo), 1)),
                self.anchors[todo],
                self.params.planning.execution.check_step_m,
            )
            known[a, todo] = known[todo, a] = ok
        return known[a] > 0

    def move(self, edge: Edge) -> MoveRecord:
        """What is known of the rigid move of ``edge``."""
        return self._moves.get(edge.move, _UNASKED)

    def leg(self, edge: Edge) -> Leg:
        """The found rigid move of ``edge``, oriented from its source to its target."""
        leg = self.move(edge).leg
        if leg is None:
            raise ValueError(f"the rigid move {edge.move} is not found ({self.move(edge).state})")
        if edge.source.anchor < edge.target.anchor:
            return leg
        return dc.replace(leg, poses=leg.poses[::-1])

    def rigid_leg(self, shape: Shape, poses) -> Leg:
        """A rigid move's poses, densified to the waypoint steps, and their time."""
        plan = self.params.planning
        poses = densify(poses, plan.waypoint.step_m, plan.waypoint.step_rad)
        return Leg(LegKind.RIGID, shape, poses, path_duration_s(poses, self.params))

    def steps_from(self, node: Node, temps: tuple, relaxed: bool) -> list[Step]:
        """The edges out of ``node`` and their costs: the rigid moves to the other valid anchors
        in its shape (checked, or at their estimates), then the reshapes to the targets.

        A rigid move planned without success so far counts only when ``relaxed``; an unasked
        one whose straight line is blocked only to an anchor at most planning.search.ompl_neighbours
        apart along the route (the sampling planner gets short queries).
        """
        a, shape = node.anchor, node.shape
        plan = self.params.planning
        steps = []
        free = self.straight_free(shape, a)
        rank = self.route_rank(shape)
        for b in range(len(self.anchors)):
            if b == a or not self.is_node(b, shape):
                continue
            edge = Edge(LegKind.RIGID, node, Node(b, shape))
            state = self.move(edge).state
            if state is MoveState.IMPOSSIBLE or (state is MoveState.PENDING and not relaxed):
                continue
            if state is MoveState.FOUND:
                cost = self.leg(edge).duration_s
            elif free[b]:
                cost = self.bounds[a, b]
            elif (
                state is MoveState.UNASKED and abs(rank[b] - rank[a]) > plan.search.ompl_neighbours
            ):
                continue
            else:
                # No straight move: expect a detour as long as the route between.
                cost = max(self.bounds[a, b], abs(self.along[b] - self.along[a]))
            steps.append(Step(edge, cost, self.clock.cooled(temps, cost)))
        for t in self.targets:
            if not needs_reshape(shape, t, self.params):
                continue
            to = shape_key(supervised_shape(shape, t, self.params))
            if self.is_node(a, to):
                cost, after = self.clock.reshape(shape, to, temps)
                steps.append(Step(Edge(LegKind.RESHAPE, node, Node(a, to)), cost, after))
        return steps

    # The search.

    def shortest_path(self, relaxed: bool) -> SearchPath | None:
        """A* over known costs and optimistic estimates (the straight-line bound to the goal as
        its heuristic), or None when no path is left.

        A reshape's footprints are checked only when its node comes off the heap (most
        reshapes are never needed: each costs a minute or more).
        """
        bounds, goal = self.bounds, self.goal_anchor
        source = Node(0, self.problem.start_shape)
        best = {source: 0.0}
        labels: dict[Node, Arrival] = {}
        heap = [(bounds[0, goal], 0.0, 0, Arrival(source, None, None, self.clock.start))]
        tick = 1
        while heap:
            _, g, _, arrival = heapq.heappop(heap)
            node = arrival.node
            if node in labels:
                continue
            edge = arrival.edge
            if edge is not None and edge.kind is LegKind.RESHAPE and not self.reshape_clear(edge):
                # The node's best cost so far came through this reshape: forget it, so that a
                # dearer way to the node (a move elsewhere, the reshape made there) still counts.
                if best.get(node) == g:
                    del best[node]
                continue
            labels[node] = arrival
            if self.is_goal(node):
                return SearchPath(_edges_to(node, labels), g)
            for step in self.steps_from(node, arrival.temps, relaxed):
                nxt, ng = step.edge.target, g + step.cost_s
                if self.max_cost_s is not None and ng + bounds[nxt.anchor, goal] > self.max_cost_s:
                    continue
                if nxt not in labels and ng < best.get(nxt, math.inf):
                    # A reshape is checked only when it comes off the heap: until then it must
                    # not hide a dearer way to the same node (a failed one would block it).
                    if step.edge.kind is not LegKind.RESHAPE:
                        best[nxt] = ng
                    heapq.heappush(
                        heap,
                        (
                            ng + bounds[nxt.anchor, goal],
                            ng,
                            tick,
                            Arrival(nxt, node, step.edge, step.temps_after),
                        ),
                    )
                    tick += 1
        return None

    def plan_move(self, edge: Edge) -> bool:
        """Plan the rigid move of ``edge`` (again, resuming its query, when asked before);
        True if found."""
        self.queries += 1
        shape, low, high = key = edge.move
        record = self.move(edge)
        query = (
            record.query
            if record.query is not None
            else RigidMove(
                self.space.check(shape),
                self.anchors[low],
                self.anchors[high],
                self.params,
                region=self.problem.corridor,
            )
        )
        # The budget decides whether a query runs, not how far: one cut to the budget's
        # remainder is smaller than every other query and, the budget spent, never resumed, so
        # the move it was asked for is lost (real_field 20 at pi/2: the move its plan needed,
        # found after 1056 iterations when it ran whole, got 500). Past the budget a move
        # still gets its cheap checks (one iteration), as before.
        spent = self.work.iterations >= self.max_ompl_iterations
        poses = query.plan(1 if spent else self.params.planning.rigid.free_iterations, self.work)
        if poses is not None:
            self._moves[key] = MoveRecord(MoveState.FOUND, leg=self.rigid_leg(shape, poses))
        elif query.impossible:
            self._moves[key] = MoveRecord(MoveState.IMPOSSIBLE)
        else:
            self._moves[key] = MoveRecord(MoveState.PENDING, query=query)
        return poses is not None

    def checked_cost(self, edges: list[Edge]) -> float:
        """Expected time of a path whose rigid moves are all found."""
        temps, total = self.clock.start, 0.0
        for edge in edges:
            if edge.kind is LegKind.RIGID:
                seconds = self.leg(edge).duration_s
                temps = self.clock.cooled(temps, seconds)
            else:
                seconds, temps = self.clock.reshape(edge.source.shape, edge.target.shape, temps)
            total += seconds
        return total

    def run(self) -> ExecutionPlan:
        """Search until the best path is checked throughout, a checked path is within
        planning.search.suboptimality of the best bound, or the OMPL budget is spent (module
        docstring).

        Raises:
            PlanningError("execution", ...): no path within max_ompl_iterations, naming the
                farthest node reached (its pose and shape) and the move that was blocked there.
        """
        plan = self.params.planning
        best_checked: SearchPath | None = None
        # The blocked move whose source is nearest the goal (by the goal bound), for the error.
        farthest: tuple[float, Edge | None] = (math.inf, None)
        while True:
            found = self.shortest_path(relaxed=False)
            if found is None and any(r.state is MoveState.PENDING for r in self._moves.values()):
                found = self.shortest_path(relaxed=True)
            if found is None:
                break
            for edge in found.edges:  # a free straight move is a leg as it is
                shape, low, high = edge.move
                if (
                    edge.kind is LegKind.RIGID
                    and self.move(edge).state is MoveState.UNASKED
                    and self._straight[shape][low, high] > 0
                ):
                    self._moves[edge.move] = MoveRecord(
                        MoveState.FOUND,
                        leg=self.rigid_leg(
                            shape, np.vstack([self.anchors[low], self.anchors[high]])
                        ),
                    )
            unchecked = [
                edge
                for edge in found.edges
                if edge.kind is LegKind.RIGID and self.move(edge).state is not MoveState.FOUND
            ]
            if not unchecked:
                best_checked = found
                break
            if (
                best_checked is not None
                and best_checked.cost_s <= (1.0 + plan.search.suboptimality) * found.cost_s
            ):
                break
            if self.work.iterations >= self.max_ompl_iterations:
                break
            for edge in unchecked:
                if not self.plan_move(edge):
                    rest = self.bounds[edge.source.anchor, self.goal_anchor]
                    if rest < farthest[0]:
                        farthest = (rest, edge)
                    break
            else:
                cost = self.checked_cost(found.edges)
                if best_checked is None or cost < best_checked.cost_s:
                    best_checked = SearchPath(found.edges, cost)
        if best_checked is None:
            raise self._no_path_error(farthest[1])
        return self.assemble(best_checked.edges)

    def _no_path_error(self, blocked: Edge | None) -> PlanningError:
        node = Node(0, self.problem.start_shape) if blocked is None else blocked.source
        pose, shape = self.anchors[node.anchor], node.shape
        details = [
            f"searched: {self.work.iterations} RRTConnect iterations ({self.queries} moves "
            f"checked, {self.work.queries} OMPL queries)",
            f"stuck at anchor {node.anchor} of {len(self.anchors) - 1}, pose ({pose[0]:.3f}, "
            f"{pose[1]:.3f}, {pose[2]:.2f} rad) in shape ({shape[0]:.1f}, {shape[1]:.1f}) 1/m",
        ]
        if blocked is not None:
            to = self.anchors[blocked.target.anchor]
            details.append(
                f"blocked: the rigid move to anchor {blocked.target.anchor} at "
                f"({to[0]:.3f}, {to[1]:.3f})"
            )
        return PlanningError(
            "execution",
            "no rigid-move/reshape sequence reaches the goal",
            pose=pose,
            details=details,
        )

    # The plan.

    def assemble(self, edges: list[Edge]) -> ExecutionPlan:
        """Waypoints, legs and the expected duration of a checked path."""
        params, space = self.params, self.space
        legs, rows = [], [self.problem.start]
        for edge in edges:
            if edge.kind is LegKind.RIGID:
                leg = self.leg(edge)
                # Towards the middle of the free space: poses clearer than the margin by less
                # than planning.rigid.push_target_m climb the clearance's gradient.
                target = space.margin(leg.shape, True) + params.planning.rigid.push_target_m
                clearance = functools.partial(
                    space.pose_clearances, shape=leg.shape, at_least_m=target
                )
                poses = push_from_obstacles(
                    space.check(leg.shape), leg.poses, clearance, params, target
                )
                leg = Leg(LegKind.RIGID, leg.shape, poses, path_duration_s(poses, params))
                legs.append(leg)
                rows.extend(np.c_[leg.poses[1:], np.tile(leg.shape, (len(leg.poses) - 1, 1))])
            else:
                anchor = self.anchors[edge.source.anchor]
                legs.append(Leg(LegKind.RESHAPE, edge.target.shape, anchor[None], 0.0))
                rows.append(np.r_[anchor, edge.target.shape])
        rows[-1] = self.problem.goal
        waypoints = distinct_waypoints(np.array(rows), params)
        # The expected duration along the waypoints as the controller gets them.
        total, reshape_rows = timed_waypoints(waypoints, self.clock)
        clearances = waypoint_clearances_m(waypoints, space.obstacles, space.workspace, params)
        return ExecutionPlan(
            waypoints=waypoints,
            legs=legs,
            reshape_waypoints=reshape_rows,
            min_clearance_m=float(clearances.min()),
            expected_duration_s=total,
            rigid_queries=self.queries,
            ompl_iterations=self.work.iterations,
            margin_m=space.plan_margin_m(waypoints),
            waypoint_clearances_m=clearances,
            envelope_fraction=space.fraction,
        )


def timed_waypoints(waypoints, clock: ThermalClock) -> tuple[float, list[int]]:
    """(expected s, reshape rows) of driving the waypoints in order: a rigid move between two
    waypoints of one shape at the MPC's limits (rigid_move_duration_s), a reshape where the
    shape changes by more than dkappa_min (ThermalClock.reshape from the temperatures the
    path arrives with); the rows w where waypoint w is a reshape's."""
    params = clock.params
    temps, total, reshape_rows = clock.start, 0.0, []
    for w in range(1, len(waypoints)):
        a, b = waypoints[w - 1], waypoints[w]
        if needs_reshape(a[3:5], b[3:5], params):
            seconds, temps = clock.reshape(tuple(a[3:5]), tuple(b[3:5]), temps)
            reshape_rows.append(w)
        else:
            seconds = rigid_move_duration_s(a, b, params)
            temps = clock.cooled(temps, seconds)
        total += seconds
    return total, reshape_rows


def achieved_params(robot: Params) -> Params:
    """``robot``'s parameters with the MPC's limits it achieves: the rigid velocity and rate
    limits scaled per axis by ``robot.robot.efficiency.rigid``, the soft speed limit by the
    slower segment's ``efficiency.soft`` (the MPC commands up to its limits and the robot
    moves at efficiency times that)."""
    control = robot.control
    eff = robot.robot.efficiency
    return dc.replace(
        robot,
        control=dc.replace(
            control,
            rigid_velocity_limits=[v * g for v, g in zip(control.rigid_velocity_limits, eff.rigid)],
            rigid_rate_limits=[a * g for a, g in zip(control.rigid_rate_limits, eff.rigid)],
            soft_velocity_limit_m_s=control.soft_velocity_limit_m_s * min(eff.soft),
        ),
    )


def achieved_duration_s(waypoints, robot: Params, start_temperatures_degC=None) -> float:
    """Expected time of driving the waypoints (timed_waypoints) on a robot that achieves
    ``robot.robot.efficiency`` of what it is commanded (``achieved_params``; 1 is the ideal
    kinematic model, for which this is the plan's own ExecutionPlan.expected_duration_s); a
    reshape's melt and solidify times are ``robot``'s thermal model's. The measured preset's
    gains (0.42-0.59 rigid) make a rigid plan about twice as long as at the limits.
    """
    start = (
        (robot.thermal.ambient_degC,) * 2
        if start_temperatures_degC is None
        else start_temperatures_degC
    )
    return timed_waypoints(
        np.asarray(waypoints, dtype=float), ThermalClock(achieved_params(robot), start)
    )[0]


def _edges_to(node: Node, labels: dict[Node, Arrival]) -> list[Edge]:
    """The edges from the start to ``node`` along the search's arrivals."""
    edges = []
    while (arrival := labels[node]).edge is not None:
        edges.append(arrival.edge)
        assert arrival.parent is not None, "an arrival over an edge has a parent"
        node = arrival.parent
    return edges[::-1]


def plan_mode_graph(
    start_configuration,
    goal_configuration,
    obstacles,
    workspace,
    params: Params,
    guide_configurations=None,
    key_indices=(),
    corridor=None,
    start_temperatures_degC=None,
    passages: PassageProposals | None = None,
) -> ExecutionPlan:
    """Search the (pose, shape) graph (module docstring) and return the controller's waypoints.

    Every move keeps margin.planning_margin_m (ExecutionPlan.margin_m and envelope_fraction say what
    the plan assumed). The search first plans at the last, smallest share of
    PlanningParams.margin.envelope_fractions (within planning.search.max_ompl_iterations: the
    plan of last resort). When that plan keeps a larger share's margins already (_Space.keeps:
    its paths are pushed toward the middle), it is returned as the largest such share's plan
    without another search (a second and third search made planning 5x dearer). Otherwise the
    larger shares are searched, largest first, each within planning.margin.ompl_iterations and a
    time ceiling of (1 + planning.margin.time_ratio) times that plan's expected duration (a
    share whose rest margin the start or the goal does not keep is skipped): the first plan
    found there is the one returned, so clearance is bought with at most that much time.

    Args:
        start_configuration, goal_configuration: [x, y, theta, k1, k2].
        obstacles, workspace, params, corridor, passages: as SearchProblem's.
        guide_configurations: (n, 5) VMMP's fitted configurations along the route, or None.
        key_indices: rows of guide_configurations that are Q*.
        start_temperatures_degC: [T1, T2] at the start; default ambient.

    Raises:
        PlanningError("execution", ...): the last share's search found no path
            (ModeGraphSearch.run).
    """
    plan = params.planning
    problem = SearchProblem(
        start=np.asarray(start_configuration, dtype=float)[:5],
        goal=np.asarray(goal_configuration, dtype=float)[:5],
        obstacles=list(obstacles),
        workspace=workspace,
        params=params,
        guide=(
            np.zeros((0, 5))
            if guide_configurations is None
            else np.asarray(guide_configurations, dtype=float).reshape(-1, 5)
        ),
        key_indices=tuple(key_indices),
        corridor=corridor,
        start_temperatures_degC=(
            tuple(start_temperatures_degC)
            if start_temperatures_degC is not None
            else (params.thermal.ambient_degC,) * 2
        ),
        passages=passages,
    )
    fractions = plan.margin.envelope_fractions
    fallback = ModeGraphSearch(
        problem,
        _Space(obstacles, workspace, params, fractions[-1], problem.start_shape),
        plan.search.max_ompl_iterations,
        None,
    ).run()
    ceiling_s = (1.0 + plan.margin.time_ratio) * fallback.expected_duration_s
    spaces = [_Space(obstacles, workspace, params, f, problem.start_shape) for f in fractions[:-1]]
    for space in spaces:
        # The plan of last resort may keep a larger share already (its paths are pushed
        # toward the middle): then it is that share's plan, and no search is needed.
        if space.keeps(fallback):
            return dc.replace(
                fallback,
                margin_m=space.plan_margin_m(fallback.waypoints),
                envelope_fraction=space.fraction,
            )
    for space in spaces:
        # The start and the goal are given: a share whose rest margin one of them does not
        # keep has no plan.
        if not all(
            space.rest_check(shape_key(q[3:5])).free(q[None, :3])[0]
            for q in (problem.start, problem.goal)
        ):
            continue
        try:
            result = ModeGraphSearch(problem, space, plan.margin.ompl_iterations, ceiling_s).run()
        except PlanningError:
            continue
        if result.expected_duration_s <= ceiling_s and space.keeps_bent_margin(result):
            return result
    return fallback


def distinct_waypoints(waypoints, params: Params) -> np.ndarray:
    """Drop waypoints the controller would count as reached at the previous one.

    The trajectory source advances on a rising target_reached, so a waypoint within the
    arrival tolerances (position, angle, dkappa_min) of the previous one would never be
    reached anew. The last waypoint, the goal, replaces such a predecessor instead.
    """
    kept = [waypoints[0]]
    for w, q in enumerate(waypoints[1:], start=1):
        apart = not same_pose(kept[-1], q, params) or needs_reshape(kept[-1][3:5], q[3:5], params)
        if apart:
            kept.append(q)
        elif w == len(waypoints) - 1 and len(kept) > 1:
            kept[-1] = q
    return np.array(kept)
