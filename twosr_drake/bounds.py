"""Physical and computational bounds of every input field, and the check that applies them.

Each parameter and scenario dataclass has one bound per field in a ``BOUNDS`` table;
``check_bounds`` walks an object against its tables (nested dataclasses and lists of them
included) and raises ``ConfigError(field.path, reason)`` at the first violation. The
dataclass's own ``validate`` then checks the relations between fields.

A parameter field (twosr_drake.params) is declared once, with ``param``: default, unit, bound
and description together, using a named constant from here for the bound (or a new one, with a
comment saying where the number comes from); ``parameters`` builds the class's ``BOUNDS`` table
and the Args of its docstring from them::

    @parameters
    @dc.dataclass
    class ControlParams:
        '''Mode-switched MPC and Motion & Morphology supervisor.'''

        horizon_steps: int = param(10, "1", Bound(1, MAX_HORIZON_STEPS),
                                   "N, prediction steps of every MPC.")

The scenario's own dataclasses (twosr_drake.scenario) still write their ``BOUNDS`` tables by
hand. Every int, float, str and list field needs a bound (``tests/twosr_drake/test_bounds.py``
checks that); bool fields and nested dataclass fields need none. A field without one fails
every ``validate`` call loudly, so a forgotten bound shows up in the first test run.

Physical bounds come from the robot and the lab it runs in; computational bounds were
measured with ``benchmarks/input_bounds.py`` on the 2-core machine of ``benchmarks/README.md``
and keep one run within about a minute of wall time and a few GB of memory.
"""

from __future__ import annotations

import copy
import dataclasses as dc
import functools
import inspect
import math
import textwrap
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from twosr_drake.errors import ConfigError

# --- physical bounds ---------------------------------------------------------------------

FLOOR_HALF_SIZE_M = 25.0
"""Largest |x|, |y| of any world coordinate (workspace, obstacles, poses, goals). A 50 m x 50 m
floor is larger than any motion-capture volume the robot can be tracked in (a few metres to
~20 m); the straight robot at its 0.09 m/s rigid limit crosses it in about 10 minutes."""

MAX_OBJECT_SIZE_M = 5.0
"""Largest |x|, |y| of a manipulandum outline in its own frame: objects the 0.3 m robot can
grasp or push are well under a metre; 5 m leaves room for walls pushed as objects."""

MAX_ROBOT_DIMENSION_M = 1.0
"""Largest length of any robot part (segment, connector, LU side, wheel offsets). The 2SR is
0.30 m tip to tip; 1 m bounds a scaled build and keeps its footprint far inside the floor."""

MAX_HEADING_RAD = 100.0 * math.pi
"""Largest |theta| of a configuration or pose. Headings wrap, so a few turns are enough to
write any pose; beyond ~1e15 rad a float cannot even represent the wrap."""

MAX_CURVATURE_INPUT_PER_M = 1e3
"""Loose bound on a curvature entry before the exact cable-chain limit pi / (2 L) is checked
(40.8 1/m for the 77 mm segments); it only keeps the number printable."""

TEMPERATURE_RANGE_DEGC = (-50.0, 250.0)
"""Every temperature: from a cold lab floor to past the silicone shell's limit (~200 degC);
the alloy melts at 62 degC and the NTC calibration covers -20..125 degC."""

MAX_OBJECT_MASS_KG = 10.0
"""Mass of a manipulandum: the robot pushes objects of a few hundred grams with four micro
gear motors; 10 kg is far past anything it moves."""

MAX_FRICTION = 2.0
"""Coulomb friction coefficients: rubber and plastics on common floors stay below ~1.5."""

MAX_DRAG_N_S_PER_M = 1e3
"""Viscous caster drag: the default 2.5 N s/m is a 5 % rolling resistance at 6 cm/s."""

MAX_CONTACT_STIFFNESS_N_PER_M = 1e8
"""Point-contact stiffness: the default 2e4 N/m; 1e8 N/m is steel on steel."""

MAX_FORCE_N = 100.0
"""Contact force thresholds: ~30x the robot's weight."""

MAX_FOURIER_ORDER = 100
"""Elliptic Fourier order of a grasped outline: the shipped outlines' 40 vertices resolve at
most order 20 (Nyquist); the cost grows with order x vertices."""

MAX_WHEEL_SPEED_RAD_S = 200.0
"""Wheel speed limits and clips: 20x the firmware's w_max of 10 rad/s."""

MAX_LINEAR_SPEED_M_S = 2.0
"""Velocity limits and schedule commands (m/s): 20x the public code's rigid 0.09 m/s."""

MAX_ANGULAR_SPEED_RAD_S = 20.0
"""Angular velocity limits and schedule commands (rad/s): 30x the public code's 0.7 rad/s."""

MAX_ACCELERATION = 100.0
"""Rate limits of velocity commands (m/s^2, rad/s^2): 20x the public code's 5 rad/s^2."""

MAX_THERMAL_CAPACITY_J_PER_K = 1e3
"""Heat capacity of a segment's heated node: the calibrated 5.6 J/K lumps ~20 g of metal and
silicone; 1000 J/K would be a kilogram of alloy."""

MAX_LATENT_HEAT_J = 1e4
"""Latent heat of a segment: Field's metal has ~25 J/g, the calibrated 27-33 J is ~1 g."""

MAX_CONDUCTANCE_W_PER_K = 100.0
"""Loss conductance to ambient: the calibrated 0.03-0.05 W/K; 100 W/K is a water bath."""

MAX_SUPPLY_VOLTAGE_V = 48.0
"""Heater supply: the LU runs 6.8 V; 48 V is the safe extra-low-voltage ceiling."""

MAX_RESISTANCE_OHM = 1e4
"""Heater module resistance: the coils are 1.7 ohm."""

MAX_HEATER_MODULES = 64
"""Heater modules per segment in series: the 2SR has 4."""

MAX_TIME_CONSTANT_S = 3600.0
"""Sensor time constants, timeouts, stall times, thermal holds: an hour is longer than any
transition (the slowest measured solidification takes 146 s)."""

MAX_DURATION_S = 3600.0
"""Simulated time budget of one run (duration_s, --duration, a schedule's total): the longest
closed-loop runs measured take 813 s; an hour keeps a run within about a minute of wall time
at the default control period (real-time factor ~80, benchmarks/README.md)."""

assert FLOOR_HALF_SIZE_M / 1e-6 < 2**31 - 1, "see MIN_VORONOI_RESOLUTION_M"

# --- computational bounds (benchmarks/input_bounds.py) -------------------------------------

MIN_CONTROL_PERIOD_S = 1e-3
"""Smallest period of any discrete update (MPC, supervisor, FSM, trajectory source, hardware
frames): one MPC solve takes ~1 ms (benchmarks/mpc.py), so a shorter period computes slower
than real time for no benefit."""

MAX_PERIOD_S = 10.0
"""Largest control or update period: the robot moves 0.9 m in 10 s at its rigid limit."""

MAX_CONTROL_UPDATES = 40_000
"""Largest simulated duration / smallest control period of one run. A control update of the
closed loop costs 0.7-1.8 ms of wall time (open floor, 10 s at periods of 0.01-0.1 s:
0.68-0.18 s; benchmarks/input_bounds.py: closed_loop_period), so 40,000 updates stay within
about a minute; the default 0.1 s period allows the whole MAX_DURATION_S."""

MAX_MPC_STAGE_SOLVES = 400_000
"""Largest control updates x horizon_steps of one run: one MPC solve costs 1.0 / 2.4 / 18 ms
at N = 10 / 30 / 100 (benchmarks/input_bounds.py: mpc_horizon), so a run of 40,000 updates
at the default N = 10, or 4,000 at N = 100, stays within about a minute."""

MIN_MAX_STEP_SIZE_S = 1e-4
"""Smallest simulator_config.max_step_size: an integrator step of the closed loop costs about
0.25 ms (10 s at 1e-3 s: 2.6 s wall against 0.17 s at the default 0.1 s;
benchmarks/input_bounds.py: closed_loop_step)."""

MAX_INTEGRATOR_STEPS = 200_000
"""Largest simulated duration / max_step_size of one run: at 0.25 ms a step, under a minute."""

MAX_CONTACT_STEPS = 2_000_000
"""Largest simulated duration / params.object.time_step_s of a grasp run: the default 2 ms step
over MAX_DURATION_S. The contact plant is only stepped near the object; its cost per step was
not measured here."""

MIN_PLANT_TIME_STEP_S = 1e-4
"""Smallest time step of the discrete contact plant of a grasp run (default 2 ms)."""

MIN_ACCURACY = 1e-8
"""Smallest integrator accuracy: error-controlled RK3 steps shrink as accuracy^(1/3), so
1e-8 takes ~20x the steps of the default 1e-4; max_step_size still bounds the step count."""

MIN_REALTIME_RATE = 0.1
"""Smallest nonzero target_realtime_rate (0 runs unpaced): a 10x slow motion is the slowest
useful replay; 1e-6 turns a second of simulation into 11 days."""

MAX_HORIZON_STEPS = 100
"""MPC prediction steps N: building the programs at N = 300 takes 2 s and 800 MB, a solve
195 ms (benchmarks/input_bounds.py: mpc_horizon); 100 steps (10 s at the default dt) far
exceeds the 1 s horizon the controller needs."""

MAX_SOLVER_ITERATIONS = 10_000
"""Iteration limits of SLSQP and SNOPT per solve: the defaults are 100."""

MAX_OBSTACLES = 500
"""Obstacles per scenario: VMMP plans random arenas of 100 / 200 / 400 / 800 boxes in 0.8 /
1.8 / 4.7 / 4.8 s on this machine (benchmarks/input_bounds.py: planning_obstacles); 1000 took
6-121 s over seeds (benchmarks/README.md), and 2000-5000 did not finish in 40 s."""

MAX_POLYGON_VERTICES = 1000
"""Vertices of one obstacle or manipulandum outline: the heart outline has 40."""

MAX_TOTAL_VERTICES = 4000
"""Vertices of all obstacles and the manipulandum together: 800 boxes (3200 vertices) plan in
4.8 s; the Voronoi stage's cost grows with the boundary segments, however they are grouped."""

MAX_EDGE_SAMPLES = 1000
"""Clearance samples per Voronoi edge (Lemma 1), 10 by default: heart_1 plans in 1.4 / 2.3 /
3.9 s and 190 / 210 / 370 MB at 10 / 1000 / 5000 (benchmarks/input_bounds.py:
planning_edge_samples), and grew past 24 GB at 10^7. Memory grows with samples x edges, and
a MAX_OBSTACLES arena has ~100x heart_1's edges."""

MIN_SAMPLE_SPACING_M = 1e-3
"""Smallest spacing of the planner's samples along a route (rear samples, waypoints, the
execution stage's collision checks): heart_1 plans in 1.6 -> 3.0 s with rear samples every
0.02 -> 0.001 m and 0.8 -> 2.6 s with checks every 0.008 -> 0.001 m (benchmarks/
input_bounds.py: planning_spacing); sample counts grow as route length / spacing."""

MAX_FIT_SAMPLES = 20_000
"""Largest workspace perimeter / planning.route.rear_sample_spacing_m, a bound on the fitted samples
of a route that stays on the floor: each costs ~1.3 ms of SLSQP (benchmarks/fitting.py)."""

MIN_WAYPOINT_STEP_RAD = 1e-3
"""Smallest heading step between waypoints: a full turn is then at most 6,300 waypoints."""

MIN_WAYPOINT_STEP_PER_M = 1e-2
"""Smallest curvature step between waypoints: the full +-40.8 1/m range is 8,200 waypoints."""

MIN_TOLERANCE_M = 1e-9
"""Smallest bisection and simplification tolerance: near float precision of floor-sized
coordinates (25 m x 2^-52 = 6e-15 m), a bisection would stop making progress."""

MIN_VORONOI_CURVE_STEP_M = 1e-4
"""Smallest spacing of the points that discretize a Voronoi edge: heart_1 plans in 1.7 / 2.1 s
at 5e-3 / 1e-4 m (benchmarks/input_bounds.py: planning_curve_step); the point count grows as
1 / step, and at 1e-9 a plan grew past 24 GB."""

MAX_BOUNDARY_STEPS = 100_000
"""Largest workspace perimeter / planning.voronoi.curve_step_m: heart_1's 5.2 m at 1e-4 m is 52,000
(2.1 s); the Voronoi edges' total length grows with the floor, so a larger floor needs a
coarser step."""

PYVORONOI_MAX_COORDINATE = 2**31 - 1
"""pyvoronoi takes C int coordinates: |coordinate| / planning.voronoi.resolution_m must stay below
this (beyond it pyvoronoi raises OverflowError; measured with pyvoronoi 1.2)."""

MIN_VORONOI_RESOLUTION_M = 1e-6
"""Smallest planning.voronoi.resolution_m: FLOOR_HALF_SIZE_M / 1e-6 = 2.5e7 stays 80x below
PYVORONOI_MAX_COORDINATE, whatever workspace the floor bound admits."""

MAX_SAMPLE_COUNT = 10_000
"""Counts of samples, links and frames that a drawing or an estimate is made of (spline
samples, animation links, flat-region lengths)."""

MAX_SEARCH_WIDTH = 1000
"""Counts that widen the planner's searches (anchors, shapes, push rounds): the cost grows
with their product (defaults 24, 8, 10)."""

MAX_APPROACH_BACKOFFS = 250
"""Approach offsets a grasp tries ((approach_max_offset_m - approach_offset_m) /
approach_backoff_step_m; 25 by default): each rolls the bend into the grasp shape out against
the object, ~0.13 s of CPU (grasp_heart: 1000 offsets took 131 s at load 8), so a grasp that
clears from no offset is refused within about half a minute."""

MAX_PLANNER_ITERATIONS = 1_000_000
"""Each of the planner's own work budgets, in RRTConnect iterations (a rigid move's queries,
the mode-graph search; an iteration costs about a millisecond): a plan stays within about a
quarter of an hour of CPU whatever the scenario asks for."""

MAX_WEIGHT = 1e6
"""Cost weights and regularisers (MPC Q and R, fit weights): beyond ~1e6 the ratio to the
smallest defaults (~1e-5) leaves OSQP and SLSQP badly conditioned."""

MAX_NAME_CHARS = 200
"""A scenario name is a label in file names, plots and the Graphviz diagram (a 10 MB name made
Graphviz fail)."""

MAX_PATH_CHARS = 4096
"""Port names and paths: PATH_MAX on Linux."""

MAX_CALIBRATION_RUNS = 1000
"""Run folders one calibration names (``params.calibration.runs``): a robot's logs over years
of lab use are hundreds of runs; the list is provenance, printed in a report."""

MAX_SEED = 2**32 - 1
"""numpy's and Drake's random generators take 32-bit seeds."""

MAX_SWEEP_RUNS = 10_000
"""Runs of one sweep (the product of its ``vary`` grids and generated-field seeds, times
``random.samples``): a run takes 2-8 s of wall time on the 2-core machine (benchmarks/README.md:
the 200-run sweep, 2.0 s per run on 2 workers), so 10,000 runs are a night to a day there; the
expansion and its results table stay a few MB."""

BOX_ARENA_COUNT = (20, MAX_OBSTACLES)
"""Boxes of a generated ``box_arena`` (twosr_drake.planning.fields) in a sweep: its arena grows
with the count at a given coverage, and below ~20 boxes the keep-out around the start and goal
leaves no room, so placing boxes never ends (measured: 1-10 boxes at coverage 0.2 did not
finish in 5 s, 20 at 0.2 took 0.03 s, 500 at 0.2 0.5 s); above MAX_OBSTACLES a run is refused
anyway (a count of 100,000 placed boxes until killed)."""

MAX_BOX_ARENA_COVERAGE = 0.2
"""Floor coverage of a generated ``box_arena`` in a sweep: at 0.3, 20 boxes did not finish in 5
s (the rejection sampling jams), at 0.2 every count from 20 up took under 0.5 s. The
overlapping ``open_box_arena`` finishes at any coverage up to 1."""

MAX_AGENT_ID = 255
"""The LU firmware's agent id: one byte on the wire (both framings)."""

MAX_SCHEDULE_STEPS = 10_000
"""Steps of an open-loop schedule: each is one break of a piecewise-constant trajectory."""

MAX_YAML_BYTES = 4 << 20
"""Largest YAML file or override text: the shipped scenarios are 1-2 kB, a MAX_OBSTACLES
arena ~100 kB."""

MAX_YAML_DEPTH = 20
"""Deepest nesting of YAML collections: the schema nests at most 5 deep (params.robot.
cardioids[i].r_m); without a bound a deep file exhausts the parser's recursion."""

MAX_YAML_NODES = 200_000
"""Largest number of YAML values after aliases are expanded: MAX_TOTAL_VERTICES vertices are
~12,000 values; one alias of a 250 kB file expanded to 20,000 obstacles (an alias bomb)."""

MAX_NUMBER_CHARS = 40
"""Longest number literal in YAML: a float has 17 significant digits; a 100,000-digit integer
made Python's int parser raise, and 10^400 overflows float."""


@dc.dataclass(frozen=True)
class Bound:
    """A scalar bound: ``low <= value <= high`` (``low < value`` when ``low_open``).

    ``choices`` restricts a string (or a number) to a set; ``max_chars`` bounds a string's length.
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple = ()
    max_chars: int | None = None


@dc.dataclass(frozen=True)
class ListBound:
    """A list: ``size`` items exactly or at most ``max_items``; each item bounded by ``item``,
    or item i by ``item[i]`` when ``item`` is a tuple (a fixed-length vector like [x, y, theta]).
    ``item=None`` for a list of dataclasses, which are checked against their own tables."""

    item: Bound | ListBound | tuple | None = None
    size: int | None = None
    max_items: int | None = None


Bounds = Mapping[str, Bound | ListBound | Mapping]


def positive(high: float) -> Bound:
    """0 < value <= high."""
    return Bound(0.0, high, low_open=True)


def non_negative(high: float) -> Bound:
    """0 <= value <= high."""
    return Bound(0.0, high)


def symmetric(limit: float) -> Bound:
    """-limit <= value <= limit."""
    return Bound(-limit, limit)


def one_of(*choices) -> Bound:
    return Bound(choices=tuple(choices))


def text(max_chars: int) -> Bound:
    return Bound(max_chars=max_chars)


def vector(*items: Bound) -> ListBound:
    """A fixed-length vector with one bound per entry."""
    return ListBound(item=tuple(items), size=len(items))


def vectors(item: Bound, size: int) -> ListBound:
    """A fixed-length vector with the same bound on every entry."""
    return ListBound(item=item, size=size)


COORDINATE = symmetric(FLOOR_HALF_SIZE_M)
POINT = vectors(COORDINATE, 2)
HEADING = symmetric(MAX_HEADING_RAD)
CURVATURE = symmetric(MAX_CURVATURE_INPUT_PER_M)
CONFIGURATION = vector(COORDINATE, COORDINATE, HEADING, CURVATURE, CURVATURE)
"""q = [x, y, theta, kappa1, kappa2]; the exact curvature limit is checked by the scenario."""
TEMPERATURE = Bound(*TEMPERATURE_RANGE_DEGC)
PERIOD = Bound(MIN_CONTROL_PERIOD_S, MAX_PERIOD_S)
DURATION = positive(MAX_TIME_CONSTANT_S)
FRACTION = Bound(0.0, 1.0)
WEIGHT = non_negative(MAX_WEIGHT)
ANGLE_DEG = positive(180.0)
DISTANCE = non_negative(2 * FLOOR_HALF_SIZE_M)


def _describe(value) -> str:
    text_ = repr(value)
    return text_ if len(text_) <= 40 else text_[:37] + "..."


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e12 else f"{x:g}"


def _interval(bound: Bound) -> str:
    low = "-inf" if bound.low is None else _number(bound.low)
    high = "inf" if bound.high is None else _number(bound.high)
    return f"{'(' if bound.low_open else '['}{low}, {high}]"


def _check_scalar(value, bound: Bound, path: str) -> None:
    if bound.max_chars is not None or (bound.choices and isinstance(value, str)):
        if not isinstance(value, str):
            raise ConfigError(path, f"must be a string, got {_describe(value)}")
        if bound.max_chars is not None and len(value) > bound.max_chars:
            raise ConfigError(path, f"is {len(value)} characters long; at most {bound.max_chars}")
    if bound.choices:
        if value not in bound.choices:
            raise ConfigError(path, f"must be one of {list(bound.choices)}, got {_describe(value)}")
        return
    if bound.max_chars is not None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(path, f"must be a number, got {_describe(value)}")
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an int too large for a float
        finite = False
    if not finite:
        raise ConfigError(
            path, f"must be a finite number in {_interval(bound)}, got {_describe(value)}"
        )
    too_low = bound.low is not None and (
        value <= bound.low if bound.low_open else value < bound.low
    )
    too_high = bound.high is not None and value > bound.high
    if too_low or too_high:
        raise ConfigError(path, f"must be in {_interval(bound)}, got {_describe(value)}")


def _check_list(value, bound: ListBound, path: str) -> None:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(path, f"must be a list, got {_describe(value)}")
    if bound.size is not None and len(value) != bound.size:
        raise ConfigError(path, f"needs {bound.size} values, got {len(value)}")
    if bound.max_items is not None and len(value) > bound.max_items:
        raise ConfigError(path, f"has {len(value)} entries; at most {bound.max_items}")
    for i, item in enumerate(value):
        item_bound = bound.item[i] if isinstance(bound.item, tuple) else bound.item
        check_value(item, item_bound, f"{path}[{i}]")


def check_value(value, bound: Bound | ListBound | Mapping | None, path: str) -> None:
    """Check one value (a scalar, a list, a dataclass) against its bound; None passes (optional)."""
    if value is None:
        return
    if dc.is_dataclass(value):
        check_bounds(value, path)
    elif isinstance(bound, Mapping):  # a Drake config struct with its table
        check_bounds(value, path, bound)
    elif isinstance(bound, ListBound):
        _check_list(value, bound, path)
    elif isinstance(bound, Bound):
        _check_scalar(value, bound, path)
    elif bound is None and isinstance(value, bool):
        return
    else:
        raise TypeError(
            f"{path}: no bound declared for this field; add it to the BOUNDS table "
            "of its dataclass (see twosr_drake.bounds)"
        )


def field_names(obj: Any) -> Sequence[str]:
    """The fields of a dataclass or a Drake config struct."""
    if dc.is_dataclass(obj):
        return [f.name for f in dc.fields(obj)]
    return [f.name for f in type(obj).__fields__]


def check_bounds(obj: Any, where: str = "", bounds: Bounds | None = None) -> None:
    """Check every field of ``obj`` against ``bounds`` (default: its class's BOUNDS table).

    Raises ConfigError("<where>.<field>[i]...", reason) at the first violation.
    """
    table = bounds if bounds is not None else getattr(type(obj), "BOUNDS", {})
    for name in field_names(obj):
        check_value(getattr(obj, name), table.get(name), f"{where}.{name}" if where else name)


# --- one declaration per parameter field ----------------------------------------------------


def param(default: Any, unit: str, bound: Bound | ListBound | None, doc: str) -> Any:
    """A dataclass field declared once: its default, unit, bound and description.

    ``unit`` is the SI-style unit of the value ("m", "rad/s", "1/m"; "1" for ratios, weights and
    counts; "-" for text, switches and lists of dataclasses); ``bound`` is what ``check_bounds``
    applies (None only for bool fields). A list default is copied for every instance. The
    dataclass's ``BOUNDS`` table and the Args of its docstring are built from these
    (``parameters``).
    """
    metadata = {"unit": unit, "bound": bound, "doc": doc}
    if isinstance(default, (list, dict)):
        return dc.field(
            default_factory=functools.partial(copy.deepcopy, default), metadata=metadata
        )
    return dc.field(default=default, metadata=metadata)


def section(factory: Callable[[], Any], doc: str) -> Any:
    """A nested parameter dataclass (its own fields carry their declarations) and what it holds."""
    return dc.field(default_factory=factory, metadata={"doc": doc})


def describe(bound: Bound | ListBound | None) -> str:
    """A bound as the generated docstrings write it: "(0, 1]", "one of 'slsqp', 'snopt'"."""
    if bound is None:
        return "true or false"
    if isinstance(bound, ListBound):
        if bound.size is not None:
            count = f"{bound.size} values"
        elif bound.max_items is not None:
            count = f"at most {bound.max_items} values"
        else:
            count = "a list"
        if isinstance(bound.item, tuple):
            return f"{count}, in {', '.join(describe(b) for b in bound.item)}"
        return count if bound.item is None else f"{count}, each {describe(bound.item)}"
    if bound.choices:
        return "one of " + ", ".join(repr(c) for c in bound.choices)
    if bound.max_chars is not None:
        return f"at most {bound.max_chars} characters"
    return _interval(bound)


def parameters(cls: type) -> type:
    """Class decorator (above ``@dc.dataclass``): the ``BOUNDS`` table and the Args section of
    the docstring of ``cls``, built from its fields' ``param`` and ``section`` declarations."""
    fields = dc.fields(cls)
    cls.BOUNDS = {  # type: ignore[attr-defined]
        f.name: f.metadata["bound"] for f in fields if f.metadata.get("bound") is not None
    }
    entries = []
    for f in fields:
        if "unit" in f.metadata:
            head = f"{f.name} ({f.metadata['unit']}; {describe(f.metadata['bound'])}): "
        else:
            head = f"{f.name}: "
        entries.append(
            textwrap.fill(
                head + f.metadata.get("doc", ""),
                width=96,
                initial_indent=" " * 4,
                subsequent_indent=" " * 8,
                break_long_words=False,
                break_on_hyphens=False,
            )
        )
    summary = inspect.cleandoc(cls.__doc__ or "")
    cls.__doc__ = summary + "\n\nArgs:\n" + "\n".join(entries) + "\n"
    return cls
