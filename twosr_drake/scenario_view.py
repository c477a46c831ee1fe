"""A scenario resolved into the plain data the stages of a run read: ``ScenarioView``.

    view = view_of(scenario)                 # obstacles as polygons, start, goal, params, task
    grasp = rollout_grasp_bend(view)         # the stages of run_plan.prepare_run take the view
    plan = plan_vmmp(traverse_scenario(view, grasp))
    station = MakeRobotStation(view)

``run_plan.prepare_run`` reads the scenario once, here, and hands the view to each stage at
its entry; a stage hands its own helpers the plain values they need (obstacles, poses,
params). The view has no methods: what a stage derives from the scenario (the planning
obstacles, the object's placed polygon, the schedule's length) is a field, computed once by
``view_of``, so no stage calls back into this module (the walk of
``benchmarks/pipeline_walk.py``: a function receiving a view is a stop in its module).

The convention: a stage of the run path takes a ``ScenarioView`` only (typed so, and mypy
checks its callers). A function also called with a loaded Scenario from outside the run path
(the public entry points ``planning.plan_vmmp`` and ``plan_guide``,
``diagrams.station.MakeRobotStation`` and ``MakeHardwareStationInterface``,
``diagrams.simulation.run_simulation``; the reports' and the animation's helpers
``task.reference_path``, ``meshcat_scene.draw_static``, ``run_plan.needs_plan`` and
``default_duration_s``) takes ``Scenario | ScenarioView`` and resolves a Scenario, and only a
Scenario, with ``view_of``: the view a stage hands it is used as it is, so the run's view is
not resolved again. ``task.traverse_scenario`` returns what it is given (a Scenario's traverse
is a Scenario: the tests' planner cases read it as one). ``load_scenario``, ``prepare_run``,
``simulate`` and ``make_simulation_diagram`` take the Scenario (or the RunPlan) itself. A
function reading only what both carry (``random_seed``, ``noise``, ``params``:
``diagrams.simulation.randomize_context``) takes either and resolves nothing.
"""

from __future__ import annotations

import dataclasses as dc
from typing import TYPE_CHECKING

from shapely.geometry import Polygon

from twosr_drake.grasping import object_polygon
from twosr_drake.scenario import (
    Scenario,
    ScheduleStep,
    obstacle_polygons,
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
        object_polygon: the outline placed at the pose (world); None without one.
        planning_obstacles: what the planner keeps clear of: ``obstacles``, then
            ``object_polygon`` when there is one.
        start: the initial configuration q0.
        start_temperatures_degC: the segments' temperatures at t = 0, or None (ambient).
        goal: the goal configuration, or None (a grasp task before its traverse is planned).
        grasp: whether the goal is a grasp of the object.
        transport_points: the transport path's four Bezier control points, or None.
        transport_speed_m_s: the object's speed along the path, or None.
        schedule: the open-loop schedule's steps (empty: none).
        schedule_duration_s: the schedule's length (s): its steps' durations summed (0
            without one).

    ``object_polygon``, ``planning_obstacles`` and ``schedule_duration_s`` are derived from
    the fields before them: a ``dc.replace`` of the obstacles, the object or the schedule must
    pass them too (or make the view from a changed scenario with ``view_of``).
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
    object_polygon: Polygon | None
    planning_obstacles: tuple[Polygon, ...]
    start: list[float]
    start_temperatures_degC: list[float] | None
    goal: list[float] | None
    grasp: bool
    transport_points: list[list[float]] | None
    transport_speed_m_s: float | None
    schedule: tuple[ScheduleStep, ...]
    schedule_duration_s: float


def view_of(scenario: Scenario) -> ScenarioView:
    """The view of a loaded scenario (module docstring: a caller holding a view uses it as it
    is)."""
    ws, m, transport = scenario.workspace, scenario.manipulandum, scenario.transport
    obstacles = tuple(obstacle_polygons(scenario.obstacles))
    placed = None if m is None else object_polygon(m.outline, m.pose)
    return ScenarioView(
        name=scenario.name,
        random_seed=scenario.random_seed,
        duration_s=scenario.duration_s,
        params=scenario.params,
        noise=scenario.noise,
        simulator_config=scenario.simulator_config,
        workspace_bounds=(ws.x_min, ws.y_min, ws.x_max, ws.y_max),
        obstacles=obstacles,
        object_outline=None if m is None else [list(p) for p in m.outline],
        object_pose=None if m is None else list(m.pose),
        object_polygon=placed,
        planning_obstacles=obstacles if placed is None else (*obstacles, placed),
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
        schedule_duration_s=schedule_duration_s(scenario.schedule),
    )
