"""A scenario resolved into the plain data the stages of a run read: ``ScenarioView``.

    view = view_of(scenario)           # obstacles as polygons, start, goal, params, task, budget
    plan = plan_vmmp(view)             # the planner, the grasp rollout, the station and the
    station = MakeRobotStation(view)   # diagram builder take it (or a Scenario, resolved here)

``run_plan.prepare_run`` reads the scenario once, here, and hands the view down: the stages
do not call back into the scenario's methods (the walk of ``benchmarks/pipeline_walk.py``).
Every function that takes a view also takes a Scenario (``view_of`` resolves it), so callers
holding a Scenario keep working.
"""

from __future__ import annotations

import dataclasses as dc
import functools
from collections.abc import Iterable
from typing import TYPE_CHECKING

from shapely.geometry import Polygon

from twosr_drake.scenario import (
    Scenario,
    ScheduleStep,
    check_work,
    obstacle_polygons,
    placed_polygon,
    schedule_duration_s,
)

if TYPE_CHECKING:
    from pydrake.systems.analysis import SimulatorConfig

    from twosr_drake.noise import NoiseParams
    from twosr_drake.params import Params


@dc.dataclass(frozen=True)
class ScenarioView:
    """What a run reads from its scenario, resolved once (lists are copies of the scenario's;
    ``params``, ``noise`` and ``simulator_config`` are the scenario's own objects, shared, not
    copied: a stage must not change them, and a change to the scenario's shows in its views).

    Fields:
        name, random_seed, duration_s, params, noise, simulator_config: the scenario's.
        workspace_bounds: (x_min, y_min, x_max, y_max) of the floor (m).
        obstacles: the static obstacles as polygons (the object excluded).
        object_outline, object_pose: the manipulandum's outline (object frame) and pose
            [x, y, theta]; None without one.
        start: the initial configuration q0.
        start_temperatures_degC: the segments' temperatures at t = 0, or None (ambient).
        goal: the goal configuration, or None (a grasp task before its traverse is planned).
        grasp: whether the goal is a grasp of the object.
        transport_points: the transport path's four Bezier control points, or None.
        transport_speed_m_s: the object's speed along the path, or None.
        schedule: the open-loop schedule's steps (empty: none).
    """

    name: str
    random_seed: int
    duration_s: float | None
    params: Params
    noise: NoiseParams
    simulator_config: SimulatorConfig
    workspace_bounds: tuple[float, float, float, float]
    obstacles: tuple[Polygon, ...]
    object_outline: list[list[float]] | None
    object_pose: list[float] | None
    start: list[float]
    start_temperatures_degC: list[float] | None
    goal: list[float] | None
    grasp: bool
    transport_points: list[list[float]] | None
    transport_speed_m_s: float | None
    schedule: tuple[ScheduleStep, ...]

    @functools.cached_property
    def object_polygon(self) -> Polygon | None:
        """The object's outline placed at its pose (world); None without one. Derived from
        ``object_outline`` and ``object_pose`` (so a ``dc.replace`` of either cannot leave it
        stale), computed on first use and kept (the planner and the diagram builder read it
        often)."""
        if self.object_outline is None or self.object_pose is None:
            return None
        return placed_polygon(self.object_outline, self.object_pose)

    def planning_obstacles(self) -> list[Polygon]:
        """What the planner keeps clear of: the static obstacles and the object."""
        obstacles = list(self.obstacles)
        if self.object_polygon is not None:
            obstacles.append(self.object_polygon)
        return obstacles

    def schedule_duration_s(self) -> float:
        """Length of the open-loop schedule (s): its steps' durations summed (0 without one)."""
        return schedule_duration_s(self.schedule)

    def check_run_work(self, end_s: float, field: str = "duration_s") -> None:
        """Raise ConfigError on ``field`` when a run to ``end_s`` simulated seconds is more
        work than one run may be (``scenario.check_work`` of this view's parts)."""
        check_work(
            end_s,
            field,
            self.params,
            self.noise,
            grasp=self.grasp,
            max_step_size_s=self.simulator_config.max_step_size,
        )

    def with_goal(self, configuration: Iterable[float]) -> ScenarioView:
        """The run to ``configuration`` from the same start among the same obstacles and
        object: a grasp task's traverse (task.traverse_scenario's view)."""
        return dc.replace(
            self,
            goal=[float(v) for v in configuration],
            grasp=False,
            transport_points=None,
            transport_speed_m_s=None,
        )


def view_of(scenario: Scenario | ScenarioView) -> ScenarioView:
    """The view of a scenario (a view is returned as it is)."""
    if isinstance(scenario, ScenarioView):
        return scenario
    ws, m, transport = scenario.workspace, scenario.manipulandum, scenario.transport
    return ScenarioView(
        name=scenario.name,
        random_seed=scenario.random_seed,
        duration_s=scenario.duration_s,
        params=scenario.params,
        noise=scenario.noise,
        simulator_config=scenario.simulator_config,
        workspace_bounds=(ws.x_min, ws.y_min, ws.x_max, ws.y_max),
        obstacles=tuple(obstacle_polygons(scenario.obstacles)),
        object_outline=None if m is None else [list(p) for p in m.outline],
        object_pose=None if m is None else list(m.pose),
        start=list(scenario.initial_configuration),
        start_temperatures_degC=(
            None
            if scenario.initial_temperatures_degC is None
            else list(scenario.initial_temperatures_degC)
        ),
        goal=None if scenario.goal.configuration is None else list(scenario.goal.configuration),
        grasp=scenario.goal.grasp,
        transport_points=None if transport is None else [list(p) for p in transport.control_points],
        transport_speed_m_s=None if transport is None else transport.speed_m_s,
        schedule=tuple(scenario.schedule),
    )
