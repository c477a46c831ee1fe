"""Monte-Carlo sweeps: many variations of one scenario, each run one Dask task.

A sweep file names a base scenario and what to vary::

    base: open_floor                        # a shipped scenario, or a path relative to the sweep file
    scenario_name: null                     # optional: one entry of a multi-scenario file
    overrides: "duration_s: 40"             # optional inline YAML applied to the base
    vary:                                   # a grid: the runs are the product of the lists
      random_seed: [0, 1, 2]
      goal.configuration: [[0.1, 0.0, 0.0, 0.0, 0.0], [0.0, 0.1, 0.5, 0.0, 0.0]]
    random:                                 # optional random draws, `samples` per grid point
      seed: 7
      samples: 4
      draws:
        initial_configuration[2]: {uniform: [-0.5, 0.5]}
        params.control.horizon_steps: {choice: [8, 10, 12]}
        noise.mocap_position_std_m: {normal: [0.002, 0.0005]}
    field:                                  # optional generated fields (see below)
      generator: real_field                 # or box_arena, open_box_arena, tight_field
      seeds: [0, 1, 2]
      options: {start_heading_rad: 0.0}     # keyword arguments of the generator

Example sweep files ship with the package (``shipped_sweeps()``: ``noise_seeds``, the noisy
twin over noise seeds, and ``generated_fields``); ``twosr sweep NAME`` takes their names.

A dotted name addresses any scenario field (``params.control.horizon_steps``), ``[i]`` one
entry of a list (``initial_configuration[2]``). Each run's scenario is the base with its inputs
set, then loaded and validated by the project's own loader. Before any run starts the sweep
is checked as a scenario is: its size from the sizes alone (at most MAX_SWEEP_RUNS runs), every
generator option a run can get (``field_option_bounds``), and the base, the base with its
overrides and run 0 built and validated (``check_first_run``): a misspelled dotted name, a bad
``overrides`` or a broken base is one ConfigError. A bad value that only some runs get fails
those runs with the loader's message (their rows' ``exception``), never the sweep.

``field``: each seed becomes one more grid axis, ``field.seed``; the run's workspace, obstacles,
object, start and goal come from ``twosr_drake.planning.fields.<generator>(seed=seed,
params=<the base's params>, **options)`` (the seeded field generator; ``box_arena`` and
``open_box_arena`` need ``count`` in the options, ``tight_field`` takes an optional ``kind``),
the rest (time budget, noise, parameters, simulator settings) from the base; the field's seed
becomes the run's ``random_seed`` unless the run sets one. ``vary`` or ``random`` may vary a
generator option as ``field.options.<name>``.

Execution (``run_sweep``): every run is one call of the public
``simulate(prepare_run(scenario))`` in a worker process that imports this package
(``run_one``); only the sweep file's text and the run's inputs travel to a worker, never a
diagram. Each finished row is appended to the sweep's
journal (``DIR/results.parquet.parts/``, one small Parquet file per row, each written
atomically: a killed sweep loses no finished row, and a row costs the same however many came
before it); when the sweep ends or is interrupted the journal is folded into
``DIR/results.parquet`` (one table sorted by run id) once. ``read_results`` and
``resume=True`` read the table and the journal, so what finished is always readable and a
resumed sweep runs only what is missing.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses as dc
import functools
import itertools
import math
import os
import re
import time
import traceback
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from twosr_drake.bounds import (
    BOX_ARENA_COUNT,
    HEADING,
    MAX_BOX_ARENA_COVERAGE,
    MAX_OBSTACLES,
    MAX_SEED,
    MAX_SWEEP_RUNS,
    Bound,
    check_value,
    one_of,
    positive,
)
from twosr_drake.errors import ConfigError

RESULTS_FILE = "results.parquet"
"""Name of the results table inside the sweep's output directory."""

RESULTS_JOURNAL = RESULTS_FILE + ".parts"
"""Folder beside the table holding the rows finished since it was last written, one Parquet
file per row (``row-<run id>.parquet``), until they are folded into the table."""

RUN_ID = "run_id"
"""Column with the run's index in the sweep's expansion (the grid, then the random samples)."""

WALL_TIME_COLUMNS = (
    "wall_time_s",
    "setup_wall_time_s",
    "simulate_wall_time_s",
    "simulation_wall_time_s",
    "median_solve_time_ms",
)
"""Columns that measure the machine, not the run: they differ between repeats of a sweep."""

SINGLE_THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "DRAKE_NUM_THREADS": "1",
}
"""Environment of a sweep worker process: one thread each for OpenMP, OpenBLAS, MKL and Drake's
own parallelism, so N workers on N cores do not oversubscribe them (they take effect when a
process starts, before numpy and pydrake load)."""

FIELD_GENERATORS = ("real_field", "box_arena", "open_box_arena", "tight_field")
"""The seeded field families of twosr_drake.planning.fields a sweep can draw from."""


def field_option_bounds() -> dict[str, dict[str, tuple]]:
    """Each generator's options a sweep may set: generator -> option -> (bound, integer only),
    within which the generator ends (twosr_drake.bounds: BOX_ARENA_COUNT,
    MAX_BOX_ARENA_COVERAGE)."""
    from twosr_drake.planning.fields import TIGHT_KINDS

    return {
        "real_field": {"start_heading_rad": (HEADING, False)},
        "box_arena": {
            "count": (Bound(*BOX_ARENA_COUNT), True),
            "coverage": (positive(MAX_BOX_ARENA_COVERAGE), False),
        },
        "open_box_arena": {
            "count": (Bound(1, MAX_OBSTACLES), True),
            "coverage": (positive(1.0), False),
        },
        "tight_field": {"kind": (one_of(*TIGHT_KINDS), False)},
    }


FIELD_REQUIRED_OPTIONS = {"box_arena": ("count",), "open_box_arena": ("count",)}
"""Options a generator has no default for."""

_PATH_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")
_DISTRIBUTIONS = ("uniform", "normal", "choice", "integers")


@dc.dataclass
class SweepSpec:
    """A loaded sweep file.

    Args:
        source: the file it came from (for messages and relative paths).
        base: the base scenario file (absolute).
        scenario_name: optional entry of the base file.
        overrides: optional inline YAML applied to the base before the run's inputs.
        vary: dotted name -> values; the grid is their product, in file order.
        random_seed: seed of the random draws.
        random_samples: draws per grid point (0: no random draws).
        draws: dotted name -> {distribution: arguments}.
        field_generator: name of the generator in twosr_drake.planning.fields.
        field_seeds: generated-field seeds (an extra grid axis ``field.seed``), or empty.
        field_options: keyword arguments of the field generator.
    """

    source: str
    base: Path
    scenario_name: str | None = None
    overrides: str | None = None
    vary: dict[str, list] = dc.field(default_factory=dict)
    random_seed: int = 0
    random_samples: int = 0
    draws: dict[str, dict] = dc.field(default_factory=dict)
    field_generator: str = "real_field"
    field_seeds: list[int] = dc.field(default_factory=list)
    field_options: dict = dc.field(default_factory=dict)


def _parse_path(name: str, where: str) -> list:
    """``params.control.horizon_steps`` -> ["params", "control", "horizon_steps"];
    ``initial_configuration[2]`` -> ["initial_configuration", 2]."""
    tokens = []
    for part in name.split("."):
        matches = list(_PATH_TOKEN.finditer(part))
        if (
            not matches
            or "".join(m.group(0) for m in matches) != part
            or matches[0].group(1) is None
        ):
            raise ConfigError(where, f"{name!r} is not a dotted field name (a.b, a[2].c)")
        tokens += [m.group(1) if m.group(1) is not None else int(m.group(2)) for m in matches]
    return tokens


SHIPPED_SWEEPS_FOLDER = "sweeps"
"""Where the example sweep files ship, inside the package's scenarios (``scenarios/sweeps/``)."""


def shipped_sweeps() -> list[str]:
    """Names of the sweep files shipped with the package (``noise_seeds``, ...)."""
    from twosr_drake.scenario import shipped_names

    return shipped_names(SHIPPED_SWEEPS_FOLDER)


def sweep_path(name_or_path: str | Path) -> Path:
    """A sweep file: the path itself when it exists, else the shipped sweep of that name
    (``noise_seeds`` or ``noise_seeds.yaml``). Raises ConfigError naming what was asked for."""
    from twosr_drake.scenario import path_exists, shipped_file

    path = Path(name_or_path)
    if path_exists(path) or path.parent != Path("."):
        return path
    shipped = shipped_file(path, SHIPPED_SWEEPS_FOLDER)
    if shipped is not None:
        return shipped
    raise ConfigError(
        "<file>",
        f"no such file, and no shipped sweep of that name (shipped: {', '.join(shipped_sweeps())})",
        str(name_or_path),
    )


def load_sweep(filename: str | Path) -> SweepSpec:
    """Load and check a sweep file; errors are ConfigError "<file>: <field>: <reason>"."""
    from twosr_drake.yaml_io import read_yaml

    source = str(filename)
    raw = read_yaml(filename)
    try:
        return _spec_from_plain(raw, Path(filename).resolve().parent, source)
    except ConfigError as e:
        raise e.with_source(source) from None


def _spec_from_plain(raw, directory: Path, source: str) -> SweepSpec:
    if not isinstance(raw, dict):
        raise ConfigError("<file>", "a sweep file is a mapping with at least `base`")
    known = {"base", "scenario_name", "overrides", "vary", "random", "field"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ConfigError(unknown[0], f"unknown key; a sweep file knows {sorted(known)}")
    from twosr_drake.scenario import shipped_file, shipped_scenarios

    if not isinstance(raw.get("base"), str) or not raw["base"] or "\0" in raw["base"]:
        raise ConfigError(
            "base", "needs the path of the base scenario file or a shipped scenario's name"
        )
    try:
        base = (directory / raw["base"]).resolve()
        found = base.is_file()
    except OSError as e:
        raise ConfigError("base", f"cannot read {raw['base'][:80]!r}: {e.strerror}") from None
    if not found:
        shipped = shipped_file(raw["base"])
        if shipped is None:
            raise ConfigError(
                "base",
                f"no such file: {base}, and no shipped scenario of that name "
                f"(shipped: {', '.join(shipped_scenarios())})",
            )
        base = shipped.resolve()
    spec = SweepSpec(
        source=source,
        base=base,
        scenario_name=raw.get("scenario_name"),
        overrides=raw.get("overrides"),
    )
    if spec.scenario_name is not None and not isinstance(spec.scenario_name, str):
        raise ConfigError("scenario_name", "must be the name of one scenario of the base file")
    if spec.overrides is not None and not isinstance(spec.overrides, str):
        raise ConfigError("overrides", "must be a YAML string")
    vary = raw.get("vary") or {}
    if not isinstance(vary, dict):
        raise ConfigError("vary", "must map dotted field names to lists of values")
    for name, values in vary.items():
        _parse_path(str(name), f"vary.{name}")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"vary.{name}", "needs a non-empty list of values")
        spec.vary[str(name)] = values
    field_inputs = [n for n in vary if str(n).startswith("field.")]
    if field_inputs and raw.get("field") is None:
        raise ConfigError(
            f"vary.{field_inputs[0]}",
            "varies a field generator option, but there is no `field` section",
        )
    rand = raw.get("random")
    if rand is not None:
        if not isinstance(rand, dict) or set(rand) - {"seed", "samples", "draws"}:
            raise ConfigError("random", "knows seed, samples and draws")
        spec.random_seed = _integer(rand.get("seed", 0), 0, MAX_SEED, "random.seed")
        spec.random_samples = _integer(rand.get("samples", 1), 1, MAX_SWEEP_RUNS, "random.samples")
        draws = rand.get("draws") or {}
        if not isinstance(draws, dict) or not draws:
            raise ConfigError(
                "random.draws", "needs at least one dotted name: {distribution: args}"
            )
        for name, dist in draws.items():
            where = f"random.draws.{name}"
            _parse_path(str(name), where)
            if name in spec.vary:
                raise ConfigError(where, "is also in vary; a field is varied one way")
            _check_distribution(dist, where)
            spec.draws[str(name)] = dist
    field = raw.get("field")
    if field is not None:
        if not isinstance(field, dict) or set(field) - {"generator", "seeds", "options"}:
            raise ConfigError("field", "knows generator, seeds and options")
        generator = field.get("generator", "real_field")
        if generator not in FIELD_GENERATORS:
            raise ConfigError(
                "field.generator", f"must be one of {FIELD_GENERATORS}, got {generator!r}"
            )
        seeds = field.get("seeds")
        if not isinstance(seeds, list) or not seeds:
            raise ConfigError("field.seeds", "needs a non-empty list of integer seeds >= 0")
        for i, seed in enumerate(seeds):
            _integer(seed, 0, MAX_SEED, f"field.seeds[{i}]")
        options = field.get("options") or {}
        if not isinstance(options, dict):
            raise ConfigError("field.options", "must be a mapping of generator arguments")
        spec.field_generator = generator
        spec.field_seeds, spec.field_options = list(seeds), dict(options)
        _check_field_options(spec)
    _check_size(spec)
    return spec


def _integer(value, low: int, high: int, where: str) -> int:
    """``value`` when it is an integer (not a bool) in low..high, else ConfigError."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(where, f"must be an integer in [{low}, {high}], got {value!r}"[:200])
    return value


def _check_size(spec: SweepSpec) -> None:
    """The sweep's run count, from the sizes alone (a 1000 x 1000 x 1000 grid is never built)."""
    grid = [len(values) for values in spec.vary.values()] + (
        [len(spec.field_seeds)] if spec.field_seeds else []
    )
    points = math.prod(grid)
    runs = points * max(spec.random_samples, 1)
    if runs <= MAX_SWEEP_RUNS:
        return
    axes = " x ".join(str(n) for n in grid) or "1"
    where = (
        "random.samples" if points <= MAX_SWEEP_RUNS else ("vary" if spec.vary else "field.seeds")
    )
    count = f"{runs:.3g}" if runs < 10**18 else "over 1e18"
    raise ConfigError(
        where,
        f"the sweep has {count} runs ({axes} grid points x "
        f"{max(spec.random_samples, 1)} samples); at most {MAX_SWEEP_RUNS}",
    )


def _check_field_options(spec: SweepSpec) -> None:
    """Every generator option a run can get (the options, each value of a ``vary`` list, the
    range of a draw) against field_option_bounds(), before any field is generated."""
    bounds = field_option_bounds()[spec.field_generator]
    prefix = "field.options."

    def check(name, value, where):
        if name not in bounds:
            raise ConfigError(where, f"{spec.field_generator} takes the options {sorted(bounds)}")
        bound, integral = bounds[name]
        if value is None or integral and (isinstance(value, bool) or not isinstance(value, int)):
            raise ConfigError(
                where, f"must be {'an integer' if integral else 'a number'}, got {value!r}"[:200]
            )
        check_value(value, bound, where)

    for name, value in spec.field_options.items():
        check(str(name), value, f"field.options.{name}")
    for name in FIELD_REQUIRED_OPTIONS.get(spec.field_generator, ()):
        if (
            name not in spec.field_options
            and prefix + name not in spec.vary
            and prefix + name not in spec.draws
        ):
            raise ConfigError("field.options", f"{spec.field_generator} needs the option {name}")
    for name, values in spec.vary.items():
        if name.startswith(prefix):
            for i, value in enumerate(values):
                check(name[len(prefix) :], value, f"vary.{name}[{i}]")
    for name, dist in spec.draws.items():
        if not name.startswith(prefix):
            continue
        option, where = name[len(prefix) :], f"random.draws.{name}"
        kind, args = next(iter(dist.items()))
        if option in bounds and kind == "normal":
            raise ConfigError(
                where,
                "a generator option takes a bounded draw (uniform, integers or choice), not normal",
            )
        if option in bounds and kind == "uniform" and bounds[option][1]:
            raise ConfigError(where, "an integer option takes integers or choice")
        if kind == "integers" and all(isinstance(a, int) for a in args):
            args = [args[0], args[1] - 1]  # numpy's high is exclusive
        for i, value in enumerate(args):
            check(option, value, f"{where}.{kind}[{i}]")


def _check_distribution(dist, where: str) -> None:
    if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in _DISTRIBUTIONS:
        raise ConfigError(
            where, f"needs one distribution of {_DISTRIBUTIONS}, e.g. {{uniform: [0, 1]}}"
        )
    kind, args = next(iter(dist.items()))
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise ConfigError(f"{where}.choice", "needs a non-empty list")
        return
    if not (
        isinstance(args, list)
        and len(args) == 2
        and all(isinstance(a, (int, float)) and math.isfinite(a) for a in args)
    ):
        raise ConfigError(f"{where}.{kind}", "needs two finite numbers")
    if kind in ("uniform", "integers") and not args[0] < args[1]:
        raise ConfigError(f"{where}.{kind}", "needs low < high")
    if kind == "normal" and not args[1] >= 0:
        raise ConfigError(f"{where}.normal", "needs a standard deviation >= 0")


def _draw(dist: dict, rng: np.random.Generator):
    kind, args = next(iter(dist.items()))
    if kind == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if kind == "normal":
        return float(rng.normal(args[0], args[1]))
    if kind == "integers":
        return int(rng.integers(args[0], args[1]))
    return copy.deepcopy(args[int(rng.integers(len(args)))])


def expand(spec: SweepSpec) -> list[dict[str, Any]]:
    """The runs of a sweep, in order: run i's inputs (dotted name -> value).

    The grid (``vary`` and ``field.seed``) in file order, the last axis fastest; with random
    draws, ``random.samples`` runs per grid point. Run i's draws come from a generator seeded
    with (random.seed, i), so they do not depend on how many runs there are or which ran.
    """
    axes = dict(spec.vary)
    if spec.field_seeds:
        axes["field.seed"] = spec.field_seeds
    grid = [dict(zip(axes, values)) for values in itertools.product(*axes.values())] or [{}]
    runs: list[dict[str, Any]] = []
    for point in grid:
        for _ in range(max(spec.random_samples, 1)):
            inputs = copy.deepcopy(point)
            if spec.random_samples:
                rng = np.random.default_rng([spec.random_seed, len(runs)])
                inputs.update({name: _draw(dist, rng) for name, dist in spec.draws.items()})
            runs.append(inputs)
    return runs


def _set_path(plain, tokens: list, value, name: str) -> None:
    node = plain
    for i, token in enumerate(tokens):
        last = i == len(tokens) - 1
        if isinstance(token, int):
            if not isinstance(node, list) or not 0 <= token < len(node):
                raise ConfigError(name, f"index [{token}] is outside the list")
        elif not isinstance(node, dict) or token not in node:
            raise ConfigError(name, f"the scenario has no field {token!r} there")
        if last:
            node[token] = value
        else:
            if node[token] is None:
                raise ConfigError(name, f"{token!r} is not set in the base scenario")
            node = node[token]


@functools.lru_cache(maxsize=8)
def _base_scenario(base: Path, mtime_ns: int, scenario_name: str | None, overrides: str | None):
    """The loaded base scenario, parsed once per process (a worker runs many runs of it)."""
    from twosr_drake.scenario import load_scenario

    return load_scenario(base, scenario_name=scenario_name, overrides=overrides)


def check_first_run(spec: SweepSpec, runs: list[dict[str, Any]]) -> None:
    """Build and validate the base (with its overrides) and run 0's scenario before any run
    starts: a broken base, a bad ``overrides`` or a misspelled dotted name (every run has every
    varied name) is one ConfigError naming the sweep file, not a failed row per run.

    A value that only some runs get is still checked per run (its row's ``exception``).
    """
    try:
        _base_scenario(spec.base, spec.base.stat().st_mtime_ns, spec.scenario_name, None)
    except ConfigError as e:
        raise ConfigError("base", str(e), spec.source) from None
    if spec.overrides:
        try:
            _base_scenario(
                spec.base, spec.base.stat().st_mtime_ns, spec.scenario_name, spec.overrides
            )
        except ConfigError as e:
            raise ConfigError(f"overrides: {e.field}", e.reason, spec.source) from None
    inputs = runs[0]
    shown = ", ".join(f"{name}={value!r}" for name, value in inputs.items())
    shown = shown if len(shown) <= 120 else shown[:117] + "..."
    try:
        run_scenario(spec, inputs)
    except ConfigError as e:
        field = e.field
        if field in spec.vary:
            field = f"vary.{field}"
        elif field in spec.draws:
            field = f"random.draws.{field}"
        raise ConfigError(
            field,
            f"{e.reason} (run 0 of {len(runs)}: {shown or 'the base'}; "
            "checked before any run starts)",
            spec.source,
        ) from None


def run_scenario(spec: SweepSpec, inputs: dict[str, Any]):
    """The validated Scenario of one run: the base, its overrides, then the run's inputs."""
    from twosr_drake.scenario import Scenario, validate_scenario
    from twosr_drake.yaml_io import convert, to_plain

    scenario = copy.deepcopy(
        _base_scenario(spec.base, spec.base.stat().st_mtime_ns, spec.scenario_name, spec.overrides)
    )
    field_prefix = "field.options."
    if "field.seed" in inputs:
        options = dict(spec.field_options)
        options.update(
            {k[len(field_prefix) :]: v for k, v in inputs.items() if k.startswith(field_prefix)}
        )
        scenario = _generated_field(scenario, spec.field_generator, inputs["field.seed"], options)
    plain = to_plain(scenario)
    for name, value in inputs.items():
        if not name.startswith("field."):
            _set_path(plain, _parse_path(name, name), copy.deepcopy(value), name)
    # The project's typed loader on the plain values (no YAML text in between).
    scenario = convert(plain, Scenario, "")
    validate_scenario(scenario)
    return scenario


def _generated_field(scenario, generator: str, seed: int, options: dict):
    """The base scenario with a generated field's geometry, start and goal."""
    try:
        from twosr_drake.planning import fields
    except ImportError:
        raise ConfigError(
            "field",
            "generated fields need twosr_drake.planning.fields, which this "
            "installation does not have",
        ) from None
    try:
        field = getattr(fields, generator)(seed=seed, params=scenario.params, **options)
    except (TypeError, ValueError) as error:
        raise ConfigError("field.options", f"{generator}: {error}") from None
    return dc.replace(
        scenario,
        name=field.name,
        random_seed=field.random_seed,
        workspace=field.workspace,
        obstacles=field.obstacles,
        manipulandum=field.manipulandum,
        initial_configuration=field.initial_configuration,
        goal=field.goal,
    )


def _metrics(log, scenario) -> dict[str, Any]:
    """What a row records of a finished run."""
    from twosr_drake.geometry import wrap_angle

    q = log.signals["configuration"]
    reached = log.termination == "goal_reached"
    # A touch is a failure even when the goal was reached (the run's collision witness ends a
    # run at a touch, so this only adds a touch the witness could not see: a start in contact).
    touched = not log.min_clearance_m > 0.0
    row = dict(
        termination=log.termination,
        success=reached and not touched,
        simulated_s=float(log.time[-1]) if len(log.time) else 0.0,
        time_to_goal_s=float(log.time[-1]) if reached else math.nan,
        transitions=int(log.stiffness_transitions().sum()),
        simulation_wall_time_s=float(log.wall_time_s),
        mpc_failures=int(log.signals["solver_stats"][-1, 3])
        if "solver_stats" in log.signals
        else 0,
        median_solve_time_ms=float(1e3 * np.median(log.solve_times_s))
        if len(log.solve_times_s)
        else math.nan,
    )
    row["min_clearance_m"] = log.min_clearance_m
    goal = scenario.goal.configuration
    if goal is not None:
        final = q[-1]
        row["position_error_m"] = float(np.hypot(*(final[:2] - np.asarray(goal[:2]))))
        row["heading_error_rad"] = float(abs(wrap_angle(final[2] - goal[2])))
        row["curvature_error_per_m"] = float(np.max(np.abs(final[3:] - np.asarray(goal[3:]))))
    return row


FAILURE_CLASSES = ("error", "collision", "time_budget")
"""Terminations of failed runs, worst first (a reached run that touched counts as collision)."""


def failure_class(row: dict[str, Any]) -> str | None:
    """The failure class of a results row (FAILURE_CLASSES), None for a success."""
    if row["success"]:
        return None
    return "collision" if row["termination"] == "goal_reached" else row["termination"]


RESULT_COLUMNS = (
    "termination",
    "success",
    "simulated_s",
    "time_to_goal_s",
    "transitions",
    "min_clearance_m",
    "position_error_m",
    "heading_error_rad",
    "curvature_error_per_m",
    "mpc_failures",
    "wall_time_s",
    "setup_wall_time_s",
    "simulate_wall_time_s",
    "simulation_wall_time_s",
    "median_solve_time_ms",
    "exception",
)
"""Every row's result columns, after ``run_id`` and the run's inputs.

termination is ``simulate``'s ("goal_reached", "collision", "time_budget") or "error" (the
exception column has the text); success is the goal reached without a touch (min_clearance_m
> 0; every other run is a failure of the class its termination names, FAILURE_CLASSES);
time_to_goal_s is NaN unless the goal was reached; transitions counts the physical stiffness
changes of both segments; min_clearance_m is ``SimulationLog.min_clearance_m``, the smallest
distance of the wheel-inclusive footprint to an obstacle, the object or a wall over the run's
samples (0 after a collision); the *_error
columns compare the last configuration with the goal. wall_time_s is the whole task in the
worker, setup_wall_time_s the building of its scenario (base, generated field, inputs,
validation), simulate_wall_time_s the ``prepare_run`` and ``simulate`` calls (plans, diagram
build, run),
simulation_wall_time_s the simulator alone."""


def run_one(
    sweep_text: str, sweep_dir: str, sweep_source: str, run_id: int, inputs: dict[str, Any]
) -> dict[str, Any]:
    """One run as a row: build its scenario, ``simulate`` it, measure it. Never raises.

    Plain arguments only (the sweep file's text, not a diagram), so a Dask worker that imports
    this package rebuilds everything itself.
    """
    from twosr_drake.diagrams.simulation import simulate
    from twosr_drake.run_plan import prepare_run
    from twosr_drake.yaml_io import read_yaml

    start = time.perf_counter()
    row: dict[str, Any] = {RUN_ID: run_id, **inputs}
    result: dict[str, Any] = {name: math.nan for name in RESULT_COLUMNS}
    result.update(termination="error", success=False, transitions=-1, mpc_failures=-1, exception="")
    try:
        spec = _spec_from_plain(read_yaml(data=sweep_text), Path(sweep_dir), sweep_source)
        scenario = run_scenario(spec, inputs)
        result["setup_wall_time_s"] = time.perf_counter() - start
        simulate_start = time.perf_counter()
        log = simulate(prepare_run(scenario))
        result["simulate_wall_time_s"] = time.perf_counter() - simulate_start
        result.update(_metrics(log, scenario))
    except Exception as error:  # noqa: BLE001 - a failed run is a row, never the sweep's end.
        result["exception"] = "".join(traceback.format_exception_only(type(error), error)).strip()
    result["wall_time_s"] = time.perf_counter() - start
    row.update(result)
    return row


def read_results(out_dir: str | Path):
    """The results of a sweep directory as one pyarrow Table sorted by run id: the table and
    the rows its journal holds (a sweep still running or killed); None when there are none."""
    import pyarrow as pa

    rows = _read_rows(Path(out_dir))
    if rows is None:
        return None
    return pa.Table.from_pylist(sorted(rows, key=lambda r: r[RUN_ID]))


def _read_rows(out_dir: Path) -> list[dict] | None:
    """Rows of the table and of its journal, one per run id; None when there is neither."""
    import pyarrow.parquet as pq

    paths = [out_dir / RESULTS_FILE] if (out_dir / RESULTS_FILE).exists() else []
    paths += sorted((out_dir / RESULTS_JOURNAL).glob("row-*.parquet"))
    if not paths:
        return None
    # A sweep killed between writing the table and dropping the journal has a row in both.
    return list(
        {row[RUN_ID]: row for path in paths for row in pq.read_table(path).to_pylist()}.values()
    )


def _atomic_write(rows: list[dict], path: Path, columns: list[str]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist([{c: _plain_cell(r.get(c)) for c in columns} for r in rows])
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def _append_row(row: dict, out_dir: Path, columns: list[str]) -> None:
    """The row as one file of the journal: a cost per row independent of the rows before."""
    journal = out_dir / RESULTS_JOURNAL
    journal.mkdir(exist_ok=True)
    _atomic_write([row], journal / f"row-{row[RUN_ID]:06d}.parquet", columns)


def _fold_journal(rows: list[dict], out_dir: Path, columns: list[str]) -> None:
    """Write ``rows`` (the table's and the journal's) as the table, sorted by run id, then
    drop the journal: one rewrite per sweep invocation."""
    _atomic_write(sorted(rows, key=lambda r: r[RUN_ID]), out_dir / RESULTS_FILE, columns)
    _drop_journal(out_dir)


def _drop_journal(out_dir: Path) -> None:
    journal = out_dir / RESULTS_JOURNAL
    if journal.exists():
        for part in journal.iterdir():
            part.unlink()
        journal.rmdir()


def _plain_cell(value):
    if isinstance(value, np.generic):
        return value.item()
    return value


@dc.dataclass
class SweepResult:
    """What ``run_sweep`` did.

    Args:
        table: path of the results table.
        total: runs in the sweep.
        ran: runs executed now (the rest were already in the table, with resume).
        failed: rows whose termination is "error".
        wall_time_s: wall time of this invocation.
    """

    table: Path
    total: int
    ran: int
    failed: int
    wall_time_s: float


def run_sweep(
    sweep_file: str | Path,
    out_dir: str | Path,
    *,
    workers: int = 2,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    on_row: Callable[[dict], None] | None = None,
    client=None,
) -> SweepResult:
    """Run every run of a sweep file and stream the rows into ``out_dir/results.parquet``.

    Args:
        sweep_file: the sweep YAML.
        out_dir: output directory (created).
        workers: Dask worker processes of the LocalCluster on 127.0.0.1; 0 runs the runs
            one after the other in this process, with one BLAS/OpenMP thread as a worker has
            (same rows bit for bit, no Dask).
        scheduler: address of an existing Dask scheduler instead of a LocalCluster; its
            workers must have this package installed.
        resume: keep the rows already in the table and run only the missing run ids.
        progress: show a progress bar (tqdm) on stderr.
        on_row: called with each finished row (tests use it to interrupt a sweep).
        client: an open ``distributed.Client`` to run on (its workers warmed up with
            ``warm_up_workers``), instead of starting a cluster; left open.
    """
    start = time.perf_counter()
    spec = load_sweep(sweep_file)
    runs = expand(spec)
    check_first_run(spec, runs)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / RESULTS_FILE
    columns = [RUN_ID] + list(dict.fromkeys(k for run in runs for k in run)) + list(RESULT_COLUMNS)
    rows: list[dict] = []
    if resume:
        rows = _read_rows(out_dir) or []
    else:  # an earlier sweep's rows are not this one's
        _drop_journal(out_dir)
        path.unlink(missing_ok=True)
    done = {r[RUN_ID] for r in rows}
    todo = [(i, run) for i, run in enumerate(runs) if i not in done]
    text = Path(sweep_file).read_text()
    args = (text, str(Path(sweep_file).resolve().parent), str(sweep_file))
    bar = _progress_bar(len(runs), len(done), progress)

    def finished(row):
        rows.append(row)
        _append_row(row, out_dir, columns)
        bar.update(1)
        if row["termination"] == "error":
            bar.set_postfix_str(f"run {row[RUN_ID]} failed")
        if on_row is not None:
            on_row(row)

    try:
        for row in _execute(todo, args, workers, scheduler, client):
            finished(row)
    finally:
        bar.close()
        if rows:  # interrupted or not, what finished is one table
            _fold_journal(rows, out_dir, columns)
    if not path.exists():  # nothing ran: the table is there, empty
        _fold_journal(rows, out_dir, columns)
    failed = sum(r["termination"] == "error" for r in rows)
    return SweepResult(path, len(runs), len(todo), failed, time.perf_counter() - start)


def _progress_bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="run", desc="sweep", disable=not enabled)


def warm_up() -> str:
    """Import what every run needs, once per process, outside any run's timing: the
    simulation, the planner and its fields, OMPL, and the metrics' geometry."""
    import importlib

    for module in (
        "twosr_drake.diagrams.simulation",
        "twosr_drake.planning",
        "twosr_drake.planning.fields",
        "twosr_drake.planning.execution",
        "twosr_drake.planning.rigid",
        "twosr_drake.geometry",
    ):
        # An installation without the planner still runs obstacle-free sweeps.
        with contextlib.suppress(ImportError):
            importlib.import_module(module)
    return f"pid {os.getpid()}"


def start_cluster(workers: int):
    """A LocalCluster on 127.0.0.1 for a sweep and a Client on it, its workers warmed up.

    One single-threaded process per worker (``SINGLE_THREAD_ENV``; Drake and the solvers hold
    the GIL, so threads would not run runs in parallel): each imports the package once.
    """
    import dask
    from distributed import Client, LocalCluster

    # Dask's statistical profiler samples every worker's stack every 10 ms and takes the GIL
    # from the run to do it: measured, a run took 1.19x its serial time on a worker with it.
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            scheduler_port=0,
            dashboard_address=None,
            silence_logs=40,
            env=dict(SINGLE_THREAD_ENV),
        )
    client = Client(cluster)
    warm_up_workers(client)
    return cluster, client


def warm_up_workers(client) -> None:
    """Run ``warm_up`` on every worker of a client (before the first run is timed)."""
    client.run(warm_up)


def _execute(
    todo, args: tuple[str, str, str], workers: int, scheduler: str | None, client=None
) -> Iterable[dict]:
    """Yield the rows of ``todo`` as they finish: in this process, or as Dask tasks."""
    if not todo:
        return
    if workers == 0 and scheduler is None and client is None:
        from threadpoolctl import threadpool_limits

        # As in a worker process: one BLAS/OpenMP thread. It also makes the rows the same
        # bit for bit: OpenBLAS's threaded kernels sum in another order. The limit reaches
        # only the libraries loaded when it is set, so the run's are loaded first (in a fresh
        # process scipy's OpenBLAS would load during the first run, at its default threads);
        # and it is set per run, never held across a yield: a caller that stops between rows
        # leaves this process's thread counts as they were.
        warm_up()
        for run_id, inputs in todo:
            with threadpool_limits(limits=1):
                row = run_one(*args, run_id, inputs)
            yield row
        return
    from distributed import Client, as_completed

    cluster = own_client = None
    active = client
    if active is None:
        if scheduler is None:
            cluster, own_client = start_cluster(workers)
        else:
            own_client = Client(scheduler)
            warm_up_workers(own_client)
        active = own_client
    # Keys unique per sweep: a reused client may have run the same run ids before.
    stamp = f"{os.getpid()}-{time.monotonic_ns()}"
    try:
        futures = [
            active.submit(
                run_one, *args, run_id, inputs, key=f"twosr-run-{run_id}-{stamp}", pure=False
            )
            for run_id, inputs in todo
        ]
        for future in as_completed(futures):
            yield future.result()
    finally:
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()
