"""Rewrite the pinned fixtures from the current code: the one script for all three.

    nice -n 10 .venv/bin/python -m tests.rewrite_pinned              # all three (about 2 min CPU)
    nice -n 10 .venv/bin/python -m tests.rewrite_pinned search model  # the plans only
    nice -n 10 .venv/bin/python tests/rewrite_pinned.py runs          # the same, as a file

- ``search``: tests/twosr_drake/planning/search_plans.json, what plan_vmmp returns
  (tests/pinned_plans.py);
- ``model``: tests/data/plans_before_one_model.npz, the grasp and VMMP plans of each shipped
  scenario's RunPlan, the stated exceptions' fields kept (pinned_plans.model_arrays);
- ``runs``: tests/same_runs.npz, the closed-loop run of every shipped scenario that plans
  (diagrams.simulation.simulate of its RunPlan; tests/same_runs.py).

Each scenario is prepared once (run_plan.prepare_run) for all three, as tests/test_same_plans.py
checks the two plan fixtures from one planning. Run it from the repository root when a change
is meant to change plans or runs, read ``git diff --stat`` and say in the commit why they
changed. A fixture whose contents come out the same is not written (an .npz written again
differs in its zip entries' timestamps), so on unchanged code ``git status`` stays clean: that
is the check of this script.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

if __package__ in (None, ""):
    # Run as a file, this folder comes first on sys.path, and its twosr_drake/ (the tests'
    # mirror of the package, a namespace folder) would shadow the package: the repository
    # root takes its place, as under ``python -m tests.rewrite_pinned``.
    sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np  # noqa: E402

from tests import pinned_plans, same_runs  # noqa: E402
from twosr_drake.run_plan import prepare_run  # noqa: E402  (twosr_drake.control under it)

FIXTURES = ("search", "model", "runs")


def _same_arrays(old: dict, new: dict) -> bool:
    """Whether two {key: array} tables hold the same keys and the same arrays, bit for bit
    (dtype and shape too)."""

    def same(a: np.ndarray, b: np.ndarray) -> bool:
        # bytes: a NaN equals itself, -0.0 differs from 0.0
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()

    return set(old) == set(new) and all(same(np.asarray(old[k]), np.asarray(new[k])) for k in old)


def _write_arrays(path: Path, new: dict) -> None:
    """Write ``new`` to the .npz ``path`` unless it holds the same already; say which
    entries (the part of a key before its first '/') changed."""
    with np.load(path) as data:
        old = {k: data[k] for k in data.files}
    if _same_arrays(old, new):
        print(f"unchanged: {path}")
        return
    changed = {k for k in set(old) ^ set(new)}
    changed |= {k for k in set(old) & set(new) if not _same_arrays({k: old[k]}, {k: new[k]})}
    np.savez_compressed(path, **{k: new[k] for k in sorted(new)})
    print(f"wrote: {path} (changed: {', '.join(sorted({k.split('/')[0] for k in changed}))})")


class Prepared:
    """The RunPlan of each shipped scenario and grasp case, prepared once; None for one that
    does not plan (its PlanningError printed)."""

    def __init__(self) -> None:
        self._runs: dict = {}

    def __call__(self, name: str):
        from twosr_drake.planning import PlanningError

        if name not in self._runs:
            try:
                self._runs[name] = prepare_run(pinned_plans.model_scenario(name))
            except PlanningError as error:
                print(f"{name}: not planned ({str(error).splitlines()[0]})")
                self._runs[name] = None
        return self._runs[name]


def rewrite_search(prepared: Prepared) -> None:
    """search_plans.json: the scenarios test_same_plans checks from their RunPlan recorded
    from it (the same input and plan), every other entry planned here."""
    from_run = set(pinned_plans.HEARTS) | (
        set(pinned_plans.saved_models()) & set(pinned_plans.SHIPPED)
    )
    from_run -= set(pinned_plans.BACKED_OFF)
    path = pinned_plans.SEARCH_FIXTURE
    old = json.loads(path.read_text())
    table = dict(old)  # the file's order, a new entry last
    for name in pinned_plans.SEARCH_NAMES:
        if name in from_run:
            run = prepared(name)
            table[name] = pinned_plans.search_record(run.traverse_view, run.vmmp_plan)
        else:
            table[name] = pinned_plans.search_record(pinned_plans.search_scenario(name, None))
        record = table[name]
        print(name, "error" if "error" in record else f"{len(record['waypoints'])} waypoints")
    text = pinned_plans.search_text(table)
    if path.read_text() == text:
        print(f"unchanged: {path}")
        return
    changed = [
        n
        for n in table
        if pinned_plans.differences(n, old.get(n), json.loads(json.dumps(table[n])))
    ]
    path.write_text(text)
    print(f"wrote: {path} (changed: {', '.join(changed)})")


def rewrite_model(prepared: Prepared) -> None:
    """plans_before_one_model.npz from each entry's RunPlan (pinned_plans.model_arrays)."""
    saved = pinned_plans.saved_models()
    arrays = {}
    for name in sorted(pinned_plans.model_names()):
        fields = pinned_plans.model_arrays(name, prepared(name), saved.get(name, {}))
        arrays.update({f"{name}/{field}": value for field, value in fields.items()})
    _write_arrays(pinned_plans.MODEL_FIXTURE, arrays)


def rewrite_runs(prepared: Prepared) -> None:
    """same_runs.npz: the run of every shipped scenario that plans, simulated from its RunPlan."""
    from twosr_drake.diagrams.simulation import simulate
    from twosr_drake.params import Params
    from twosr_drake.scenario import shipped_scenarios

    period_s = Params().control.control_period_s
    arrays = {}
    for name in shipped_scenarios():
        run = prepared(name)
        if run is None:
            continue
        log = simulate(run)
        print(f"{name}: {log.termination} at {log.time[-1]:.1f} s")
        arrays.update(same_runs.record_run(name, log, period_s))
    _write_arrays(same_runs.RECORD, arrays)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # choices= would refuse the empty default (argparse checks [] against them)
    parser.add_argument("fixtures", nargs="*", help=f"of {', '.join(FIXTURES)} (default all)")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.fixtures) - set(FIXTURES))
    if unknown:
        parser.error(f"unknown fixture {', '.join(unknown)}; choose of {', '.join(FIXTURES)}")
    prepared = Prepared()
    writers = {"search": rewrite_search, "model": rewrite_model, "runs": rewrite_runs}
    for fixture in args.fixtures or FIXTURES:
        writers[fixture](prepared)


if __name__ == "__main__":
    main()
