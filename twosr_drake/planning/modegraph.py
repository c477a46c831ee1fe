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
configurations (stage 6) along the route, at most planning.search.max_anchors of them spaced evenly;
the shapes are the start's, the goal's and those of the key configurations Q* (stage 7) and of
the fitted configurations, as the supervisor would leave them (a segment within dkappa_min
of its curvature is not reshaped). A fit that failed still proposes its poses and shapes; the
ones whose footprint collides are no nodes.

Costs are expected execution times: a rigid move takes its motion time at the MPC's velocity
limits (ControlParams.rigid_velocity_limits, in {B}); a reshape takes the stiffness FSM's melt
time from the segment's current temperature (thermal.transition_duration_s; the scenario's
start temperatures first, then cooling from the solidify threshold with the segment's time
constant), the bending time at the soft speed limit along the cardioid rate law (eq. 4) and the
solidify time, segment after segment or pipelined as ControlParams.shape_strategy says. So a
detour is taken where it is faster than a reshape.

The search is lazy (LazySP): Dijkstra over the graph with every unchecked rigid move costed
at its straight-line motion time (a lower bound), then the moves on the best path are checked
in order (rigid.RigidMove: the straight move, a turn and a slide, else OMPL; a move whose
straight line is blocked is an edge only between anchors at most planning.search.ompl_neighbours
apart along the route, so the sampling planner gets short queries); a move not
found leaves the graph, a found one gets its planned path's time (one move serves both
directions), and the search repeats until the best path is checked throughout, or a
checked path is within planning.search.suboptimality of the best bound, or the OMPL queries have
spent planning.search.max_ompl_iterations (a budget of work: the plan is the same at any machine
load, and every OMPL query is seeded from itself, rigid.query_seed). When no path is left, the moves
not found so far come back (at their estimates) and the ones on the best path are asked again:
each resumes its OMPL query for planning.rigid.free_iterations more, so a narrow passage gets the
work it needs while the easy alternatives are tried first. Every rigid path found is
densified to the waypoint steps and pushed away from the obstacles (rigid.push_from_obstacles)
before its time is counted, so the waypoints the controller gets keep the margin along the
straight MPC moves between them.
"""

from __future__ import annotations

import dataclasses as dc
import heapq
import math

import numpy as np
import shapely
from scipy.integrate import trapezoid

from twosr_drake import thermal
from twosr_drake.geometry import wrap_angle
from twosr_drake.kinematics import curvature_rate_gain
from twosr_drake.params import Params
from twosr_drake.planning.errors import PlanningError
from twosr_drake.planning.execution import (footprint_clearances, needs_reshape,
                                            reshape_configurations, supervised_shape)
from twosr_drake.planning.margin import planning_margin_m, waypoint_clearances_m
from twosr_drake.planning.rigid import (RigidMove, RigidQueryStats, ShapeCheck, densify,
                                        moves_free, push_from_obstacles)


@dc.dataclass(frozen=True)
class Leg:
    """One edge of the chosen path: a rigid move (poses, shape) or a reshape at poses[0]."""

    kind: str
    shape: tuple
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
    legs: list
    reshape_waypoints: list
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
    distances = np.abs(np.stack([np.cos(mid) * dx + np.sin(mid) * dy,
                                 -np.sin(mid) * dx + np.cos(mid) * dy, dth]))
    v = np.asarray(c.rigid_velocity_limits, dtype=float)[:, None]
    acc = np.asarray(c.rigid_rate_limits, dtype=float)[:, None]
    seconds = np.where(distances <= v * v / acc, 2.0 * np.sqrt(distances / acc),
                       distances / v + v / acc)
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
    steps = np.maximum(1, np.ceil(np.maximum(np.hypot(delta[:, 0], delta[:, 1]) / plan.waypoint.step_m,
                                             np.abs(delta[:, 2]) / plan.waypoint.step_rad))).astype(int)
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
        self._solidify = tuple(thermal.transition_duration_s(j, params.fsm.hold_setpoint_degC, False,
                                                             params) for j in (1, 2))
        self._tau = tuple(s.time_constant_s for s in params.thermal.segments)

    def melt_s(self, segment: int, degC: float) -> float:
        key = (segment, round(degC * 2.0) / 2.0)
        if key not in self._melt:
            self._melt[key] = thermal.transition_duration_s(segment, key[1], True, self.params)
        return self._melt[key]

    def cooled(self, temps, seconds: float) -> tuple:
        ambient = self.params.thermal.ambient_degC
        return tuple(ambient + (t - ambient) * math.exp(-seconds / tau)
                     for t, tau in zip(temps, self._tau))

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
        parts = [(self.melt_s(j + 1, temps[j]), bending_duration_s(shape_from[j], shape_to[j], params),
                  self._solidify[j]) for j in moving]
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

    def __init__(self, obstacles, workspace, params: Params, envelope_fraction: float = 1.0,
                 exact_shape: tuple | None = None):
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
            self._margins[key] = planning_margin_m(self.params, shape, moving, self.fraction,
                                                   reshaped=shape != self.exact_shape)
        return self._margins[key]

    def plan_margin_m(self, waypoints) -> float:
        """The smallest margin any move or stop of these waypoints is made to keep (m)."""
        return min(self.margin(_shape_key(q[3:5]), moving) for q in waypoints
                   for moving in (True, False))

    def keeps(self, result: "ExecutionPlan") -> bool:
        """True when a plan made at another share keeps this share's margins at every
        waypoint and along every move into it (ExecutionPlan.waypoint_clearances_m), its
        shapes bent from the first reshape on."""
        w = result.waypoints
        first = result.reshape_waypoints[0] if result.reshape_waypoints else len(w)
        return all(clearance >= max(planning_margin_m(
            self.params, _shape_key(q[3:5]), moving, self.fraction,
            reshaped=i >= first or _shape_key(q[3:5]) != self.exact_shape)
            for moving in (True, False))
            for i, (q, clearance) in enumerate(zip(w, result.waypoint_clearances_m)))

    def keeps_bent_margin(self, result: "ExecutionPlan") -> bool:
        """True when every waypoint from the first reshape on that is in exact_shape (the
        robot bent back into it) keeps that shape's margin with the curvature term too."""
        if not result.reshape_waypoints:
            return True
        w = result.waypoints
        for i in range(result.reshape_waypoints[0], len(w)):
            shape = _shape_key(w[i, 3:5])
            if shape == self.exact_shape and result.waypoint_clearances_m[i] < max(
                    planning_margin_m(self.params, shape, moving, self.fraction)
                    for moving in (True, False)):
                return False
        return True

    def clearances(self, configurations, at_least_m: float = 0.0) -> np.ndarray:
        """Footprint clearances, exact up to the cap or at_least_m, whichever is larger."""
        return footprint_clearances(np.atleast_2d(configurations), self.tree, self.workspace,
                                    self.params, cap_m=max(self.cap, at_least_m))

    def swing_clear(self, configurations, shape: tuple) -> bool:
        """True when a reshape's configurations (sampled at planning.execution.check_step_m of body
        travel) keep the rest margin of ``shape`` plus half the step."""
        need = self.margin(shape, False) + self.params.planning.execution.check_step_m / 2.0
        return bool(self.clearances(configurations, need).min() >= need)

    def _shape_check(self, shape: tuple, margin_m: float) -> ShapeCheck:
        key = (shape, margin_m)
        if key not in self._checks:
            self._checks[key] = ShapeCheck(shape, self.tree, self.workspace, self.params,
                                           margin_m / ShapeCheck.CORNER_FACTOR)
        return self._checks[key]

    def check(self, shape: tuple) -> ShapeCheck:
        """The rigid moves' check: the moving margin plus half the check step."""
        return self._shape_check(shape, self.margin(shape, True)
                                 + self.params.planning.execution.check_step_m / 2.0)

    def rest_check(self, shape: tuple) -> ShapeCheck:
        """A pose the robot stops at in this shape: the rest margin."""
        return self._shape_check(shape, self.margin(shape, False))


def _shape_key(shape) -> tuple:
    return tuple(round(float(k), 6) for k in shape)


def _spread(n: int, count: int) -> list:
    if n <= count:
        return list(range(n))
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, count)})


def with_passage_anchors(middle: list, passages, ends: list, near) -> list:
    """The guide's anchor poses and the passage proposals' (passages.PassageProposals), in
    order along its medial route; a pose near (the arrival tolerances) one of ``ends`` or an
    earlier one is the same node and left out. ``middle`` as it is without proposals."""
    if passages is None or not len(passages.configurations):
        return middle
    from twosr_drake.planning.passages import route_offsets

    along = route_offsets(passages.route, [q[:2] for q in middle]) if middle else np.zeros(0)
    items = sorted([(s, 0, i) for i, s in enumerate(along)]
                   + [(s, 1, j) for j, s in enumerate(passages.route_offsets_m)])
    out: list = []
    for _, proposed, i in items:
        q = passages.configurations[i, :3] if proposed else middle[i]
        if not any(near(q, p) for p in [*ends, *out]):
            out.append(np.asarray(q, dtype=float))
    return out


def passage_shapes(passages) -> list:
    """The passage proposals' shapes (reshape targets); [] without proposals."""
    return [] if passages is None else [_shape_key(s) for s in passages.shapes]


def plan_mode_graph(start_configuration, goal_configuration, obstacles, workspace, params: Params,
                    guide_configurations=None, key_indices=(), corridor=None,
                    start_temperatures_degC=None, passages=None) -> ExecutionPlan:
    """Search the (pose, shape) graph (module docstring) and return the controller's waypoints.

    Every move keeps margin.planning_margin_m (ExecutionPlan.margin_m and envelope_fraction
    say what the plan assumed). The search first plans at the last, smallest share of
    PlanningParams.margin.envelope_fractions (within planning.search.max_ompl_iterations: the plan
    of last resort). When that plan keeps a larger share's margins already (_Space.keeps: its
    paths are pushed toward the middle), it is returned as the largest such share's plan
    without another search (a second and third search made planning 5x dearer). Otherwise
    the larger shares are searched, largest first, each within
    planning.margin.ompl_iterations and a time ceiling of (1 + planning.margin.time_ratio) times
    that plan's expected duration (a share whose rest margin the start or the goal does not keep is
    skipped): the first plan found there is the one returned, so clearance is bought with
    at most that much time. Arguments (passages among them) and errors as
    _search_at_margin's (the last share's).
    """
    plan = params.planning
    fractions = plan.margin.envelope_fractions
    args = (start_configuration, goal_configuration, obstacles, workspace, params,
            guide_configurations, key_indices, corridor, start_temperatures_degC)
    fallback = _search_at_margin(*args, fractions[-1], plan.search.max_ompl_iterations, None,
                                 passages=passages)
    ceiling_s = (1.0 + plan.margin.time_ratio) * fallback.expected_duration_s
    ends = [np.asarray(q, dtype=float)[:5] for q in (start_configuration, goal_configuration)]
    spaces = [_Space(obstacles, workspace, params, f, _shape_key(ends[0][3:5]))
              for f in fractions[:-1]]
    for space in spaces:
        # The plan of last resort may keep a larger share already (its paths are pushed
        # toward the middle): then it is that share's plan, and no search is needed.
        if space.keeps(fallback):
            return dc.replace(fallback, margin_m=space.plan_margin_m(fallback.waypoints),
                              envelope_fraction=space.fraction)
    for space, fraction in zip(spaces, fractions[:-1]):
        # The start and the goal are given: a share whose rest margin one of them does not
        # keep has no plan.
        if not all(space.rest_check(_shape_key(q[3:5])).free(q[None, :3])[0] for q in ends):
            continue
        try:
            result = _search_at_margin(*args, fraction, plan.margin.ompl_iterations, ceiling_s,
                                       passages=passages)
        except PlanningError:
            continue
        if result.expected_duration_s <= ceiling_s and space.keeps_bent_margin(result):
            return result
    return fallback


def _search_at_margin(start_configuration, goal_configuration, obstacles, workspace,
                      params: Params, guide_configurations, key_indices, corridor,
                      start_temperatures_degC, envelope_fraction: float,
                      max_ompl_iterations: int, max_cost_s: float | None,
                      passages=None) -> ExecutionPlan:
    """The search at one share of the tracking envelope, within max_ompl_iterations (and
    max_cost_s: paths whose lower bound exceeds it are not searched).

    Args:
        start_configuration, goal_configuration: [x, y, theta, k1, k2].
        obstacles: shapely polygons, un-inflated (the manipulandum included).
        workspace: (x_min, y_min, x_max, y_max).
        params: search_*, rigid_*, execution_* of ``planning``; velocity limits, dkappa_min of
            ``control``; the thermal model.
        guide_configurations: (n, 5) VMMP's fitted configurations along the route, or None.
        key_indices: rows of guide_configurations that are Q* (their shapes are proposed first).
        corridor: shapely polygon around the Voronoi route that bounds the first OMPL query.
        start_temperatures_degC: [T1, T2] at the start; default ambient.
        envelope_fraction: the share of the tracking envelope the margins take
            (margin.planning_margin_m).
        max_ompl_iterations: the search's RRTConnect budget.
        max_cost_s: expected time beyond which no path counts, or None.
        passages: passages.PassageProposals where the guide sees no passage, or None: their
            poses become anchors (with the guide's, in order along the medial route) and their
            shapes reshape targets, after the goal's and the start's.

    Raises:
        PlanningError("execution", ...): no path within max_ompl_iterations, naming
            the farthest node reached (its pose and shape) and the move that was blocked there.
    """
    plan = params.planning
    start = np.asarray(start_configuration, dtype=float)[:5]
    space = _Space(obstacles, workspace, params, envelope_fraction, _shape_key(start[3:5]))
    goal = np.asarray(goal_configuration, dtype=float)[:5]
    temps0 = tuple(start_temperatures_degC) if start_temperatures_degC is not None else (
        params.thermal.ambient_degC,) * 2
    clock_thermal = ThermalClock(params, temps0)

    guide = (np.zeros((0, 5)) if guide_configurations is None
             else np.asarray(guide_configurations, dtype=float).reshape(-1, 5))
    # Anchors apart by more than the arrival tolerances (a nearer one is the same node).
    c = params.control

    def near(p, q) -> bool:
        return bool(np.hypot(*(q[:2] - p[:2])) <= c.position_tolerance_m
                    and abs(wrap_angle(q[2] - p[2])) <= c.angle_tolerance_rad)

    middle = []
    for q in (guide[i, :3] for i in _spread(len(guide), plan.search.max_anchors)):
        if not any(near(q, p) for p in [start[:3], goal[:3], *middle]):
            middle.append(q)
    middle = with_passage_anchors(middle, passages, [start[:3], goal[:3]], near)
    poses = [start[:3], *middle, goal[:3]]
    anchors = np.array(poses)
    goal_anchor = len(anchors) - 1
    start_shape, goal_shape = _shape_key(start[3:5]), _shape_key(goal[3:5])
    # Target shapes proposed for reshapes: the goal's, Q*'s, then the fitted ones (spread).
    proposals = [goal_shape, start_shape] + passage_shapes(passages)
    proposals += [_shape_key(guide[i, 3:5]) for i in key_indices]
    proposals += [_shape_key(guide[i, 3:5]) for i in _spread(len(guide), plan.search.max_anchors)]
    targets = []
    for s in proposals:
        if all(needs_reshape(s, t, params) for t in targets):
            targets.append(s)
        if len(targets) >= plan.search.max_shapes:
            break

    valid: dict = {}

    def valid_anchors(shape: tuple) -> np.ndarray:
        """(n,) True where the anchor's footprint in this shape keeps the margin (one batch)."""
        if shape not in valid:
            valid[shape] = space.rest_check(shape).free(anchors)
        return valid[shape]

    def node_ok(a: int, shape: tuple) -> bool:
        return bool(valid_anchors(shape)[a])

    def route_rank(shape: tuple) -> np.ndarray:
        """(n,) each anchor's place along the route among the anchors valid in this shape."""
        return np.cumsum(valid_anchors(shape))

    reshapes: dict = {}

    def reshape_ok(a: int, s_from: tuple, s_to: tuple) -> bool:
        key = (a, s_from, s_to)
        if key not in reshapes:
            configs = reshape_configurations(anchors[a], s_from, s_to, params)
            reshapes[key] = space.swing_clear(configs, s_to)
        return reshapes[key]

    # (shape, i, j) with i < j -> the move's Leg i -> j once found, None when an end collides,
    # else its RigidMove (planned without success so far; asking again resumes it).
    rigid: dict = {}

    def rigid_state(shape: tuple, a: int, b: int):
        """The move a -> b: its Leg (oriented a -> b), None, a RigidMove, or False (unasked)."""
        known = rigid.get((shape, min(a, b), max(a, b)), False)
        if isinstance(known, Leg) and a > b:
            return dc.replace(known, poses=known.poses[::-1])
        return known
    # shape -> (n, n) int8: 1 where the straight move between two anchors is free, 0 blocked,
    # -1 not checked yet.
    straight: dict = {}

    def straight_moves(shape: tuple, a: int) -> np.ndarray:
        """Row a: the straight moves from anchor a in this shape, the unchecked ones in one batch
        (only the nodes the search expands are checked: among many shapes and anchors most
        never are)."""
        known = straight.setdefault(shape, np.full((len(anchors), len(anchors)), -1, dtype=np.int8))
        todo = np.flatnonzero(known[a] < 0)
        todo = todo[todo != a]
        if len(todo):
            ok = moves_free(space.check(shape), np.tile(anchors[a], (len(todo), 1)), anchors[todo],
                            plan.execution.check_step_m)
            known[a, todo] = known[todo, a] = ok
        return known[a] > 0
    queries = 0
    work = RigidQueryStats()
    # Time along the guide route between anchors, for the estimate of a blocked straight move.
    bounds = straight_line_bounds_s(anchors, params)
    along = np.concatenate([[0.0], np.cumsum(bounds[np.arange(len(anchors) - 1),
                                                    np.arange(1, len(anchors))])])

    def goal_reached(a: int, shape: tuple) -> bool:
        return a == goal_anchor and not needs_reshape(shape, goal_shape, params)

    def dijkstra(relaxed: bool):
        """A* over known costs and optimistic estimates: (path, labels, cost) or None.

        A rigid move planned without success so far counts only when ``relaxed`` (the
        search asks again only where nothing else is left). A reshape's footprints are
        checked only when its node comes off the heap (most reshapes are never needed: each
        costs a minute or more).
        """
        source = (0, start_shape)
        best = {source: 0.0}
        labels = {}
        heap = [(bounds[0, goal_anchor], 0.0, 0, source, None, None, temps0)]
        tick = 1
        while heap:
            _, g, _, node, parent, edge, temps = heapq.heappop(heap)
            if node in labels:
                continue
            a, shape = node
            if edge is not None and edge[0] == "reshape" and not reshape_ok(a, edge[1], shape):
                # The node's best cost so far came through this reshape: forget it, so that a
                # dearer way to the node (a move elsewhere, the reshape made there) still counts.
                if best.get(node) == g:
                    del best[node]
                continue
            labels[node] = (temps, parent, edge)
            if goal_reached(a, shape):
                path = [node]
                while labels[path[-1]][1] is not None:
                    path.append(labels[path[-1]][1])
                return path[::-1], labels, g
            edges = []
            free = straight_moves(shape, a)
            rank = route_rank(shape)
            for b in range(len(anchors)):
                if b == a or not node_ok(b, shape):
                    continue
                known = rigid_state(shape, a, b)
                if known is None or (isinstance(known, RigidMove) and not relaxed):
                    continue
                if isinstance(known, Leg):
                    cost = known.duration_s
                elif free[b]:
                    cost = bounds[a, b]
                elif (not isinstance(known, RigidMove)
                      and abs(rank[b] - rank[a]) > plan.search.ompl_neighbours):
                    continue  # planned only between anchors near along the route
                else:
                    # No straight move: expect a detour as long as the route between.
                    cost = max(bounds[a, b], abs(along[b] - along[a]))
                edges.append(((b, shape), cost, ("rigid", shape, a, b), clock_thermal.cooled(temps, cost)))
            for t in targets:
                if not needs_reshape(shape, t, params):
                    continue
                to = _shape_key(supervised_shape(shape, t, params))
                if node_ok(a, to):
                    cost, after = clock_thermal.reshape(shape, to, temps)
                    edges.append(((a, to), cost, ("reshape", shape, to, a), after))
            for nxt, cost, step, after in edges:
                ng = g + cost
                if max_cost_s is not None and ng + bounds[nxt[0], goal_anchor] > max_cost_s:
                    continue
                if nxt not in labels and ng < best.get(nxt, math.inf):
                    # A reshape is checked only when it comes off the heap: until then it must
                    # not hide a dearer way to the same node (a failed one would block it).
                    if step[0] != "reshape":
                        best[nxt] = ng
                    heapq.heappush(heap, (ng + bounds[nxt[0], goal_anchor], ng, tick, nxt, node,
                                          step, after))
                    tick += 1
        return None

    def leg(shape: tuple, poses):
        poses = densify(poses, plan.waypoint.step_m, plan.waypoint.step_rad)
        return Leg("rigid", shape, poses, path_duration_s(poses, params))

    def evaluate(shape: tuple, a: int, b: int) -> bool:
        """Plan the rigid move a -> b (again, resuming it, when asked before); True if found."""
        nonlocal queries
        queries += 1
        key = (shape, min(a, b), max(a, b))
        move = rigid.get(key)
        if not isinstance(move, RigidMove):
            move = rigid[key] = RigidMove(space.check(shape), anchors[key[1]], anchors[key[2]],
                                          params, region=corridor)
        left = max_ompl_iterations - work.iterations
        poses = move.plan(max(1, min(plan.rigid.free_iterations, left)), work)
        if poses is not None:
            rigid[key] = leg(shape, poses)
        elif move.impossible:
            rigid[key] = None
        return poses is not None

    def checked_cost(edges) -> float:
        """Expected time of a path whose rigid moves are all checked."""
        temps, total = temps0, 0.0
        for edge in edges:
            if edge[0] == "rigid":
                seconds = rigid_state(edge[1], edge[2], edge[3]).duration_s
                temps = clock_thermal.cooled(temps, seconds)
            else:
                seconds, temps = clock_thermal.reshape(edge[1], edge[2], temps)
            total += seconds
        return total

    best_checked = None
    farthest = (math.inf, (0, start_shape), None)
    while True:
        found = dijkstra(relaxed=False)
        if found is None and any(isinstance(m, RigidMove) for m in rigid.values()):
            found = dijkstra(relaxed=True)
        if found is None:
            break
        path, labels, bound = found
        edges = [labels[n][2] for n in path[1:]]
        for e in edges:  # a free straight move is a leg as it is
            shape, a, b = e[1], e[2], e[3]
            if e[0] == "rigid" and rigid_state(shape, a, b) is False and straight[shape][a, b] > 0:
                rigid[(shape, min(a, b), max(a, b))] = leg(
                    shape, np.vstack([anchors[min(a, b)], anchors[max(a, b)]]))
        unchecked = [(e[1], e[2], e[3]) for e in edges if e[0] == "rigid"
                     and not isinstance(rigid_state(e[1], e[2], e[3]), Leg)]
        if not unchecked:
            best_checked = (path, labels, bound)
            break
        if best_checked is not None and best_checked[2] <= (1.0 + plan.search.suboptimality) * bound:
            break
        if work.iterations >= max_ompl_iterations:
            break
        for key in unchecked:
            if not evaluate(*key):
                rest = bounds[key[1], goal_anchor]
                if rest < farthest[0]:
                    farthest = (rest, (key[1], key[0]), key[2])
                break
        else:
            cost = checked_cost(edges)
            if best_checked is None or cost < best_checked[2]:
                best_checked = (path, dict(labels), cost)
    if best_checked is None:
        _, (a, shape), blocked = farthest
        pose = anchors[a]
        details = [f"searched: {work.iterations} RRTConnect iterations ({queries} moves checked, "
                   f"{work.queries} OMPL queries)",
                   f"stuck at anchor {a} of {len(anchors) - 1}, pose ({pose[0]:.3f}, {pose[1]:.3f}, "
                   f"{pose[2]:.2f} rad) in shape ({shape[0]:.1f}, {shape[1]:.1f}) 1/m"]
        if blocked is not None:
            details.append(f"blocked: the rigid move to anchor {blocked} at "
                           f"({anchors[blocked][0]:.3f}, {anchors[blocked][1]:.3f})")
        raise PlanningError("execution", "no rigid-move/reshape sequence reaches the goal",
                            pose=pose, details=details)
    path, labels, _ = best_checked
    return _assemble(path, labels, rigid_state, anchors, start, goal, clock_thermal, space,
                     params, queries, work.iterations)


def _assemble(path, labels, rigid_state, anchors, start, goal, clock_thermal, space, params,
              queries, iterations):
    """Waypoints, legs and the expected duration of a checked path."""
    legs, rows = [], [start]
    for node in path[1:]:
        edge = labels[node][2]
        if edge[0] == "rigid":
            leg = rigid_state(edge[1], edge[2], edge[3])
            check = space.check(leg.shape)
            # Towards the middle of the free space: poses clearer than the margin by less
            # than planning.rigid.push_target_m climb the clearance's gradient.
            target = space.margin(leg.shape, True) + params.planning.rigid.push_target_m

            def clearance(p, shape=leg.shape, target=target):
                return space.clearances(np.column_stack([p, np.tile(shape, (len(p), 1))]),
                                        target)

            poses = push_from_obstacles(check, leg.poses, clearance, params, target)
            leg = Leg("rigid", leg.shape, poses, path_duration_s(poses, params))
            legs.append(leg)
            rows.extend(np.c_[leg.poses[1:], np.tile(leg.shape, (len(leg.poses) - 1, 1))])
        else:
            _, s_from, s_to, a = edge
            legs.append(Leg("reshape", s_to, anchors[a][None], 0.0))
            rows.append(np.r_[anchors[a], s_to])
    rows[-1] = goal
    waypoints = distinct_waypoints(np.array(rows), params)
    # The expected duration along the waypoints as the controller gets them.
    temps, total, reshape_rows = clock_thermal.start, 0.0, []
    for w in range(1, len(waypoints)):
        a, b = waypoints[w - 1], waypoints[w]
        if needs_reshape(a[3:5], b[3:5], params):
            seconds, temps = clock_thermal.reshape(tuple(a[3:5]), tuple(b[3:5]), temps)
            reshape_rows.append(w)
        else:
            seconds = rigid_move_duration_s(a, b, params)
            temps = clock_thermal.cooled(temps, seconds)
        total += seconds
    clearances = waypoint_clearances_m(waypoints, space.obstacles, space.workspace, params)
    margin = space.plan_margin_m(waypoints)
    return ExecutionPlan(waypoints=waypoints, legs=legs, reshape_waypoints=reshape_rows,
                         min_clearance_m=float(clearances.min()), expected_duration_s=total,
                         rigid_queries=queries, ompl_iterations=iterations,
                         margin_m=margin, waypoint_clearances_m=clearances,
                         envelope_fraction=space.fraction)


def distinct_waypoints(waypoints, params: Params) -> np.ndarray:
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
