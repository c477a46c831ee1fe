"""Scenarios: typed dataclasses loaded from YAML, validated with errors naming file and field.

A scenario file holds either one scenario at its top level or several under names, as in
Drake's ``hardware_sim`` example. Inline YAML overrides are applied on top:

    scenario = load_scenario("scenarios/open_floor.yaml")
    scenario = load_scenario("my_runs.yaml", scenario_name="fast", overrides="duration_s: 30")

The YAML names are portable between tools::

    random_seed: 0
    workspace: {x_min: -0.7, x_max: 0.4, y_min: -1.0, y_max: 0.55}
    obstacles:
      - vertices: [[0.0, 0.1], [0.16, 0.1], [0.16, 0.2], [0.0, 0.2]]
    manipulandum: {outline: [[x, y], ...], pose: [x, y, theta]}   # outline in the object frame
    initial_configuration: [x, y, theta, kappa1, kappa2]
    goal: {configuration: [x, y, theta, kappa1, kappa2]}    # or {grasp: true} with transport:
    transport: {control_points: [[x, y], [x, y], [x, y], [x, y]], speed_m_s: 0.06}
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path
from typing import List, Optional

import numpy as np
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig
import shapely
from shapely.affinity import affine_transform
from shapely.geometry import Polygon, box
from shapely.validation import explain_validity

from twosr_drake.errors import ConfigError
from twosr_drake.noise import NoiseParams
from twosr_drake.params import Params
from twosr_drake.yaml_io import load_typed


@dc.dataclass
class Workspace:
    """Rectangular floor region the robot must stay in (m)."""

    x_min: float = -0.7
    x_max: float = 0.4
    y_min: float = -1.0
    y_max: float = 0.55

    def polygon(self) -> Polygon:
        return box(self.x_min, self.y_min, self.x_max, self.y_max)


@dc.dataclass
class Obstacle:
    """A static polygonal obstacle; vertices in the world frame (m), in order, not repeated."""

    vertices: List[List[float]] = dc.field(default_factory=list)


@dc.dataclass
class Manipulandum:
    """The object to grasp: a closed outline in its own frame and its pose [x, y, theta]."""

    outline: List[List[float]] = dc.field(default_factory=list)
    pose: List[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dc.dataclass
class Goal:
    """What the robot should reach: a target configuration, or (later) a grasp of the object.

    Args:
        configuration: target q* = [x, y, theta, kappa1, kappa2].
        grasp: grasp the manipulandum instead of reaching a configuration.
    """

    configuration: Optional[List[float]] = None
    grasp: bool = False


@dc.dataclass
class Transport:
    """Where to push the grasped object: a cubic Bezier path and a speed (paper 5.3).

    Args:
        control_points: the curve's four control points [[x, y] x 4] (world, m); the first
            is the object's position, the last the path's end. The grasp pushes along the
            path's start heading (from the first control point toward the second).
        speed_m_s: the object's commanded speed along the path (6 cm/s in the paper).
    """

    control_points: List[List[float]] = dc.field(default_factory=list)
    speed_m_s: float = 0.06


@dc.dataclass
class ScheduleStep:
    """One step of an open-loop command schedule, held for ``duration_s``.

    Args:
        duration_s: how long the step lasts.
        velocity_command: [v_x, v_y, omega, v1, v2] (m/s, rad/s).
        stiffness: per-segment stiffness [s1, s2] (0 rigid, 1 flexible).
    """

    duration_s: float = 1.0
    velocity_command: List[float] = dc.field(default_factory=lambda: [0.0] * 5)
    stiffness: List[float] = dc.field(default_factory=lambda: [0.0, 0.0])


@dc.dataclass
class Scenario:
    """One simulation or hardware run.

    Args:
        name: a human label for reports.
        random_seed: seeds every random draw of the run, so a run is reproducible.
        workspace: floor bounds.
        obstacles: static obstacles.
        manipulandum: optional object to grasp.
        initial_configuration: q at t = 0.
        initial_temperatures_degC: optional [T1, T2] of both bridge segments at t = 0 (alloy
            and sensor); default the thermal model's ambient temperature. Simulation only: the
            real robot reports its own.
        goal: the target.
        transport: with ``goal: {grasp: true}``, the path to push the grasped object along.
        schedule: optional open-loop command schedule (replayed instead of a controller).
        duration_s: simulated time budget; when absent, a closed loop that follows a VMMP plan
            gets the plan's expected duration times planning.duration_margin, any other run
            DEFAULT_DURATION_S (diagrams/simulation.py: default_duration_s).
        simulator_config: Drake's integrator settings.
        params: parameter overrides for this run.
        noise: the noisy twin (twosr_drake.noise): off by default; ``{preset: measured}``
            gives the real robot's measured slip, loop period and assumed sensor noise.
    """

    name: str = "scenario"
    random_seed: int = 0
    workspace: Workspace = dc.field(default_factory=Workspace)
    obstacles: List[Obstacle] = dc.field(default_factory=list)
    manipulandum: Optional[Manipulandum] = None
    initial_configuration: List[float] = dc.field(default_factory=lambda: [0.0] * 5)
    initial_temperatures_degC: Optional[List[float]] = None
    goal: Goal = dc.field(default_factory=Goal)
    transport: Optional[Transport] = None
    schedule: List[ScheduleStep] = dc.field(default_factory=list)
    duration_s: Optional[float] = None
    simulator_config: SimulatorConfig = dc.field(default_factory=lambda: SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=1e-4, max_step_size=0.1,
        use_error_control=True))
    params: Params = dc.field(default_factory=Params)
    noise: NoiseParams = dc.field(default_factory=NoiseParams)

    def obstacle_polygons(self) -> list[Polygon]:
        """Static obstacles as shapely polygons (the manipulandum excluded)."""
        return [Polygon(o.vertices) for o in self.obstacles]

    def manipulandum_polygon(self) -> Polygon | None:
        """The manipulandum outline placed at its pose, in the world frame."""
        if self.manipulandum is None:
            return None
        x, y, theta = self.manipulandum.pose
        c, s = math.cos(theta), math.sin(theta)
        return affine_transform(Polygon(self.manipulandum.outline), [c, -s, s, c, x, y])

    def schedule_duration_s(self) -> float:
        return float(sum(step.duration_s for step in self.schedule))


def _check_vector(values, n: int, field: str) -> np.ndarray:
    if values is None or len(values) != n:
        got = "nothing" if values is None else f"{len(values)} values"
        raise ConfigError(field, f"needs {n} values, got {got}")
    return np.asarray(values, dtype=float)


def _check_polygon(vertices, field: str) -> Polygon:
    if len(vertices) < 3 or any(len(v) != 2 for v in vertices):
        raise ConfigError(field, "a polygon needs at least 3 [x, y] vertices")
    pts = np.asarray(vertices, dtype=float)
    if np.allclose(pts[0], pts[-1]):
        raise ConfigError(field, "do not repeat the first vertex at the end; polygons close themselves")
    poly = Polygon(pts)
    if not poly.is_valid or poly.area <= 0:
        raise ConfigError(field, f"polygon is not simple ({explain_validity(poly)})")
    return poly


def _check_configuration(values, field: str, params: Params) -> np.ndarray:
    q = _check_vector(values, 5, field)
    limit = params.robot.curvature_limit_per_m
    for j in (0, 1):
        if abs(q[3 + j]) > limit:
            raise ConfigError(f"{field}[{3 + j}]",
                              f"curvature {q[3 + j]:.3f} 1/m is past the cable-chain limit +-{limit:.3f} 1/m")
    return q


def _check_simulator_config(config: SimulatorConfig) -> None:
    """Reject what ApplySimulatorConfig would only reject (or misuse) once the run starts."""
    schemes = GetIntegrationSchemes()
    if config.integration_scheme not in schemes:
        raise ConfigError("simulator_config.integration_scheme",
                          f"unknown scheme {config.integration_scheme!r}; Drake knows {schemes}")
    for name in ("max_step_size", "accuracy"):
        if not getattr(config, name) > 0:
            raise ConfigError(f"simulator_config.{name}", f"must be > 0, got {getattr(config, name)!r}")
    if config.target_realtime_rate < 0:
        raise ConfigError("simulator_config.target_realtime_rate", "must be >= 0 (0 runs unpaced)")


def _check_transport(scenario: Scenario) -> None:
    transport = scenario.transport
    if not scenario.goal.grasp:
        raise ConfigError("transport", "transport needs goal: {grasp: true}")
    points = transport.control_points
    if len(points) != 4 or any(len(p) != 2 for p in points):
        raise ConfigError("transport.control_points", "needs 4 [x, y] control points (a cubic Bezier)")
    pts = np.asarray(points, dtype=float)
    start = np.asarray(scenario.manipulandum.pose[:2], dtype=float)
    tolerance = scenario.params.transport.goal_tolerance_m
    if np.hypot(*(pts[0] - start)) > tolerance:
        raise ConfigError("transport.control_points[0]",
                          f"must be the object's position {start.tolist()} (within {tolerance} m)")
    if np.hypot(*(pts[1] - pts[0])) <= 0:
        raise ConfigError("transport.control_points[1]",
                          "must differ from the first point: together they set the push direction")
    if np.hypot(*(pts[3] - pts[0])) <= tolerance:
        raise ConfigError("transport.control_points[3]",
                          f"the path must end more than {tolerance} m from the object")
    if not (math.isfinite(transport.speed_m_s) and transport.speed_m_s > 0):
        raise ConfigError("transport.speed_m_s", f"must be > 0, got {transport.speed_m_s!r}")
    if not scenario.workspace.polygon().contains(shapely.Point(pts[3])):
        raise ConfigError("transport.control_points[3]", "the path ends outside the workspace")
    from twosr_drake.grasping import GraspError
    from twosr_drake.task import grasp_plan

    try:
        grasp_plan(scenario)
    except GraspError as e:
        raise ConfigError("goal.grasp", str(e)) from None


def validate_scenario(scenario: Scenario) -> None:
    """Raise ConfigError naming the field when the scenario cannot be run."""
    from twosr_drake.geometry import robot_geometry

    params = scenario.params
    try:
        params.validate()
    except ConfigError as e:
        # In a scenario file the parameter sections sit under ``params``.
        raise ConfigError(f"params.{e.field}", e.reason) from None
    _check_simulator_config(scenario.simulator_config)
    scenario.noise.validate("noise", params.control.control_period_s)
    ws = scenario.workspace
    if not (ws.x_max > ws.x_min and ws.y_max > ws.y_min):
        raise ConfigError("workspace", "needs x_max > x_min and y_max > y_min")
    polygons = [_check_polygon(o.vertices, f"obstacles[{i}].vertices")
                for i, o in enumerate(scenario.obstacles)]
    if scenario.manipulandum is not None:
        _check_polygon(scenario.manipulandum.outline, "manipulandum.outline")
        _check_vector(scenario.manipulandum.pose, 3, "manipulandum.pose")
        polygons.append(scenario.manipulandum_polygon())
    q0 = _check_configuration(scenario.initial_configuration, "initial_configuration", params)
    footprint = robot_geometry(q0, params.robot).footprint()
    for i, poly in enumerate(polygons):
        if footprint.intersects(poly):
            what = f"obstacles[{i}]" if i < len(scenario.obstacles) else "the manipulandum"
            raise ConfigError("initial_configuration", f"the robot starts in collision with {what}")
    if not ws.polygon().contains(footprint):
        raise ConfigError("initial_configuration", "the robot starts outside the workspace")
    if scenario.initial_temperatures_degC is not None:
        temperatures = _check_vector(scenario.initial_temperatures_degC, 2, "initial_temperatures_degC")
        fsm = params.fsm
        if np.any(temperatures < fsm.sensor_min_degC) or np.any(temperatures > fsm.max_temperature_degC):
            raise ConfigError("initial_temperatures_degC",
                              f"must lie in [{fsm.sensor_min_degC}, {fsm.max_temperature_degC}] degC")
    goal = scenario.goal
    if goal.configuration is None and not goal.grasp:
        raise ConfigError("goal", "needs a configuration or grasp: true")
    if goal.configuration is not None:
        _check_configuration(goal.configuration, "goal.configuration", params)
    if goal.grasp and scenario.manipulandum is None:
        raise ConfigError("goal.grasp", "a grasp goal needs a manipulandum")
    if goal.grasp and goal.configuration is not None:
        raise ConfigError("goal", "give either a configuration or grasp: true, not both")
    if scenario.transport is not None:
        _check_transport(scenario)
    elif goal.grasp:
        raise ConfigError("transport", "a grasp goal needs a transport block (its start heading "
                          "sets the push direction)")
    for i, step in enumerate(scenario.schedule):
        if not step.duration_s > 0:
            raise ConfigError(f"schedule[{i}].duration_s", "must be > 0")
        _check_vector(step.velocity_command, 5, f"schedule[{i}].velocity_command")
        s = _check_vector(step.stiffness, 2, f"schedule[{i}].stiffness")
        if not np.all((s == 0) | (s == 1)):
            raise ConfigError(f"schedule[{i}].stiffness", "each entry is 0 (rigid) or 1 (flexible)")
    if scenario.duration_s is not None and not scenario.duration_s > 0:
        raise ConfigError("duration_s", "must be > 0")
    if scenario.random_seed < 0:
        raise ConfigError("random_seed", "must be >= 0")


def load_scenario(filename: str | Path | None = None, *, scenario_name: str | None = None,
                  overrides: str | None = None, defaults: Scenario | None = None) -> Scenario:
    """Load and validate a scenario: the file (or one named entry of it), then inline YAML.

    Raises ConfigError "<file>: <field>: <reason>" for unknown keys, wrong types or lengths,
    open or self-intersecting polygons, a start in collision, curvature past the limit.
    """
    result = defaults if defaults is not None else Scenario()
    source = "<defaults>"
    if filename is not None:
        source = str(filename)
        result = load_typed(Scenario, filename=filename, defaults=result, child_name=scenario_name)
        if result.name == Scenario.name:
            result.name = scenario_name or Path(filename).stem
    if overrides:
        source = f"{source} + overrides"
        try:
            result = load_typed(Scenario, data=overrides, defaults=result)
        except ConfigError as e:
            raise e.with_source(f"overrides of {filename}" if filename else "overrides") from None
    try:
        validate_scenario(result)
    except ConfigError as e:
        raise e.with_source(source) from None
    return result
