"""The planner's results pinned bit for bit: a restructuring of the planner must not change a plan.

search_plans.json (beside this file) holds what plan_vmmp returned, on main before the search
was restructured (issue 18 item 6), for the shipped scenarios that plan and a few seeded
fields: the waypoints (poses and shapes), the reshapes, the legs (kind, shape, poses, time),
the expected time, the margin and clearances, the search's work and the guide's key
configurations; for a scenario that cannot be planned, the PlanningError's message. Floats
are stored as JSON numbers (Python's shortest repr, which reads back to the same double), and
compared here with exact equality.

A grasp task's traverse is planned to the grasp's approach configuration, recorded in the
file, so that this test pins the motion planner alone (the grasp planner is not run here);
the heart fields' plans are the session's (conftest.heart_plans, which the grasp planner's
approach leads to: it must be the recorded one too).

A change that is meant to change plans rewrites the file with
``python tests/twosr_drake/planning/test_search_plans.py`` and says why in its commit.
"""

from __future__ import annotations

import dataclasses as dc
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from twosr_drake.planning import PlanningError, fields, plan_vmmp
from twosr_drake.scenario import Goal, load_scenario

ROOT = Path(__file__).resolve().parents[3]
FIXTURE = Path(__file__).with_name("search_plans.json")
HEARTS = ["heart_1", "heart_2", "heart_3", "heart_4"]  # planned once per session (heart_plans)
SHIPPED = [
    "open_floor",
    "pocket_1",
    "pocket_2",
    "pocket_3",
    "pocket_4",
    "grasp_bean",
    "grasp_ellipse",
    "grasp_heart",
]
SEEDED = {
    "random_20_0": lambda: fields.box_arena(20, 0),
    "tight_bay_0": lambda: fields.tight_field(0),
    "tight_hairpin_2": lambda: fields.tight_field(2),
}
"""Fields the shipped scenarios do not cover: many boxes (OMPL moves), a bay and a hairpin
(reshapes at the passages' proposals). The pockets are real_field cases already."""
SLOW_SHIPPED = ["no_passage"]  # 15 s CPU to fail
SLOW_SEEDED = {
    "tight_channel_1": lambda: fields.tight_field(1),
    "field_1_0": lambda: fields.real_field(1, 0.0),
    "open_10_0": lambda: fields.open_box_arena(10, 0),
}
REGENERATE = "python tests/twosr_drake/planning/test_search_plans.py"


def scenario_of(name: str, recorded: dict | None):
    """The planner's input: a shipped scenario (a grasp task's traverse to the recorded
    approach configuration) or a seeded field."""
    if name in SEEDED or name in SLOW_SEEDED:
        return {**SEEDED, **SLOW_SEEDED}[name]()
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    if not scenario.goal.grasp:
        return scenario
    if recorded is None:  # writing the file: the grasp planner gives the approach
        from twosr_drake.task import grasp_plan, traverse_scenario

        return traverse_scenario(scenario, grasp_plan(scenario))
    return dc.replace(scenario, goal=Goal(configuration=list(recorded["approach"])), transport=None)


def record(scenario, plan=None) -> dict:
    """What plan_vmmp returns for ``scenario`` (or ``plan``, its plan), as JSON values (module
    notes)."""
    out: dict = {"approach": list(scenario.goal.configuration)}
    if plan is None:
        try:
            plan = plan_vmmp(scenario)
        except PlanningError as error:
            return {**out, "error": str(error)}
    e = plan.execution
    return {
        **out,
        "waypoints": e.waypoints.tolist(),
        "reshape_waypoints": [int(w) for w in e.reshape_waypoints],
        "legs": [
            {
                "kind": str(getattr(leg.kind, "value", leg.kind)),
                "shape": [float(k) for k in leg.shape],
                "poses": np.asarray(leg.poses).tolist(),
                "duration_s": leg.duration_s,
            }
            for leg in e.legs
        ],
        "expected_duration_s": e.expected_duration_s,
        "margin_m": e.margin_m,
        "min_clearance_m": e.min_clearance_m,
        "waypoint_clearances_m": e.waypoint_clearances_m.tolist(),
        "envelope_fraction": e.envelope_fraction,
        "rigid_queries": e.rigid_queries,
        "ompl_iterations": e.ompl_iterations,
        "key_configurations": np.asarray(plan.key_configurations).tolist(),
        "key_indices": [int(i) for i in plan.key_indices],
        "guide_errors": [str(g) for g in plan.guide_errors],
        "passages": None if plan.passages is None else plan.passages.configurations.tolist(),
    }


def _numbers(value) -> bool:
    """True for a number or a (nested) list of numbers (an empty list included)."""
    if isinstance(value, list):
        return all(_numbers(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _differences(path: str, want, got) -> list[str]:
    """Where two records differ, bit for bit, one line per place."""
    if isinstance(want, dict):
        if not isinstance(got, dict) or set(want) != set(got):
            return [
                f"{path}: keys {sorted(want)} != {sorted(got) if isinstance(got, dict) else got!r}"
            ]
        return [d for k in want for d in _differences(f"{path}.{k}", want[k], got[k])]
    if _numbers(want) and _numbers(got):
        a, b = (
            np.atleast_1d(np.asarray(want, dtype=float)),
            np.atleast_1d(np.asarray(got, dtype=float)),
        )
        if a.shape != b.shape:
            return [f"{path}: shape {a.shape} != {b.shape}"]
        where = np.argwhere(a.view(np.uint64) != b.view(np.uint64))
        if len(where):
            first = tuple(int(i) for i in where[0])
            return [
                f"{path}{list(first)}: {a[first]!r} != {b[first]!r} ({len(where)} entries differ)"
            ]
        return []
    if isinstance(want, list) and isinstance(got, list) and len(want) == len(got):
        return [
            d for i, (a, b) in enumerate(zip(want, got)) for d in _differences(f"{path}[{i}]", a, b)
        ]
    return [] if want == got else [f"{path}: {want!r} != {got!r}"]


def _recorded() -> dict:
    return json.loads(FIXTURE.read_text())


def _check(name: str, scenario=None, plan=None) -> None:
    want = _recorded()[name]
    scenario = scenario if scenario is not None else scenario_of(name, want)
    got = json.loads(json.dumps(record(scenario, plan)))
    differences = _differences(name, want, got)
    assert not differences, (
        "plan changed (if the change is meant to change plans, rerun "
        f"{REGENERATE} and say why in the commit):\n" + "\n".join(differences[:20])
    )


@pytest.mark.parametrize("name", SHIPPED + list(SEEDED))
def test_plan_is_the_recorded_one(name):
    _check(name)


@pytest.mark.parametrize("name", HEARTS)
def test_heart_plan_is_the_recorded_one(heart_plans, name):
    _check(name, *heart_plans[name])


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW_SHIPPED + list(SLOW_SEEDED))
def test_plan_is_the_recorded_one_more_cases(name):
    _check(name)


def test_every_shipped_planning_scenario_is_recorded():
    """A scenario added to scenarios/ is pinned too (or named here as one that does not plan:
    a replayed schedule needs no plan)."""
    shipped = {p.stem for p in (ROOT / "scenarios").glob("*.yaml")}
    assert shipped == set(HEARTS + SHIPPED + SLOW_SHIPPED), (
        f"record the new scenarios: {REGENERATE} NAME"
    )
    assert set(_recorded()) == set(HEARTS + SHIPPED + SLOW_SHIPPED) | set(SEEDED) | set(SLOW_SEEDED)


def test_differences_sees_one_ulp_and_a_sign():
    """The comparison is exact: one ulp, the sign of a zero, a changed count all show."""
    assert _differences("x", [1.0, 2.0], [1.0, math.nextafter(2.0, 3.0)])
    assert _differences("x", [0.0], [-0.0])
    assert _differences("x", {"n": 3}, {"n": 4})
    assert not _differences(
        "x", {"a": [1.5, float("nan")], "b": "s"}, {"a": [1.5, float("nan")], "b": "s"}
    )


if __name__ == "__main__":
    names = sys.argv[1:] or HEARTS + SHIPPED + SLOW_SHIPPED + list(SEEDED) + list(SLOW_SEEDED)
    table = json.loads(FIXTURE.read_text()) if FIXTURE.exists() else {}
    for case in names:
        table[case] = record(scenario_of(case, None))
        print(
            case,
            "error" if "error" in table[case] else f"{len(table[case]['waypoints'])} waypoints",
            flush=True,
        )
    FIXTURE.write_text(json.dumps(table, indent=None, separators=(",", ":")) + "\n")
