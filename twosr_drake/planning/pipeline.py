"""The VMMP pipeline: scenario in, the controller's waypoints out, every stage's output kept.

    plan = plan_vmmp(load_scenario("scenarios/heart_1.yaml"))
    plan.waypoints               # (w, 5), what VmmpTrajectorySource feeds the controller
    plan.expected_duration_s     # the search's estimate of the execution time
    plan.key_configurations      # Q*, (k, 5), the straight start shape first
    plan.timings_s               # wall time per stage

Stages (paper section 4): 1 Voronoi analysis, 2 traversable subgraph (Lemma 1), 3 control-point
paths, 4 coordination, 5 smoothing and resampling, 6 configuration fitting, 7 key
configurations; stages 3-7 are the guide of the execution stage, not in the paper
(twosr_drake.planning.modegraph): a search over (pose, shape) nodes whose rigid moves and
reshapes minimize the expected execution time. A guide stage that fails, or a fit beyond
planning.fit.residual_limit_m, is recorded in ``guide_errors`` and no longer ends the plan.

The manipulandum counts as an obstacle. A stage that cannot produce its output raises
PlanningError naming it and where, with the outputs of the stages that ran.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import time
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

import networkx as nx
import numpy as np
import shapely

from twosr_drake.params import Params
from twosr_drake.scenario_view import ScenarioView, view_of

if TYPE_CHECKING:
    from twosr_drake.scenario import Scenario
from twosr_drake.planning.coordination import CoordinatedPaths, coordinate_paths
from twosr_drake.planning.errors import PlanningError
from twosr_drake.planning.execution import needs_reshape
from twosr_drake.planning.fitting import FitResult, fit_configurations
from twosr_drake.planning.keyconfigs import key_configurations
from twosr_drake.planning.modegraph import ExecutionPlan, plan_mode_graph
from twosr_drake.planning.passages import PassageProposals, passage_proposals
from twosr_drake.planning.paths import ControlPointPaths, plan_control_point_paths
from twosr_drake.planning.smoothing import SmoothedPaths, smooth_route
from twosr_drake.planning.traversable import clearance_threshold, traversable_subgraph
from twosr_drake.planning.voronoi import FreeSpace, build_voronoi_graph, free_space

STAGES = (
    "voronoi",
    "traversable",
    "paths",
    "coordination",
    "smoothing",
    "fitting",
    "keyconfigs",
    "execution",
)


@dc.dataclass
class VmmpPlan:
    """Everything the planner produced for one scenario.

    Fields:
        params: the parameters used.
        space: free space with the clearance queries (obstacles un-inflated, m).
        graph: G, the generalized Voronoi graph (stage 1).
        traversable: G^, its Lemma-1 subgraph (stage 2).
        control_paths: targets, projections, entry vertex, Dijkstra guidance (stage 3).
        coordinated: raw rear-driven control-point samples (stage 4).
        smoothed: smoothed, equally resampled paths (stage 5).
        front: the leading LU, "head" or "tail" (stage 3).
        fit: the configuration fit of stage 6 (configurations, residuals, solve times).
            control_paths, coordinated, smoothed, front and fit are None from the guide stage
            that failed on (guide_errors says which).
        key_indices: indices into ``configurations`` of key_configurations[1:] (stage 7):
            key_configurations[0] is the start pose in the straight shape, and
            key_configurations[i + 1] is configurations[key_indices[i]]; [] without Q*.
        key_configurations: Q*, (k, 5), the start configuration first (the start pose in the
            straight shape alone without Q*).
        execution: the shape blocks and waypoints of the execution stage.
        timings_s: stage name -> wall time (s).
        guide_errors: PlanningErrors of guide stages (3-7) that failed or missed their limits
            without ending the plan (a fit beyond planning.fit.residual_limit_m, say).
        passages: the poses and shapes the free space proposed to the search
            (passages.passage_proposals): when the goal's shape differs from the start's, or
            the guide found no route (stage 3) and the search none without them; else None.
    """

    params: Params
    space: FreeSpace
    graph: nx.Graph
    traversable: nx.Graph
    control_paths: ControlPointPaths | None
    coordinated: CoordinatedPaths | None
    smoothed: SmoothedPaths | None
    front: str | None
    fit: FitResult | None
    key_indices: list[int]
    key_configurations: np.ndarray
    execution: ExecutionPlan
    timings_s: dict[str, float]
    guide_errors: list[PlanningError] = dc.field(default_factory=list)
    passages: PassageProposals | None = None

    @property
    def waypoints(self) -> np.ndarray:
        """(w, 5) the controller's waypoints, the start first and the scenario's goal last."""
        return self.execution.waypoints

    @property
    def expected_duration_s(self) -> float:
        """The search's estimate of the execution time (s): motion plus reshapes."""
        return self.execution.expected_duration_s

    @property
    def margin_m(self) -> float:
        """The clearance (m) every rigid move and reshape of the execution stage was made to
        keep: what the plan assumed of the closed loop's tracking."""
        return self.execution.margin_m

    @property
    def min_clearance_m(self) -> float:
        """What the plan keeps (m): the smallest wheel-inclusive clearance of every footprint
        the controller's moves pass through, reshape swings included."""
        return self.execution.min_clearance_m

    @property
    def waypoint_clearances_m(self) -> np.ndarray:
        """(w,) wheel-inclusive clearance (m) of each waypoint and of the move into it, from
        the waypoint before (entry 0: the start alone); the obstacles, the manipulandum and
        the walls count."""
        return self.execution.waypoint_clearances_m

    @property
    def configurations(self) -> np.ndarray | None:
        """Fitted configurations (n, 5), one per resampled path point; None without a fit."""
        return None if self.fit is None else self.fit.configurations

    @property
    def fit_residuals_m(self) -> np.ndarray | None:
        """(n, 3) distances of the [front, middle, rear] control points to their targets (m);
        None without a fit."""
        return None if self.fit is None else self.fit.residuals_m

    @property
    def raw_paths(self) -> dict[str, np.ndarray] | None:
        """name -> (n, 2) control-point samples before smoothing (front, middle, rear); None
        without stage 4."""
        c = self.coordinated
        return None if c is None else {"front": c.front, "middle": c.middle, "rear": c.rear}

    @property
    def smoothed_paths(self) -> dict[str, np.ndarray] | None:
        """name -> (n, 2) smoothed and resampled control-point paths (equal n); None without
        stage 5."""
        s = self.smoothed
        return None if s is None else {"front": s.front, "middle": s.middle, "rear": s.rear}

    @property
    def total_time_s(self) -> float:
        return float(sum(self.timings_s.values()))


def scenario_obstacles(scenario: Scenario) -> list:
    """The scenario's obstacles for planning: the static polygons and the manipulandum."""
    return list(view_of(scenario).planning_obstacles)


@dc.dataclass(frozen=True)
class GuideResult:
    """VMMP's stages 1-7 (plan_guide): the guide of the execution search.

    Fields:
        params: the parameters used.
        timings_s: stage name -> wall time (s), for the stages that ran.
        guide_errors: PlanningErrors of the guide stages (3-7) that failed or missed their
            limits (as VmmpPlan.guide_errors).
        space, graph, traversable: stages 1 and 2 (as VmmpPlan's).
        control_paths, coordinated, smoothed, fit, key_indices, key_configurations: stages
            3-7 (as VmmpPlan's); None from the guide stage that failed on.
    """

    params: Params
    timings_s: dict[str, float]
    guide_errors: list[PlanningError]
    space: FreeSpace
    graph: nx.Graph
    traversable: nx.Graph
    control_paths: ControlPointPaths | None = None
    coordinated: CoordinatedPaths | None = None
    smoothed: SmoothedPaths | None = None
    fit: FitResult | None = None
    key_indices: list[int] | None = None
    key_configurations: np.ndarray | None = None

    def stage_outputs(self) -> dict[str, Any]:
        """Field name -> value of every output that was computed (None left out): what a
        PlanningError's ``partial`` and the failure figures take."""
        return {
            f.name: getattr(self, f.name)
            for f in dc.fields(self)
            if getattr(self, f.name) is not None
        }


def plan_guide(scenario: Scenario | ScenarioView, params: Params | None = None) -> GuideResult:
    """VMMP's stages 1-7 alone (the guide of plan_vmmp, without the execution search).

    Raises PlanningError when stage 1 or 2 finds no passage (with the outputs so far, params
    and timings_s among them, in ``partial``); a later stage that fails is a guide error, and
    its output and the later ones are None.

    ``scenario``: a Scenario (resolved here, once) or its view (plan_vmmp's, prepare_run's).
    """
    view = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    params = params if params is not None else view.params
    if view.goal is None:
        raise PlanningError("paths", "the scenario has no goal configuration to plan to")
    q_start = np.asarray(view.start, dtype=float)
    q_goal = np.asarray(view.goal, dtype=float)
    bounds = view.workspace_bounds
    obstacles = list(view.planning_obstacles)
    timings: dict[str, float] = {}

    clock = time.perf_counter()
    space = free_space(bounds, obstacles, params.planning)
    graph = build_voronoi_graph(space, params.planning)
    timings["voronoi"] = time.perf_counter() - clock
    if graph.number_of_edges() == 0:
        raise PlanningError(
            "voronoi",
            "the free space has no Voronoi edges (no room to move)",
            partial=dict(params=params, timings_s=timings, space=space, graph=graph),
        )

    clock = time.perf_counter()
    traversable = traversable_subgraph(graph, space, params)
    timings["traversable"] = time.perf_counter() - clock
    if traversable.number_of_edges() == 0:
        raise PlanningError(
            "traversable",
            "no passage keeps clearance >= tau = "
            f"{clearance_threshold(params):.3f} m from the inflated obstacles",
            partial=dict(
                params=params, timings_s=timings, space=space, graph=graph, traversable=traversable
            ),
        )

    guide_errors: list[PlanningError] = []
    control = coordinated = smoothed = fit = keys = None
    try:
        clock = time.perf_counter()
        control = plan_control_point_paths(traversable, space, q_start, q_goal, params)
        timings["paths"] = time.perf_counter() - clock

        clock = time.perf_counter()
        coordinated = coordinate_paths(control, space, q_goal, params)
        timings["coordination"] = time.perf_counter() - clock

        clock = time.perf_counter()
        smoothed = smooth_route(coordinated, space, params)
        timings["smoothing"] = time.perf_counter() - clock

        clock = time.perf_counter()
        fit = fit_configurations(
            smoothed.front,
            smoothed.middle,
            smoothed.rear,
            q_start,
            front=control.front,
            params=params,
        )
        timings["fitting"] = time.perf_counter() - clock
        worst = float(fit.residuals_m.max())
        if not worst <= params.planning.fit.residual_limit_m:
            n = int(np.argmax(fit.residuals_m.max(axis=1)))
            guide_errors.append(
                PlanningError(
                    "fitting",
                    f"control-point residual {worst * 1e3:.1f} mm at sample {n} exceeds "
                    f"{params.planning.fit.residual_limit_m * 1e3:.1f} mm (the guide proposes the "
                    "fit's other poses and shapes)",
                    pose=fit.configurations[n, :3],
                )
            )

        clock = time.perf_counter()
        keys = key_configurations(fit.configurations, params=params, start_configuration=q_start)
        timings["keyconfigs"] = time.perf_counter() - clock
    except PlanningError as error:
        guide_errors.append(error)
    return GuideResult(
        params=params,
        timings_s=timings,
        guide_errors=guide_errors,
        space=space,
        graph=graph,
        traversable=traversable,
        control_paths=control,
        coordinated=coordinated,
        smoothed=smoothed,
        fit=fit,
        key_indices=None if keys is None else list(keys.indices),
        key_configurations=None if keys is None else np.asarray(keys.configurations),
    )


def plan_vmmp(
    scenario: Scenario | ScenarioView,
    params: Params | None = None,
    *,
    on_planning_error: Callable[[PlanningError, ScenarioView], Iterable[str]] | None = None,
) -> VmmpPlan:
    """Plan the motion and morphology from the scenario's start to its goal configuration.

    Stages 1-2 must find a traversable passage; stages 3-7 are VMMP's guide (a route, fitted
    configurations, key configurations), and a stage among them that fails, or a fit that
    misses planning.fit.residual_limit_m, no longer ends the plan: the execution stage's mode-graph
    search (twosr_drake.planning.modegraph) proposes fewer poses and shapes then and plans
    its rigid moves in the whole workspace.

    A plan that must reshape gets the free space's passage proposals at once: the guide's
    poses along a narrow route seldom leave room for the swing. Where the guide saw no route
    wider than tau, the search tries without them first (its direct moves are faster where
    they are found), then with them.

    Args:
        scenario: a loaded Scenario (workspace, obstacles, manipulandum, initial and goal
            configurations, optional initial temperatures), or its view
            (twosr_drake.scenario_view: what run_plan.prepare_run hands on); a Scenario is
            resolved here, once.
        params: overrides scenario.params when given.
        on_planning_error: called as ``on_planning_error(error, view)`` on a PlanningError
            (``view``: the view planned); the error is raised again with the detail lines it
            returns (PlanningError.extended): ``twosr`` draws the stages that ran.

    Raises:
        PlanningError: naming the stage and where, with ``partial`` holding every stage's
            output that was computed: no traversable passage, or no rigid-move/reshape
            sequence reaches the goal (its details then end with the guide's errors).
    """
    view = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    try:
        return _plan_vmmp(view, params)
    except PlanningError as error:
        if on_planning_error is None:
            raise
        raise error.extended(on_planning_error(error, view)) from error


def _plan_vmmp(view: ScenarioView, params: Params | None) -> VmmpPlan:
    """plan_vmmp of a view."""
    guide = plan_guide(view, params)
    params = guide.params
    q_start = np.asarray(view.start, dtype=float)
    q_goal = np.asarray(view.goal, dtype=float)
    bounds = view.workspace_bounds
    corridor = None
    if guide.smoothed is not None and len(guide.smoothed.middle) > 1:
        # The route from the start's body frame through the smoothed middle path to the goal's.
        route = np.vstack([q_start[:2], guide.smoothed.middle, q_goal[:2]])
        corridor = shapely.LineString(route).buffer(params.planning.rigid.corridor_half_width_m)
    search = functools.partial(
        plan_mode_graph,
        q_start,
        q_goal,
        list(view.planning_obstacles),
        bounds,
        params,
        guide_configurations=None if guide.fit is None else guide.fit.configurations,
        key_indices=guide.key_indices or (),
        corridor=corridor,
        start_temperatures_degC=view.start_temperatures_degC,
    )

    timings = dict(guide.timings_s)
    passages: PassageProposals | None = None
    proposed = needs_reshape(q_start[3:5], q_goal[3:5], params)
    if proposed:
        passages = _passage_proposals(guide, q_start, q_goal, timings)
    clock = time.perf_counter()
    try:
        try:
            execution = search(passages=passages)
        except PlanningError:
            if proposed or guide.control_paths is not None:
                raise
            proposed, passages = True, _passage_proposals(guide, q_start, q_goal, timings)
            execution = search(passages=passages)
    except PlanningError as error:
        timings["execution"] = time.perf_counter() - clock
        lines = [
            line
            for g in guide.guide_errors
            for line in (f"guide: {g.summary}", *(f"  {d}" for d in g.details))
        ]
        outputs = {**guide.stage_outputs(), "timings_s": timings}
        if proposed:
            outputs["passages"] = passages
        raise error.extended(details=lines, partial=outputs) from error
    timings["execution"] = time.perf_counter() - clock

    keys = guide.key_configurations
    return VmmpPlan(
        params=params,
        space=guide.space,
        graph=guide.graph,
        traversable=guide.traversable,
        control_paths=guide.control_paths,
        coordinated=guide.coordinated,
        smoothed=guide.smoothed,
        front=None if guide.control_paths is None else guide.control_paths.front,
        fit=guide.fit,
        key_indices=list(guide.key_indices or []),
        key_configurations=(
            keys if keys is not None else np.atleast_2d(np.r_[q_start[:3], 0.0, 0.0])
        ),
        execution=execution,
        timings_s=timings,
        guide_errors=guide.guide_errors,
        passages=passages,
    )


def _passage_proposals(
    guide: GuideResult, q_start: np.ndarray, q_goal: np.ndarray, timings_s: dict[str, float]
) -> PassageProposals | None:
    """passages.passage_proposals on the guide's Voronoi graph, timed in ``timings_s``."""
    clock = time.perf_counter()
    found = passage_proposals(guide.graph, guide.space, q_start, q_goal, guide.params)
    timings_s["passages"] = time.perf_counter() - clock
    return found
