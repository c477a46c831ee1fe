"""The walk of a scenario from ``twosr simulate`` to the built diagram (issue 18's figure).

    .venv/bin/python benchmarks/pipeline_walk.py [SCENARIO] [--quiet] [--overrides YAML]

Runs ``twosr_drake.cli.main(["simulate", SCENARIO, "--out", TMP])`` in this process under
``sys.settrace`` and stops it once the run's diagram is built (when
``twosr_drake.diagrams.simulation.make_simulation_diagram`` returns; nothing is simulated).

Definitions (what this measures, independent of how the package is arranged):

- A *stop* is a call of a function defined in a source file of the ``twosr_drake`` package
  (``systems``, ``diagrams``, ``hardware_interface`` included, as pyproject.toml maps them; a
  dataclass's generated ``__init__``/``__eq__`` has no source file and is not one) that
  receives a *walked object* as an argument (``self`` included, ``*args``/``**kwargs`` too).
- The walked objects are every ``twosr_drake.scenario.Scenario``, every
  ``twosr_drake.scenario_view.ScenarioView`` (the same scenario under another type, read
  once) and every ``twosr_drake.run_plan.RunPlan`` (the loaded scenario, its view, the
  RunPlan holding them, and the views made from them on the way: a grasp task's traverse,
  the bend run), and
  their direct sub-objects ``SUB_OBJECTS``: the scenario's own description of the run
  (workspace, obstacles, manipulandum, goal, transport, schedule, noise, simulator config).
  Not ``params``: the parameter set is the plain data every stage is meant to read, and
  following it would measure the planner's and the systems' own call graphs, not the
  scenario's way through the pipeline.
- A module is *entered* when a stop is in a different module from the previous stop (the
  first stop enters its module). The figure is the entries per module: 1 for each module
  when the walk enters each module once.
- A *climb back up* is a stop not called from within the previous stop (the walk returned
  past the previous stop before going on).

Prints the walk (one line per stop: ``module:function``, indented by call depth, a ``^``
marking a climb back up), the entries per module, and the totals. Exit status 0.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import inspect
import sys
import tempfile
from collections import Counter
from pathlib import Path
from types import CodeType, FrameType
from typing import Any

PACKAGE = "twosr_drake"
END = ("twosr_drake.diagrams.simulation", "make_simulation_diagram")
"""The builder whose return ends the walk: the run's diagram is built."""

SUB_OBJECTS = (
    "workspace",
    "obstacles",
    "manipulandum",
    "goal",
    "transport",
    "schedule",
    "noise",
    "simulator_config",
)
"""The direct sub-objects of a Scenario (its fields) that are walked objects too."""


class _DiagramBuilt(BaseException):
    """Raised into the first package call after the diagram is built: ends the run there (a
    BaseException, so that no ``except Exception`` of the code under test swallows it)."""


@dc.dataclass(frozen=True)
class Stop:
    module: str
    function: str
    depth: int
    climb: bool

    @property
    def name(self) -> str:
        short = self.module.removeprefix(PACKAGE + ".")
        return f"{short}:{self.function}"


@dc.dataclass(frozen=True)
class Walk:
    stops: list[Stop]

    @property
    def entries(self) -> Counter[str]:
        """Entries per module (stop in a different module from the previous stop)."""
        counts: Counter[str] = Counter()
        previous = None
        for stop in self.stops:
            if stop.module != previous:
                counts[stop.module] += 1
            previous = stop.module
        return counts

    @property
    def modules(self) -> int:
        return len({s.module for s in self.stops})

    @property
    def climbs(self) -> int:
        return sum(s.climb for s in self.stops)

    def reentered(self) -> dict[str, int]:
        """The modules entered more than once, with their entry counts."""
        return {m: n for m, n in self.entries.items() if n > 1}


def _package_roots() -> list[str]:
    """The source folders of the package's mapped packages (editable install or not)."""
    import importlib

    roots = []
    for name in (
        PACKAGE,
        f"{PACKAGE}.systems",
        f"{PACKAGE}.diagrams",
        f"{PACKAGE}.hardware_interface",
    ):
        module = importlib.import_module(name)
        roots.append(str(Path(module.__file__).resolve().parent) + "/")
    return roots


class _Tracer:
    def __init__(self, sub_objects: tuple[str, ...]) -> None:
        from twosr_drake.run_plan import RunPlan
        from twosr_drake.scenario import Scenario
        from twosr_drake.scenario_view import ScenarioView

        self.walked_types = (Scenario, ScenarioView, RunPlan)
        self.scenario_type = Scenario
        self.roots = _package_roots()
        self.in_package: dict[CodeType, bool] = {}
        self.stops: list[Stop] = []
        self.previous_frame: FrameType | None = None
        self.built = False
        # References to every walked object seen, so that no id is reused by another object.
        self.kept: list[Any] = []
        self.sub_objects = sub_objects
        self.sub_ids: set[int] = set()

    def _package_code(self, code: CodeType) -> bool:
        known = self.in_package.get(code)
        if known is None:
            filename = code.co_filename
            known = filename.startswith("/") and any(
                str(Path(filename).resolve()).startswith(root) for root in self.roots
            )
            self.in_package[code] = known
        return known

    def _walked(self, value: Any) -> bool:
        if isinstance(value, self.walked_types):
            return True
        # A direct sub-object of a walked scenario (identity: None and the like never match).
        return id(value) in self.sub_ids

    def _keep(self, value: Any) -> None:
        if any(value is k for k in self.kept):
            return
        self.kept.append(value)
        if isinstance(value, self.scenario_type):
            for field in self.sub_objects:
                sub = getattr(value, field)
                if isinstance(sub, (list, dict)) or dc.is_dataclass(sub):
                    self.kept.append(sub)
                    self.sub_ids.add(id(sub))

    def _arguments(self, frame: FrameType) -> list[Any]:
        """The values the call received: named parameters, then ``*args``, ``**kwargs``."""
        code = frame.f_code
        local = frame.f_locals
        named = code.co_argcount + code.co_kwonlyargcount
        names = list(code.co_varnames[:named])
        varargs = varkw = None
        if code.co_flags & inspect.CO_VARARGS:
            varargs = code.co_varnames[named]
            named += 1
        if code.co_flags & inspect.CO_VARKEYWORDS:
            varkw = code.co_varnames[named]
        values = [local[name] for name in names if name in local]
        if varargs is not None:
            values.extend(local.get(varargs, ()))
        if varkw is not None:
            values.extend(local.get(varkw, {}).values())
        return values

    def _is_ancestor(self, frame: FrameType, ancestor: FrameType | None) -> bool:
        f = frame.f_back
        while f is not None:
            if f is ancestor:
                return True
            f = f.f_back
        return False

    def trace(self, frame: FrameType, event: str, _arg: Any) -> Any:
        # Called on every Python call of the run: the common case (a code object seen before,
        # outside the package) is one dictionary look-up.
        known = self.in_package.get(frame.f_code)
        if known is False or not (known or self._package_code(frame.f_code)):
            return None
        if self.built:
            raise _DiagramBuilt
        module = frame.f_globals.get("__name__", "")
        function = frame.f_code.co_qualname
        values = self._arguments(frame)
        walked = [v for v in values if self._walked(v)]
        if walked:
            for v in walked:
                if isinstance(v, self.walked_types):
                    self._keep(v)
            depth = 0
            f = frame.f_back
            while f is not None:
                depth += 1
                f = f.f_back
            climb = bool(self.stops) and not self._is_ancestor(frame, self.previous_frame)
            self.stops.append(Stop(module, function, depth, climb))
            self.previous_frame = frame
        if (module, function) == END:
            return self._local_end
        return None

    def _local_end(self, frame: FrameType, event: str, _arg: Any) -> Any:
        if event == "return":
            self.built = True
        return self._local_end


def walk(scenario: str, sub_objects: tuple[str, ...] = (), overrides: str | None = None) -> Walk:
    """The walk of ``twosr simulate SCENARIO`` up to its built diagram (module docstring);
    ``sub_objects`` names the Scenario fields whose values are walked objects too;
    ``overrides``: the command's ``--overrides``."""
    from twosr_drake.cli import main

    tracer = _Tracer(sub_objects)
    extra = [] if overrides is None else ["--overrides", overrides]
    with tempfile.TemporaryDirectory() as out:
        sys.settrace(tracer.trace)
        try:
            status = main(["-q", "simulate", scenario, "--out", out, *extra])
        except _DiagramBuilt:
            status = None
        finally:
            sys.settrace(None)
    if not tracer.built:
        raise RuntimeError(
            f"twosr simulate {scenario} ended (status {status}) before its diagram was built"
        )
    # Depths relative to the shallowest stop.
    top = min(s.depth for s in tracer.stops)
    return Walk([dc.replace(s, depth=s.depth - top) for s in tracer.stops])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="heart_1")
    parser.add_argument("--quiet", action="store_true", help="only the figures, not the walk")
    parser.add_argument(
        "--sub-objects",
        action="store_true",
        help="also follow the scenario's fields SUB_OBJECTS (a wider walk, for information)",
    )
    parser.add_argument("--overrides", default=None, help="twosr simulate's --overrides")
    args = parser.parse_args()
    result = walk(args.scenario, SUB_OBJECTS if args.sub_objects else (), args.overrides)
    if not args.quiet:
        for stop in result.stops:
            print(f"{'^' if stop.climb else ' '} {'  ' * min(stop.depth, 30)}{stop.name}")
        print()
    print("entries per module:")
    for module, count in sorted(result.entries.items(), key=lambda item: (-item[1], item[0])):
        print(f"  {count:3d}  {module}")
    print(
        f"twosr simulate {args.scenario}: {len(result.stops)} stops in {result.modules} modules, "
        f"{result.climbs} climbs back up, {sum(result.entries.values())} module entries, "
        f"{len(result.reentered())} modules entered more than once"
    )


if __name__ == "__main__":
    main()
