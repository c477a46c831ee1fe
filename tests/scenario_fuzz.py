"""Mutated scenarios run through the ``twosr`` CLI in a bounded subprocess, and their verdicts.

Shared by the fuzz test (``tests/test_fuzz.py``, hypothesis) and the fuzz campaign
(``benchmarks/fuzz_campaign.py``, a seeded ``random.Random``): both draw mutations through a
``Chooser``, so the same operators run in both. Test tooling, so it lives in ``tests/`` (on
sys.path under pytest, imported as ``scenario_fuzz``; the campaign puts ``tests/`` there
itself), not in the installed package.

A mutation starts from a shipped scenario's YAML and applies one to three operators: a value
replaced by a hostile one (huge, tiny, negative, NaN, 10^400, wrong type), a parameter set to
a hostile value, a key removed or invented, obstacles multiplied (up to 5000) or the geometry
scaled by up to 1e6, or the text itself attacked (deep nesting, an alias bomb, a 100,000-digit
number, a truncated or binary file). A run's verdict is one of:

- ``completed``: exit 0, 3 or 4 (goal reached, planning failed, time budget ran out);
- ``bad input``: exit 2 with a last stderr line ``twosr: error: FILE: FIELD: REASON``;
- ``traceback``, ``unclear error`` (another exit status or message), ``hang`` (over the
  CPU-time limit, or the wall-time backstop), ``memory`` (a MemoryError or an allocation
  failure under the address-space limit).

``mutate_sweep`` does the same to a shipped sweep file (sizes, seeds, generator options,
dotted names, base, overrides, draws; ``twosr sweep``), ``mutate_grasp`` to the grasp
parameters of a grasp scenario.

A hang is judged on CPU time (``RLIMIT_CPU``), not wall time, so a loaded machine does not
turn a slow run into a hang; the wall-time limit is a backstop for a run that sleeps.
"""

from __future__ import annotations

import dataclasses as dc
import re
import resource
import signal
import subprocess
import sys
import time
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import yaml

EXIT_STATUSES_COMPLETED = (0, 3, 4)
ERROR_LINE = re.compile(r"^twosr: error: \S.*: \S.*: \S.*$")
"""The last stderr line of a bad-input exit: ``twosr: error: FILE: FIELD: REASON``."""

HOSTILE_VALUES: tuple = (
    0,
    -1,
    1,
    0.5,
    2,
    1e-9,
    -1e-9,
    1e-300,
    1e9,
    -1e9,
    1e308,
    -1e308,
    10**400,
    -(10**400),
    int("9" * 60),
    2**64,
    -(2**63),
    10**6,
    float("nan"),
    float("inf"),
    float("-inf"),
    "abc",
    "",
    True,
    None,
    [],
    {},
    [1, 2, 3],
    [[1e6, 1e6], [-1e6, 1e6], [0, -1e6]],
    [0.0] * 5,
    [1e6, -1e6, 0.0, 0.0, 0.0],
)
"""Values a mutation puts in place of a field's."""

TEXT_ATTACKS = (
    "deep_nesting",
    "alias_bomb",
    "huge_number",
    "truncate",
    "binary",
    "huge_name",
    "recursive_alias",
    "tabs",
)


class Chooser(Protocol):
    """Where a mutation's choices come from (hypothesis ``draw`` or a seeded Random)."""

    def choice(self, options: Sequence) -> Any: ...

    def integer(self, low: int, high: int) -> int: ...


class RandomChooser:
    def __init__(self, rng):
        self._rng = rng

    def choice(self, options):
        return options[self._rng.randrange(len(options))]

    def integer(self, low, high):
        return self._rng.randint(low, high)


def _param_paths() -> list[list[str]]:
    """Every leaf field of Params, as a path under ``params``."""
    from twosr_drake.params import Params

    paths = []

    def walk(cls, prefix):
        hints = typing.get_type_hints(cls)
        for f in dc.fields(cls):
            if dc.is_dataclass(hints[f.name]):
                walk(hints[f.name], prefix + [f.name])
            else:
                paths.append(prefix + [f.name])

    walk(Params, ["params"])
    return paths


SCENARIO_PATHS = [
    ["duration_s"],
    ["random_seed"],
    ["name"],
    ["initial_temperatures_degC"],
    ["goal", "configuration"],
    ["goal", "grasp"],
    ["initial_configuration"],
    ["workspace", "x_max"],
    ["workspace", "y_min"],
    ["schedule"],
    ["simulator_config", "max_step_size"],
    ["simulator_config", "accuracy"],
    ["simulator_config", "target_realtime_rate"],
    ["simulator_config", "integration_scheme"],
    ["simulator_config", "start_time"],
    ["manipulandum", "pose"],
    ["obstacles"],
    ["transport"],
]


def _leaf_paths(node, prefix=()) -> list[tuple]:
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in _leaf_paths(v, prefix + (k,))] or [prefix]
    if isinstance(node, list):
        return [p for i, v in enumerate(node) for p in _leaf_paths(v, prefix + (i,))] or [prefix]
    return [prefix]


def _set(raw, path, value) -> None:
    node = raw
    for key in path[:-1]:
        if isinstance(node, dict):
            node = node.setdefault(key, {})
            if not isinstance(node, (dict, list)):
                return
        elif isinstance(node, list) and isinstance(key, int) and key < len(node):
            node = node[key]
        else:
            return
    if isinstance(node, dict) or (isinstance(node, list) and path[-1] < len(node)):
        node[path[-1]] = value


def _delete(raw, path) -> None:
    node = raw
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]


def _scale(node, factor):
    if isinstance(node, list):
        return [_scale(v, factor) for v in node]
    if isinstance(node, dict):
        return {k: _scale(v, factor) for k, v in node.items()}
    if isinstance(node, float) or (isinstance(node, int) and not isinstance(node, bool)):
        return node * factor
    return node


def _attack_text(text: str, attack: str, c: Chooser) -> str | bytes:
    if attack == "deep_nesting":
        depth = c.choice([30, 1000, 100_000])
        return text + "\nextra: " + "[" * depth + "]" * depth + "\n"
    if attack == "alias_bomb":
        lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
        for i in range(1, c.integer(3, 9)):
            lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
        return "\n".join(lines) + f"\nobstacles: [*a{len(lines) - 1}]\n" + text
    if attack == "huge_number":
        return text + "\nduration_s: " + "7" * c.choice([400, 5000, 100_000]) + "\n"
    if attack == "truncate":
        return text[: c.integer(0, len(text))]
    if attack == "binary":
        return text.encode() + bytes(range(256))
    if attack == "huge_name":
        return text + "\nname: " + "n" * c.choice([10_000, 5_000_000]) + "\n"
    if attack == "recursive_alias":
        return text + "\nschedule: &s [*s]\n"
    return text.replace("  ", "\t")


def mutate(text: str, c: Chooser) -> tuple[str | bytes, list[str]]:
    """One mutation of a scenario's YAML text; returns the new text and what was done."""
    raw = yaml.safe_load(text)
    done: list[str] = []
    for _ in range(c.integer(1, 3)):
        op = c.choice(
            [
                "leaf",
                "leaf",
                "param",
                "param",
                "field",
                "delete",
                "unknown",
                "obstacles",
                "scale",
                "text",
            ]
        )
        if op == "text":
            attack = c.choice(TEXT_ATTACKS)
            done.append(f"text:{attack}")
            return _attack_text(yaml.safe_dump(raw, sort_keys=False), attack, c), done
        if op == "leaf":
            path = c.choice(_leaf_paths(raw))
            if path:
                value = c.choice(HOSTILE_VALUES)
                _set(raw, path, value)
                done.append(f"{'.'.join(map(str, path))}={_short(value)}")
        elif op in ("param", "field"):
            path = c.choice(_param_paths() if op == "param" else SCENARIO_PATHS)
            value = c.choice(HOSTILE_VALUES)
            _set(raw, path, value)
            done.append(f"{'.'.join(path)}={_short(value)}")
        elif op == "delete":
            path = c.choice(_leaf_paths(raw))
            if path:
                _delete(raw, path)
                done.append(f"del {'.'.join(map(str, path))}")
        elif op == "unknown":
            raw[c.choice(["speed", "obstacle", "Goal", "params_"])] = 1
            done.append("unknown key")
        elif op == "obstacles":
            copies = c.choice([2, 20, 500, 5000])
            obstacles = raw.get("obstacles")
            # An earlier mutation may have made the list a scalar: multiply the default then.
            if not isinstance(obstacles, list) or not obstacles:
                obstacles = [{"vertices": [[0.3, 0.3], [0.4, 0.3], [0.4, 0.4]]}]
            raw["obstacles"] = obstacles * copies
            done.append(f"obstacles x{copies}")
        elif op == "scale":
            factor = c.choice([1e6, -1.0, 1e-6, 1e3, 2.0])
            for key in ("workspace", "obstacles", "initial_configuration", "goal"):
                if key in raw:
                    raw[key] = _scale(raw[key], factor)
            done.append(f"geometry x{factor:g}")
    return yaml.safe_dump(raw, sort_keys=False, width=1 << 20), done


def _short(value) -> str:
    text = repr(value)
    return text if len(text) < 30 else text[:27] + "..."


@dc.dataclass
class Verdict:
    kind: str  # completed, bad input, traceback, unclear error, hang, memory
    status: int | None  # exit status (None when killed)
    wall_s: float
    last_line: str
    cpu_s: float = float("nan")


WALL_BACKSTOP_FACTOR = 10.0
"""The wall-time backstop is this many times the CPU-time limit."""


def _limit(memory_bytes: int, cpu_s: float) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    seconds = max(1, int(cpu_s))
    resource.setrlimit(resource.RLIMIT_CPU, (seconds, seconds + 5))


def run_cli(argv: list[str], *, timeout_s: float, memory_bytes: int, cwd: Path) -> Verdict:
    """Run ``python -m twosr_drake ARGV`` under an address-space limit and ``timeout_s`` of
    CPU time (wall-time backstop WALL_BACKSTOP_FACTOR times that)."""

    def limit():
        _limit(memory_bytes, timeout_s)

    clock = time.perf_counter()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "twosr_drake", *argv],
            cwd=cwd,
            capture_output=True,
            text=True,
            errors="replace",
            timeout=WALL_BACKSTOP_FACTOR * timeout_s,
            preexec_fn=limit,
        )
    except subprocess.TimeoutExpired:
        return Verdict(
            "hang",
            None,
            time.perf_counter() - clock,
            f"over {WALL_BACKSTOP_FACTOR * timeout_s:.0f} s of wall time",
        )
    return _verdict(done.returncode, done.stderr, time.perf_counter() - clock)


def run_forked(argv: list[str], *, timeout_s: float, memory_bytes: int, cwd: Path) -> Verdict:
    """``twosr_drake.cli.main(ARGV)`` in a forked child of this process, under the same limits.

    The same run as ``run_cli`` without paying for Python's and Drake's start-up each time (a
    campaign's parent imports them once): the child starts from the parent's imported modules,
    its uncaught exceptions print their traceback to its stderr as the CLI's would.
    """
    import os
    import tempfile
    import traceback

    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        clock = time.perf_counter()
        pid = os.fork()
        if pid == 0:  # the child: never returns
            status = 1
            try:
                os.chdir(cwd)
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                # The CLI prints to sys.stdout / sys.stderr, which a test runner may have
                # replaced by its own capture: point them at the files too.
                sys.stdout = open(1, "w", closefd=False)
                sys.stderr = open(2, "w", closefd=False)
                _limit(memory_bytes, timeout_s)
                from twosr_drake.cli import main

                status = main(argv)
            except SystemExit as e:  # argparse's usage errors
                status = e.code if isinstance(e.code, int) else 2
            except BaseException:
                traceback.print_exc()
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(status)
        while True:
            done, wait_status, usage = os.wait4(pid, os.WNOHANG)
            if done:
                break
            if time.perf_counter() - clock > WALL_BACKSTOP_FACTOR * timeout_s:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return Verdict(
                    "hang",
                    None,
                    time.perf_counter() - clock,
                    f"over {WALL_BACKSTOP_FACTOR * timeout_s:.0f} s of wall time",
                )
            time.sleep(0.02)
        wall = time.perf_counter() - clock
        err.seek(0)
        stderr = err.read().decode(errors="replace")
    verdict = _verdict(os.waitstatus_to_exitcode(wait_status), stderr, wall)
    verdict.cpu_s = usage.ru_utime + usage.ru_stime
    return verdict


def _verdict(returncode: int, stderr: str, wall: float) -> Verdict:
    lines = [line for line in stderr.strip().splitlines() if line.strip()]
    last = lines[-1] if lines else ""
    if returncode == -signal.SIGXCPU:
        return Verdict("hang", returncode, wall, "CPU-time limit reached")
    if returncode < 0 and returncode in (-signal.SIGKILL, -signal.SIGSEGV, -signal.SIGABRT):
        kind = "memory" if "MemoryError" in stderr or "bad_alloc" in stderr else "traceback"
        return Verdict(kind, returncode, wall, last)
    if "MemoryError" in stderr or "std::bad_alloc" in stderr:
        return Verdict("memory", returncode, wall, last)
    if "Traceback (most recent call last)" in stderr:
        return Verdict("traceback", returncode, wall, last)
    if returncode in EXIT_STATUSES_COMPLETED:
        return Verdict("completed", returncode, wall, last)
    if returncode == 2 and ERROR_LINE.match(last):
        return Verdict("bad input", 2, wall, last)
    return Verdict("unclear error", returncode, wall, last)


COMMANDS: tuple = (
    ("plan",),
    ("simulate", "--duration", "2"),
    ("simulate", "--duration", "-1"),
    ("simulate", "--controller", "schedule", "--duration", "2"),
)
"""Command lines a mutated scenario runs through. The simulated time is kept short: the
scenario's own budget (up to MAX_DURATION_S, about a minute of wall time) is validated but
not simulated, so a slow run means a hang, not a long budget."""


def write_case(folder: Path, text: str | bytes) -> Path:
    path = folder / "mutated.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


# --- sweep files and grasp parameters ---------------------------------------------------------

SWEEP_BASE_NAME = "base.yaml"
"""The base scenario a fuzzed sweep names, written beside it by ``write_sweep_case``."""

SWEEP_RUN_DURATION_S = 2.0
"""Simulated seconds of each run of a fuzzed sweep (its base's duration_s): a sweep that is
accepted runs all its runs, so they are kept short (the issue's hangs were the sizes)."""

SWEEP_AXIS_VALUES = 2
"""Values kept of each grid axis of a shipped sweep when it seeds a fuzz case."""

SWEEP_HOSTILE_VALUES: tuple = (
    10**8,
    100_000,
    -5,
    True,
    1e-12,
    2.5,
    "field.seed",
    "a\0b",
    "x" * 300,
    "heart_9",
    "open_floor",
)
"""Values of the issue's sweep cases, beside HOSTILE_VALUES."""

SWEEP_PATHS = [
    ["random", "samples"],
    ["random", "seed"],
    ["field", "seeds"],
    ["field", "generator"],
    ["field", "options", "count"],
    ["field", "options", "coverage"],
    ["field", "options", "kind"],
    ["field", "options", "start_heading_rad"],
    ["overrides"],
    ["base"],
    ["scenario_name"],
    ["vary"],
]

SWEEP_NAMES = (
    "random_seed",
    "duration_s",
    "goal.configuraton",
    "params.control.horizon_step",
    "initial_configuration[2]",
    "field.options.count",
    "params.grasp.approach_backoff_step_m",
    "noise.preset",
)
"""Dotted names a fuzzed sweep varies or draws: real ones and misspelled ones."""

DRAWS = (
    {"uniform": [0.0, 1.0]},
    {"normal": [40, 5]},
    {"integers": [20, 100_000]},
    {"choice": [1, 2.5, -5]},
    {"uniform": [-1e9, 1e9]},
)


def sweep_texts() -> dict[str, str]:
    """The shipped sweeps as fuzz seeds: on ``SWEEP_BASE_NAME``, each axis cut to
    SWEEP_AXIS_VALUES values."""
    from twosr_drake.diagrams.sweep import shipped_sweeps, sweep_path

    texts = {}
    for name in shipped_sweeps():
        raw = yaml.safe_load(sweep_path(name).read_text())
        raw["base"] = SWEEP_BASE_NAME
        raw["vary"] = {k: v[:SWEEP_AXIS_VALUES] for k, v in (raw.get("vary") or {}).items()}
        if "field" in raw:
            raw["field"]["seeds"] = raw["field"]["seeds"][:SWEEP_AXIS_VALUES]
        texts[name] = yaml.safe_dump(raw, sort_keys=False)
    return texts


def mutate_sweep(text: str, c: Chooser) -> tuple[str | bytes, list[str]]:
    """One mutation of a sweep file's YAML text; returns the new text and what was done."""
    raw = yaml.safe_load(text)
    done: list[str] = []
    values = HOSTILE_VALUES + SWEEP_HOSTILE_VALUES
    for _ in range(c.integer(1, 3)):
        op = c.choice(["leaf", "leaf", "grid", "random", "field", "delete", "unknown", "text"])
        if op == "text":
            attack = c.choice(TEXT_ATTACKS)
            done.append(f"text:{attack}")
            return _attack_text(yaml.safe_dump(raw, sort_keys=False), attack, c), done
        if op == "leaf":
            path, value = c.choice(SWEEP_PATHS), c.choice(values)
            _set(raw, path, value)
            done.append(f"{'.'.join(path)}={_short(value)}")
        elif op == "grid":
            axes, size = c.integer(1, 3), c.choice([1, 2, 1000])
            raw["vary"] = dict(raw.get("vary") or {}) if isinstance(raw.get("vary"), dict) else {}
            for _ in range(axes):
                name = c.choice(SWEEP_NAMES)
                raw["vary"][name] = [c.choice(values)] * size
            done.append(f"vary {axes} axes x {size}")
        elif op == "random":
            raw["random"] = {
                "seed": c.choice([0, True, -1, 2**64]),
                "samples": c.choice([1, 2, 10**8, -5, True, 0]),
                "draws": {c.choice(SWEEP_NAMES): c.choice(DRAWS)},
            }
            done.append(f"random {_short(raw['random'])}")
        elif op == "field":
            from twosr_drake.diagrams.sweep import FIELD_GENERATORS

            raw["field"] = {
                "generator": c.choice(FIELD_GENERATORS + ("abc",)),
                "seeds": [0],
                "options": {
                    c.choice(["count", "coverage", "kind", "start_heading_rad", "speed"]): c.choice(
                        values
                    )
                },
            }
            done.append(f"field {_short(raw['field'])}")
        elif op == "delete" and raw:
            key = c.choice(sorted(raw))
            del raw[key]
            done.append(f"del {key}")
        elif op == "unknown":
            raw[c.choice(["bases", "Vary", "samples"])] = 1
            done.append("unknown key")
    return yaml.safe_dump(raw, sort_keys=False, width=1 << 20), done


def write_sweep_case(folder: Path, text: str | bytes) -> Path:
    """The fuzzed sweep and its short base (open_floor, SWEEP_RUN_DURATION_S) in ``folder``."""
    from twosr_drake.scenario import scenario_path

    base = yaml.safe_load(scenario_path("open_floor").read_text())
    base["duration_s"] = SWEEP_RUN_DURATION_S
    (folder / SWEEP_BASE_NAME).write_text(yaml.safe_dump(base, sort_keys=False))
    path = folder / "mutated_sweep.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


SWEEP_COMMAND = ("sweep", "--workers", "0")
"""A fuzzed sweep runs serially in the case's process (no Dask cluster per case)."""

GRASP_HOSTILE_VALUES: tuple = (1e-12, 1e-3, 1e-4, 0.3, 1.0, 2.0, 1000, 10**6, 0, -0.01)
"""Grasp parameter values beside HOSTILE_VALUES: the issue's 1e-12 m backoff step and steps,
offsets and counts around the bounds."""


def grasp_param_paths() -> list[list[str]]:
    """Every leaf of Params.grasp, as a path under ``params``."""
    return [p for p in _param_paths() if p[:2] == ["params", "grasp"]]


def mutate_grasp(text: str, c: Chooser) -> tuple[str, list[str]]:
    """One to three grasp parameters of a grasp scenario set to hostile values."""
    raw = yaml.safe_load(text)
    done: list[str] = []
    for _ in range(c.integer(1, 3)):
        path, value = c.choice(grasp_param_paths()), c.choice(HOSTILE_VALUES + GRASP_HOSTILE_VALUES)
        _set(raw, path, value)
        done.append(f"{'.'.join(path)}={_short(value)}")
    return yaml.safe_dump(raw, sort_keys=False, width=1 << 20), done


def shipped_texts() -> dict[str, str]:
    from twosr_drake.scenario import scenario_path, shipped_scenarios

    return {name: scenario_path(name).read_text() for name in shipped_scenarios()}
