"""Scenarios: typed dataclasses loaded from YAML, validated with errors naming file and field.

A scenario file holds either one scenario at its top level or several under names, as in
Drake's ``hardware_sim`` example. Inline YAML overrides are applied on top:

    scenario = load_scenario("open_floor")          # a shipped scenario, by name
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
import importlib.resources
from collections.abc import Sequence
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import ClassVar

import numpy as np
import shapely
from pydrake.systems.analysis import SimulatorConfig
from shapely.geometry import Polygon, box
from shapely.validation import explain_validity

from twosr_drake.bounds import (
    CONFIGURATION,
    COORDINATE,
    HEADING,
    MAX_ANGULAR_SPEED_RAD_S,
    MAX_BOUNDARY_STEPS,
    MAX_CONTACT_STEPS,
    MAX_CONTROL_UPDATES,
    MAX_DURATION_S,
    MAX_FIT_SAMPLES,
    MAX_INTEGRATOR_STEPS,
    MAX_LINEAR_SPEED_M_S,
    MAX_MPC_STAGE_SOLVES,
    MAX_NAME_CHARS,
    MAX_OBJECT_SIZE_M,
    MAX_OBSTACLES,
    MAX_POLYGON_VERTICES,
    MAX_SCHEDULE_STEPS,
    MAX_SEED,
    MAX_TOTAL_VERTICES,
    MIN_ACCURACY,
    MIN_MAX_STEP_SIZE_S,
    MIN_REALTIME_RATE,
    POINT,
    TEMPERATURE,
    Bound,
    Bounds,
    ListBound,
    check_bounds,
    non_negative,
    one_of,
    positive,
    symmetric,
    text,
    vector,
    vectors,
)
from twosr_drake.errors import ConfigError
from twosr_drake.grasping import object_polygon
from twosr_drake.noise import NoiseParams
from twosr_drake.params import Params, PlanningParams, RobotParams
from twosr_drake.yaml_io import load_typed

EXPLICIT_INTEGRATION_SCHEMES = (
    "bogacki_shampine3",
    "explicit_euler",
    "runge_kutta2",
    "runge_kutta3",
    "runge_kutta5",
)
"""Drake's integrators that step this diagram: the implicit ones need AutoDiff or symbolic
derivatives, which the Python LeafSystems do not provide."""

SIMULATOR_CONFIG_BOUNDS: Bounds = {
    "integration_scheme": one_of(*EXPLICIT_INTEGRATION_SCHEMES),
    "max_step_size": Bound(MIN_MAX_STEP_SIZE_S, MAX_DURATION_S),
    "accuracy": Bound(MIN_ACCURACY, 1.0),
    # Runs start at t = 0: the time budget and the schedule count from it.
    "start_time": Bound(0.0, 0.0),
    # 0 runs unpaced; other rates are checked against MIN_REALTIME_RATE.
    "target_realtime_rate": non_negative(1e3),
}
"""Bounds of Drake's SimulatorConfig fields (a Drake struct, so the table lives here)."""


@dc.dataclass
class Workspace:
    """Rectangular floor region the robot must stay in (m)."""

    x_min: float = -0.7
    x_max: float = 0.4
    y_min: float = -1.0
    y_max: float = 0.55

    BOUNDS: ClassVar[Bounds] = {name: COORDINATE for name in ("x_min", "x_max", "y_min", "y_max")}

    def polygon(self) -> Polygon:
        return box(self.x_min, self.y_min, self.x_max, self.y_max)


@dc.dataclass
class Obstacle:
    """A static polygonal obstacle; vertices in the world frame (m), in order, not repeated."""

    vertices: list[list[float]] = dc.field(default_factory=list)

    BOUNDS: ClassVar[Bounds] = {"vertices": ListBound(POINT, max_items=MAX_POLYGON_VERTICES)}


@dc.dataclass
class Manipulandum:
    """The object to grasp: a closed outline in its own frame and its pose [x, y, theta]."""

    outline: list[list[float]] = dc.field(default_factory=list)
    pose: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])

    BOUNDS: ClassVar[Bounds] = {
        "outline": ListBound(
            vectors(symmetric(MAX_OBJECT_SIZE_M), 2), max_items=MAX_POLYGON_VERTICES
        ),
        "pose": vector(COORDINATE, COORDINATE, HEADING),
    }


@dc.dataclass
class Goal:
    """What the robot should reach: a target configuration, or (later) a grasp of the object.

    Args:
        configuration: target q* = [x, y, theta, kappa1, kappa2].
        grasp: grasp the manipulandum instead of reaching a configuration.
    """

    configuration: list[float] | None = None
    grasp: bool = False

    BOUNDS: ClassVar[Bounds] = {"configuration": CONFIGURATION}


@dc.dataclass
class Transport:
    """Where to push the grasped object: a cubic Bezier path and a speed (paper 5.3).

    Args:
        control_points: the curve's four control points [[x, y] x 4] (world, m); the first
            is the object's position, the last the path's end. The grasp pushes along the
            path's start heading (from the first control point toward the second).
        speed_m_s: the object's commanded speed along the path (6 cm/s in the paper).
    """

    control_points: list[list[float]] = dc.field(default_factory=list)
    speed_m_s: float = 0.06

    BOUNDS: ClassVar[Bounds] = {
        "control_points": ListBound(POINT, size=4),
        "speed_m_s": positive(MAX_LINEAR_SPEED_M_S),
    }


@dc.dataclass
class ScheduleStep:
    """One step of an open-loop command schedule, held for ``duration_s``.

    Args:
        duration_s: how long the step lasts.
        velocity_command: [v_x, v_y, omega, v1, v2] (m/s, rad/s).
        stiffness: per-segment stiffness [s1, s2] (0 rigid, 1 flexible).
    """

    duration_s: float = 1.0
    velocity_command: list[float] = dc.field(default_factory=lambda: [0.0] * 5)
    stiffness: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])

    BOUNDS: ClassVar[Bounds] = {
        "duration_s": positive(MAX_DURATION_S),
        "velocity_command": vector(
            *[symmetric(MAX_LINEAR_SPEED_M_S)] * 2,
            symmetric(MAX_ANGULAR_SPEED_RAD_S),
            *[symmetric(MAX_LINEAR_SPEED_M_S)] * 2,
        ),
        # 0 rigid, 1 flexible: the schedule requests a phase, not a duty.
        "stiffness": vectors(one_of(0, 1), 2),
    }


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
            gets the plan's expected duration times planning.execution.duration_margin, any other run
            DEFAULT_DURATION_S (twosr_drake/run_plan.py: default_duration_s).
        simulator_config: Drake's integrator settings.
        params: parameter overrides for this run.
        noise: the noisy twin (twosr_drake.noise): off by default; ``{preset: measured}``
            gives the real robot's measured slip, loop period and assumed sensor noise.
    """

    name: str = "scenario"
    random_seed: int = 0
    workspace: Workspace = dc.field(default_factory=Workspace)
    obstacles: list[Obstacle] = dc.field(default_factory=list)
    manipulandum: Manipulandum | None = None
    initial_configuration: list[float] = dc.field(default_factory=lambda: [0.0] * 5)
    initial_temperatures_degC: list[float] | None = None
    goal: Goal = dc.field(default_factory=Goal)
    transport: Transport | None = None
    schedule: list[ScheduleStep] = dc.field(default_factory=list)
    duration_s: float | None = None
    simulator_config: SimulatorConfig = dc.field(
        default_factory=lambda: SimulatorConfig(
            integration_scheme="runge_kutta3",
            accuracy=1e-4,
            max_step_size=0.1,
            use_error_control=True,
        )
    )
    params: Params = dc.field(default_factory=Params)
    noise: NoiseParams = dc.field(default_factory=NoiseParams)

    BOUNDS: ClassVar[Bounds] = {
        "name": text(MAX_NAME_CHARS),
        "random_seed": Bound(0, MAX_SEED),
        "obstacles": ListBound(max_items=MAX_OBSTACLES),
        "initial_configuration": CONFIGURATION,
        "initial_temperatures_degC": vectors(TEMPERATURE, 2),
        "schedule": ListBound(max_items=MAX_SCHEDULE_STEPS),
        "duration_s": positive(MAX_DURATION_S),
        "simulator_config": SIMULATOR_CONFIG_BOUNDS,
    }

    def obstacle_polygons(self) -> list[Polygon]:
        """Static obstacles as shapely polygons (the manipulandum excluded)."""
        return obstacle_polygons(self.obstacles)

    def manipulandum_polygon(self) -> Polygon | None:
        """The manipulandum outline placed at its pose, in the world frame."""
        if self.manipulandum is None:
            return None
        return object_polygon(self.manipulandum.outline, self.manipulandum.pose)

    def schedule_duration_s(self) -> float:
        return schedule_duration_s(self.schedule)


# The scenario's geometry and budget from its parts: what validation and
# twosr_drake.scenario_view read, neither calling back into the Scenario.
def obstacle_polygons(obstacles: Sequence[Obstacle]) -> list[Polygon]:
    """Obstacles as shapely polygons."""
    return [Polygon(o.vertices) for o in obstacles]


def schedule_duration_s(schedule: Sequence[ScheduleStep]) -> float:
    return float(sum(step.duration_s for step in schedule))


def _check_polygon(vertices: Sequence[Sequence[float]], field: str) -> Polygon:
    if len(vertices) < 3:
        raise ConfigError(field, "a polygon needs at least 3 [x, y] vertices")
    pts = np.asarray(vertices, dtype=float)
    if np.allclose(pts[0], pts[-1]):
        raise ConfigError(
            field, "do not repeat the first vertex at the end; polygons close themselves"
        )
    poly = Polygon(pts)
    if not poly.is_valid or poly.area <= 0:
        raise ConfigError(field, f"polygon is not simple ({explain_validity(poly)})")
    return poly


def _check_configuration(values: Sequence[float], field: str, params: Params) -> np.ndarray:
    q = np.asarray(values, dtype=float)
    limit = params.robot.curvature_limit_per_m
    for j in (0, 1):
        if abs(q[3 + j]) > limit:
            raise ConfigError(
                f"{field}[{3 + j}]",
                f"curvature {q[3 + j]:.3f} 1/m is past the cable-chain limit +-{limit:.3f} 1/m",
            )
    return q


def _check_simulator_config(config: SimulatorConfig) -> None:
    """What the bounds table cannot say about Drake's integrator settings."""
    rate = config.target_realtime_rate
    if 0 < rate < MIN_REALTIME_RATE:
        raise ConfigError(
            "simulator_config.target_realtime_rate",
            f"must be 0 (unpaced) or at least {MIN_REALTIME_RATE:g}, got {rate:g}",
        )


def check_work(
    end_s: float,
    field: str,
    params: Params,
    noise: NoiseParams,
    *,
    grasp: bool,
    max_step_size_s: float,
) -> None:
    """Raise ConfigError on ``field`` when a run to ``end_s`` simulated seconds is more work
    than one run may be (control updates, MPC stages, integrator steps; twosr_drake.bounds),
    from the scenario's parts: its params and noise, whether it is a grasp task, its
    simulator's max_step_size (``run_plan.prepare_run`` reads them from the run's view)."""
    if not 0 < end_s <= MAX_DURATION_S:
        raise ConfigError(field, f"must be in (0, {MAX_DURATION_S:g}] s, got {end_s:g}")
    periods = {
        "params.control.control_period_s": params.control.control_period_s,
        "params.fsm.control_period_s": params.fsm.control_period_s,
        "params.planning.source.update_period_s": params.planning.source.update_period_s,
    }
    noise_period_s = noise.resolved().control_period_s
    if noise_period_s is not None:
        periods["noise.control_period_s"] = noise_period_s
    if grasp:
        periods["params.object.update_period_s"] = params.object.update_period_s
        periods["params.transport.control_period_s"] = params.transport.control_period_s
    name, period = min(periods.items(), key=lambda item: item[1])
    updates = end_s / period
    if updates > MAX_CONTROL_UPDATES:
        raise ConfigError(
            field,
            f"{end_s:g} s at {name} = {period:g} s is {updates:.3g} updates; "
            f"at most {MAX_CONTROL_UPDATES} per run",
        )
    stages = end_s / params.control.control_period_s * params.control.horizon_steps
    if stages > MAX_MPC_STAGE_SOLVES:
        raise ConfigError(
            field,
            f"{end_s:g} s of MPC solves over params.control.horizon_steps = "
            f"{params.control.horizon_steps} is {stages:.3g} stages; at most "
            f"{MAX_MPC_STAGE_SOLVES} per run",
        )
    steps = [("simulator_config.max_step_size", max_step_size_s, MAX_INTEGRATOR_STEPS)]
    if grasp:
        steps.append(("params.object.time_step_s", params.object.time_step_s, MAX_CONTACT_STEPS))
    for name, step, limit in steps:
        if end_s / step > limit:
            raise ConfigError(
                field,
                f"{end_s:g} s at {name} = {step:g} s is {end_s / step:.3g} "
                f"steps; at most {limit} per run",
            )


def _check_planning_work(
    ws: Workspace,
    obstacles: Sequence[Obstacle],
    manipulandum: Manipulandum | None,
    planning: PlanningParams,
) -> None:
    """Sample counts that grow as the floor over a planner spacing."""
    perimeter = 2 * ((ws.x_max - ws.x_min) + (ws.y_max - ws.y_min))
    for name, step, limit in (
        ("voronoi.curve_step_m", planning.voronoi.curve_step_m, MAX_BOUNDARY_STEPS),
        ("route.rear_sample_spacing_m", planning.route.rear_sample_spacing_m, MAX_FIT_SAMPLES),
    ):
        if perimeter / step > limit:
            raise ConfigError(
                f"params.planning.{name}",
                f"a {perimeter:g} m workspace perimeter at {step:g} m is "
                f"{perimeter / step:.3g} samples; at most {limit}: use a coarser step",
            )
    vertices = sum(len(o.vertices) for o in obstacles)
    if manipulandum is not None:
        vertices += len(manipulandum.outline)
    if vertices > MAX_TOTAL_VERTICES:
        raise ConfigError(
            "obstacles",
            f"{vertices} vertices in all (the manipulandum's "
            f"included); at most {MAX_TOTAL_VERTICES}",
        )


def _check_placement(
    q: np.ndarray,
    field: str,
    robot: RobotParams,
    ws: Workspace,
    polygons: list[Polygon],
    obstacle_count: int,
    robot_is: str,
) -> None:
    """The robot at q lies inside the workspace and clear of every obstacle and the object
    (``polygons``: the ``obstacle_count`` obstacles, then the object); ``robot_is`` starts the
    message ("the robot starts")."""
    from twosr_drake.geometry import robot_geometry

    footprint = robot_geometry(q, robot).footprint()
    for i, poly in enumerate(polygons):
        if footprint.intersects(poly):
            what = f"obstacles[{i}]" if i < obstacle_count else "the manipulandum"
            raise ConfigError(field, f"{robot_is} in collision with {what}")
    if not ws.polygon().contains(footprint):
        raise ConfigError(field, f"{robot_is} outside the workspace")


def _check_transport(
    transport: Transport,
    manipulandum: Manipulandum | None,
    goal: Goal,
    ws: Workspace,
    tolerance: float,
) -> None:
    """The transport path against the object and the workspace (``tolerance``:
    params.transport.goal_tolerance_m)."""
    if not goal.grasp:
        raise ConfigError("transport", "transport needs goal: {grasp: true}")
    # Called after goal.grasp's check that there is a manipulandum.
    assert manipulandum is not None
    pts = np.asarray(transport.control_points, dtype=float)
    start = np.asarray(manipulandum.pose[:2], dtype=float)
    if np.hypot(*(pts[0] - start)) > tolerance:
        raise ConfigError(
            "transport.control_points[0]",
            f"must be the object's position {start.tolist()} (within {tolerance} m)",
        )
    if np.hypot(*(pts[1] - pts[0])) <= 0:
        raise ConfigError(
            "transport.control_points[1]",
            "must differ from the first point: together they set the push direction",
        )
    if np.hypot(*(pts[3] - pts[0])) <= tolerance:
        raise ConfigError(
            "transport.control_points[3]",
            f"the path must end more than {tolerance} m from the object",
        )
    if not ws.polygon().contains(shapely.Point(pts[3])):
        raise ConfigError("transport.control_points[3]", "the path ends outside the workspace")
    # Whether the object can be grasped at all is known only from its grasp plan:
    # run_plan.prepare_run checks it (ConfigError goal.grasp) when it makes the plan.


def validate_scenario(scenario: Scenario) -> None:
    """Raise ConfigError naming the field when the scenario cannot be run."""
    check_bounds(scenario)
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
    _check_planning_work(ws, scenario.obstacles, scenario.manipulandum, params.planning)
    polygons = [
        _check_polygon(o.vertices, f"obstacles[{i}].vertices")
        for i, o in enumerate(scenario.obstacles)
    ]
    if scenario.manipulandum is not None:
        _check_polygon(scenario.manipulandum.outline, "manipulandum.outline")
        polygons.append(object_polygon(scenario.manipulandum.outline, scenario.manipulandum.pose))
        # Bad input, not a planning failure: no plan reaches an object off the floor.
        if not ws.polygon().contains(polygons[-1]):
            raise ConfigError(
                "manipulandum.pose", "the object at this pose is not inside the workspace"
            )
    q0 = _check_configuration(scenario.initial_configuration, "initial_configuration", params)
    _check_placement(
        q0,
        "initial_configuration",
        params.robot,
        ws,
        polygons,
        len(scenario.obstacles),
        "the robot starts",
    )
    if scenario.initial_temperatures_degC is not None:
        temperatures = np.asarray(scenario.initial_temperatures_degC)
        fsm = params.fsm
        if np.any(temperatures < fsm.sensor_min_degC) or np.any(
            temperatures > fsm.max_temperature_degC
        ):
            raise ConfigError(
                "initial_temperatures_degC",
                f"must lie in [{fsm.sensor_min_degC}, {fsm.max_temperature_degC}] degC",
            )
    goal = scenario.goal
    if goal.configuration is None and not goal.grasp:
        raise ConfigError("goal", "needs a configuration or grasp: true")
    if goal.configuration is not None:
        q_goal = _check_configuration(goal.configuration, "goal.configuration", params)
        _check_placement(
            q_goal,
            "goal.configuration",
            params.robot,
            ws,
            polygons,
            len(scenario.obstacles),
            "at the goal the robot is",
        )
    if goal.grasp and scenario.manipulandum is None:
        raise ConfigError("goal.grasp", "a grasp goal needs a manipulandum")
    if goal.grasp and goal.configuration is not None:
        raise ConfigError("goal", "give either a configuration or grasp: true, not both")
    if scenario.transport is not None:
        _check_transport(
            scenario.transport,
            scenario.manipulandum,
            goal,
            ws,
            params.transport.goal_tolerance_m,
        )
    elif goal.grasp:
        raise ConfigError(
            "transport",
            "a grasp goal needs a transport block (its start heading sets the push direction)",
        )
    schedule_s = schedule_duration_s(scenario.schedule)
    if scenario.schedule and schedule_s > MAX_DURATION_S:
        raise ConfigError("schedule", f"lasts {schedule_s:g} s; at most {MAX_DURATION_S:g} s")
    budgets = [] if scenario.duration_s is None else [(scenario.duration_s, "duration_s")]
    if scenario.schedule:
        budgets.append((schedule_s, "schedule"))
    for end_s, field in budgets:
        check_work(
            end_s,
            field,
            params,
            scenario.noise,
            grasp=goal.grasp,
            max_step_size_s=scenario.simulator_config.max_step_size,
        )


SHIPPED_PACKAGE = "twosr_drake.scenarios"
"""The package that ships the scenarios (the repository's ``scenarios/`` folder)."""


def _shipped_folder() -> Traversable:
    try:
        return importlib.resources.files(SHIPPED_PACKAGE)
    except ModuleNotFoundError:
        # An editable install made before the scenarios became package data: the checkout's.
        return Path(__file__).resolve().parents[1] / "scenarios"


def shipped_names(folder: str = "") -> list[str]:
    """Names of the YAML files shipped in ``folder`` of the package's scenarios (``""``: the
    scenarios themselves, ``"sweeps"``: the example sweep files), without ``.yaml``."""
    shipped = _shipped_folder() / folder if folder else _shipped_folder()
    return sorted(f.name[: -len(".yaml")] for f in shipped.iterdir() if f.name.endswith(".yaml"))


def shipped_file(name: str | Path, folder: str = "") -> Path | None:
    """The shipped file of that name (``heart_1`` or ``heart_1.yaml``) in ``folder``, or None
    when ``name`` has a folder part or no such file ships."""
    path = Path(name)
    if path.parent != Path(".") or path.suffix not in ("", ".yaml"):
        return None
    shipped = (_shipped_folder() / folder if folder else _shipped_folder()) / (path.stem + ".yaml")
    try:
        return Path(str(shipped)) if shipped.is_file() else None
    except OSError:  # a name too long to be any file
        return None


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package (``heart_1``, ``open_floor``, ...)."""
    return shipped_names()


def path_exists(path: Path) -> bool:
    """Whether ``path`` exists; ConfigError ``<file>`` for a name the file system refuses (too
    long; a NUL byte is simply not there)."""
    try:
        return path.exists()
    except OSError as e:
        raise ConfigError("<file>", f"cannot read: {e.strerror}", str(path)) from None


def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file: the path itself when it exists, else the shipped scenario of that name
    (``heart_1`` or ``heart_1.yaml``). Raises ConfigError naming what was asked for."""
    path = Path(name_or_path)
    if path_exists(path) or path.parent != Path("."):
        return path
    shipped = shipped_file(path)
    if shipped is not None:
        return shipped
    raise ConfigError(
        "<file>",
        "no such file, and no shipped scenario of that name (shipped: "
        f"{', '.join(shipped_scenarios())})",
        str(name_or_path),
    )


def load_scenario(
    filename: str | Path | None = None,
    *,
    scenario_name: str | None = None,
    overrides: str | None = None,
    defaults: Scenario | None = None,
) -> Scenario:
    """Load and validate a scenario: the file (or one named entry of it), then inline YAML.

    ``filename`` is a path, or the name of a shipped scenario (``"heart_1"``; see
    ``scenario_path``), so an installed package loads its scenarios from any folder.

    Raises ConfigError "<file>: <field>: <reason>" for unknown keys, wrong types or lengths,
    open or self-intersecting polygons, a start in collision, curvature past the limit.
    Nothing is planned: the checks that need a plan (an object the bridge cannot grasp) are
    ``twosr_drake.run_plan.prepare_run``'s.
    """
    # Without defaults the loader starts from the schema's own (Scenario()).
    result = defaults if defaults is not None else Scenario()
    source = "<defaults>"
    if filename is not None:
        filename = scenario_path(filename)
        source = str(filename)
        # ``defaults``, not ``result``: the same start (load_typed starts from Scenario() when
        # given None), and the loader is handed no Scenario it does not need, so the walk of
        # benchmarks/pipeline_walk.py (a stop: a package function receiving a Scenario) does
        # not count the schema's blank default as the run's scenario entering yaml_io. The
        # overrides are YAML on top of the file's, converted with it once (not loaded onto the
        # file's Scenario: the same result, one conversion).
        result = load_typed(
            Scenario,
            filename=filename,
            defaults=defaults,
            child_name=scenario_name,
            overrides=overrides or None,
            overrides_source=f"overrides of {filename}",
        )
        if result.name == Scenario.name:
            result.name = scenario_name or Path(filename).stem
    elif overrides:
        try:
            result = load_typed(Scenario, data=overrides, defaults=defaults)
        except ConfigError as e:
            raise e.with_source("overrides") from None
    if overrides:
        source = f"{source} + overrides"
    try:
        validate_scenario(result)
    except ConfigError as e:
        raise e.with_source(source) from None
    return result
