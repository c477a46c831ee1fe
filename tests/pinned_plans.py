"""The two pinned plan fixtures: what each holds, how a plan is compared with it, and the
arrays and records that write it (tests/rewrite_pinned.py). tests/test_same_plans.py checks
both from one planning per scenario.

**search_plans.json** (tests/twosr_drake/planning/) pins the planner's results bit for bit: a
restructuring of the planner must not change a plan. It holds what plan_vmmp returned, on
main before the search was restructured (issue 18 item 6), for the shipped scenarios that plan
and a few seeded fields: the waypoints (poses and shapes), the reshapes, the legs (kind,
shape, poses, time), the expected time, the margin and clearances, the search's work and the
guide's key configurations; for a scenario that cannot be planned, the PlanningError's
message. Floats are stored as JSON numbers (Python's shortest repr, which reads back to the
same double), and compared with exact equality. A grasp task's traverse is recorded to the
approach configuration of the grasp's geometry (task.grasp_plan), recorded in the file too;
the closed loop's rollout of the bend leaves it there on every shipped grasp but
grasp_ellipse (BACKED_OFF), whose recorded traverse is therefore planned from the recorded
approach alone (the motion planner pinned without the grasp planner).

**plans_before_one_model.npz** (tests/data/) holds the plans of the shipped scenarios as they
were before the model got one home. It was written from main at 26a9558, before issue 18 item
4 (the arc terms, the footprint and the control points each defined once; the bend into the
grasp shape rolled out with the closed loop's Drake systems), and written again from main at
8838dda, whose ac68e48 changed plans by design (issue 16: the supervisor's 'auto' mode 11
rule, the margin without a curvature term for the start's shape, the plan of last resort kept
at a larger share), and at 62da60e (issue 16's margin and stop changes); 4400a49 (the model's
first step) was between the first two and left every plan of 26a9558 as it was. It holds, per
shipped scenario that plans (no_passage does not; open_floor follows no plan: NOT_PLANNED),
the VMMP plan's ``waypoints``, fitted ``configurations`` and ``waypoint_clearances_m`` (a plan
without a fit, pocket_4's: waypoints only) and, for a grasp task, its grasp plan's
``approach``, ``pregrasp``, ``final_contact``, ``curvatures`` and ``grasp_point``; and the
same of the held-out grasp case 1005 (twosr_drake.task_cases), whose bend at the spec's
approach offset would touch the object, so that its approach backs off.

Same means bit for bit (the refactor moved formulas, it did not change them), with one stated
exception: the bend into the grasp shape is no longer an Euler rollout with instantaneous
stiffness transitions but the closed loop's own systems (diagrams/grasp_rollout.py). On
grasp_ellipse that bend overshoots the grasp shape while the segments solidify (12.7 against
12.25 1/m) and comes 9.6 mm from the object at the spec's approach offset (the Euler rollout:
10.8 mm), under reshape_clearance_m (10 mm), so its approach backs off one step
(approach_backoff_step_m) along the push direction (BACKED_OFF); its traverse is then planned
to that approach, a different plan, checked to end there. And the seeded grasp family
(twosr_drake.task_cases) places the robot's start behind the grasp's approach by geometry
(plan_grasp no longer rolls the bend out): where the bend backs the approach off, as on case
1005 (3 steps), the start is that much nearer the object than it was (START_MOVED), and the
traverse is planned from there, a different plan, checked to start there and end at the
approach. Every other field is as saved. The fields these exceptions read (the saved approach
of BACKED_OFF, the saved traverse of both) keep the plan from before the back-off: rewriting
keeps them while the exception's check holds (``model_arrays``).
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SEARCH_FIXTURE = ROOT / "tests" / "twosr_drake" / "planning" / "search_plans.json"
MODEL_FIXTURE = ROOT / "tests" / "data" / "plans_before_one_model.npz"

HEARTS = ["heart_1", "heart_2", "heart_3", "heart_4"]  # planned once per session (heart_tasks)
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
    "random_20_0": lambda: _fields().box_arena(20, 0),
    "tight_bay_0": lambda: _fields().tight_field(0),
    "tight_hairpin_2": lambda: _fields().tight_field(2),
}
"""Fields the shipped scenarios do not cover: many boxes (OMPL moves), a bay and a hairpin
(reshapes at the passages' proposals). The pockets are real_field cases already."""
SLOW_SHIPPED = ["no_passage"]  # 15 s CPU to fail
SLOW_SEEDED = {
    "tight_channel_1": lambda: _fields().tight_field(1),
    "field_1_0": lambda: _fields().real_field(1, 0.0),
    "open_10_0": lambda: _fields().open_box_arena(10, 0),
}
SEARCH_NAMES = HEARTS + SHIPPED + SLOW_SHIPPED + list(SEEDED) + list(SLOW_SEEDED)
"""Every entry of search_plans.json."""

NOT_PLANNED = {"no_passage": "no plan exists", "open_floor": "no obstacle: the run follows none"}
"""Shipped scenarios plans_before_one_model.npz has no entry for, and why."""
CASES = ["case_1005"]
"""Seeded grasp cases in plans_before_one_model.npz (twosr_drake.task_cases)."""
GRASP_FIELDS = ("approach", "pregrasp", "final_contact", "curvatures", "grasp_point")
PLAN_FIELDS = ("waypoints", "configurations", "waypoint_clearances_m")
BACKED_OFF = {"grasp_ellipse": 1}
"""Approach back-off steps the closed-loop rollout of the bend adds to the saved plan."""
START_MOVED = {"case_1005": 3}
"""Back-off steps of a family case's approach that its start no longer follows."""
REWRITE = ".venv/bin/python -m tests.rewrite_pinned"


def _fields():
    from twosr_drake.planning import fields

    return fields


# --- search_plans.json -------------------------------------------------------------------


def search_scenario(name: str, recorded: dict | None):
    """The planner's input: a shipped scenario (a grasp task's traverse to the recorded
    approach configuration, or with ``recorded`` None to the grasp geometry's) or a seeded
    field."""
    from twosr_drake.scenario import Goal, load_scenario

    if name in SEEDED or name in SLOW_SEEDED:
        return {**SEEDED, **SLOW_SEEDED}[name]()
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    if not scenario.goal.grasp:
        return scenario
    if recorded is None:  # writing the file: the grasp planner gives the approach
        from twosr_drake.scenario_view import view_of
        from twosr_drake.task import grasp_plan, traverse_scenario

        return traverse_scenario(scenario, grasp_plan(view_of(scenario)))
    return dc.replace(scenario, goal=Goal(configuration=list(recorded["approach"])), transport=None)


def search_record(scenario, plan=None) -> dict:
    """What plan_vmmp returns for ``scenario`` (a Scenario or its view; or ``plan``, its
    plan), as JSON values (module notes)."""
    from twosr_drake.planning import PlanningError, plan_vmmp
    from twosr_drake.scenario_view import ScenarioView, view_of

    view = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    out: dict = {"approach": list(view.goal)}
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


def search_text(table: dict) -> str:
    """search_plans.json's text of ``table`` (name -> search_record)."""
    import json

    return json.dumps(table, indent=None, separators=(",", ":")) + "\n"


def recorded_searches() -> dict:
    import json

    return json.loads(SEARCH_FIXTURE.read_text())


def _numbers(value) -> bool:
    """True for a number or a (nested) list of numbers (an empty list included)."""
    if isinstance(value, list):
        return all(_numbers(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def differences(path: str, want, got) -> list[str]:
    """Where two records differ, bit for bit, one line per place."""
    if isinstance(want, dict):
        if not isinstance(got, dict) or set(want) != set(got):
            return [
                f"{path}: keys {sorted(want)} != {sorted(got) if isinstance(got, dict) else got!r}"
            ]
        return [d for k in want for d in differences(f"{path}.{k}", want[k], got[k])]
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
            d for i, (a, b) in enumerate(zip(want, got)) for d in differences(f"{path}[{i}]", a, b)
        ]
    return [] if want == got else [f"{path}: {want!r} != {got!r}"]


def assert_search_recorded(name: str, scenario=None, plan=None) -> None:
    """``plan`` (planned here for ``scenario``, by default the recorded input) is the recorded
    plan of ``name``, bit for bit."""
    import json

    want = recorded_searches()[name]
    scenario = scenario if scenario is not None else search_scenario(name, want)
    got = json.loads(json.dumps(search_record(scenario, plan)))
    found = differences(name, want, got)
    assert not found, (
        "plan changed (if the change is meant to change plans, rerun "
        f"{REWRITE} and say why in the commit):\n" + "\n".join(found[:20])
    )


# --- plans_before_one_model.npz ----------------------------------------------------------


def model_names() -> set[str]:
    """The entries plans_before_one_model.npz holds: every shipped scenario but NOT_PLANNED,
    and CASES."""
    from twosr_drake.scenario import shipped_scenarios

    return (set(shipped_scenarios()) - set(NOT_PLANNED)) | set(CASES)


def saved_models() -> dict[str, dict[str, np.ndarray]]:
    """name -> {field (grasp fields as ``grasp/<field>``): array}."""
    out: dict[str, dict[str, np.ndarray]] = {}
    with np.load(MODEL_FIXTURE) as data:
        for key in data.files:
            name, field = key.split("/", 1)
            out.setdefault(name, {})[field] = data[key]
    return out


def model_scenario(name: str):
    """The validated Scenario of a shipped name or of a grasp case ``case_<seed>``."""
    from twosr_drake.scenario import load_scenario
    from twosr_drake.task_cases import grasp_task_case

    if name.startswith("case_"):
        return grasp_task_case(int(name.split("_")[1]))
    return load_scenario(name)


def _backoff(name: str, steps: dict[str, int], run) -> np.ndarray:
    """The (5,) configuration offset of ``steps[name]`` approach back-off steps."""
    step_m = steps[name] * run.scenario.params.grasp.approach_backoff_step_m
    return np.r_[step_m * run.grasp_plan.push_direction, 0.0, 0.0, 0.0]


def _assert_backed_off(name: str, run, saved_approach: np.ndarray) -> None:
    # approach_at sums the offset before scaling d: a rounding apart.
    np.testing.assert_allclose(
        run.grasp_plan.approach,
        saved_approach + _backoff(name, BACKED_OFF, run),
        rtol=0.0,
        atol=1e-15,
        err_msg=f"{name}: grasp plan's approach",
    )


def _assert_start_moved(name: str, run, saved_start: np.ndarray) -> None:
    # The family places the start from the grasp of its drawn outline, which the case
    # stores rounded to 5 decimals: its push direction is that far from the case's.
    np.testing.assert_allclose(
        run.vmmp_plan.waypoints[0],
        saved_start - _backoff(name, START_MOVED, run),
        rtol=0.0,
        atol=1e-6,
        err_msg=f"{name}: the traverse's start",
    )


def assert_model_saved(name: str, run, saved: dict[str, np.ndarray]) -> None:
    """The RunPlan's grasp plan (a grasp task) and VMMP plan against the saved ones."""
    plan = run.vmmp_plan
    if run.scenario.goal.grasp:
        grasp = run.grasp_plan
        for field in GRASP_FIELDS:
            if field == "approach" and name in BACKED_OFF:
                _assert_backed_off(name, run, saved["grasp/approach"])
                continue
            np.testing.assert_array_equal(
                getattr(grasp, field),
                saved[f"grasp/{field}"],
                err_msg=f"{name}: grasp plan's {field}",
            )
    if name in START_MOVED:
        _assert_start_moved(name, run, saved["waypoints"][0])
    if name in BACKED_OFF or name in START_MOVED:
        np.testing.assert_array_equal(
            plan.waypoints[-1],
            run.grasp_plan.approach,
            err_msg=f"{name}: the traverse ends at the approach",
        )
        return
    for field in PLAN_FIELDS:
        if field in saved:
            np.testing.assert_array_equal(
                getattr(plan, field), saved[field], err_msg=f"{name}: VMMP plan's {field}"
            )


def model_arrays(name: str, run, saved: dict[str, np.ndarray]) -> dict[str, Any]:
    """The fields of ``name`` in plans_before_one_model.npz from its RunPlan ``run``.

    Every field the test compares bit for bit is the run's. The fields read through a stated
    exception (BACKED_OFF's approach, the traverse of BACKED_OFF and START_MOVED) are the plan
    from before the back-off, which the current code no longer makes: they are kept as
    ``saved`` has them. AssertionError when the exception's check fails with them (a change
    that moves the approach or the start otherwise than the exception states: the exception
    is to be stated again, by hand).
    """
    plan = run.vmmp_plan
    out: dict[str, Any] = {}
    if run.scenario.goal.grasp:
        out.update({f"grasp/{f}": getattr(run.grasp_plan, f) for f in GRASP_FIELDS})
    # a plan without a fit was saved with its waypoints only
    fields = PLAN_FIELDS if plan.configurations is not None else ("waypoints",)
    out.update({f: getattr(plan, f) for f in fields})
    if name in BACKED_OFF or name in START_MOVED:
        kept = [f for f in PLAN_FIELDS if f in saved]
        if name in BACKED_OFF:
            kept.append("grasp/approach")
        out.update({f: saved[f] for f in kept})
        assert_model_saved(name, run, out)
    return out
