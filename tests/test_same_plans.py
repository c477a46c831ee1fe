"""The plans of the shipped scenarios are the ones they were before the model got one home.

tests/data/plans_before_one_model.npz was written from main at 26a9558, before issue 18
item 4 (the arc terms, the footprint and the control points each defined once; the bend into
the grasp shape rolled out with the closed loop's Drake systems), and written again from main
at 8838dda, whose ac68e48 changed plans by design (issue 16: the supervisor's 'auto' mode 11
rule, the margin without a curvature term for the start's shape, the plan of last resort
kept at a larger share); 4400a49 (the model's first step) was between the two and left
every plan of 26a9558 as it was. It holds, per shipped
scenario that plans (no_passage does not), the VMMP plan's ``waypoints``, fitted
``configurations`` and ``waypoint_clearances_m`` (pocket_4's plan has no fit: waypoints
only) and, for a grasp task, its grasp plan's ``approach``, ``pregrasp``, ``final_contact``,
``curvatures`` and ``grasp_point``; and the same of the held-out grasp case 1005
(twosr_drake.task_cases), whose bend at the spec's approach offset would touch the object,
so that its approach backs off.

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
approach. Every other field is as saved.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REFERENCE = Path(__file__).resolve().parent / "data" / "plans_before_one_model.npz"
GRASP_FIELDS = ("approach", "pregrasp", "final_contact", "curvatures", "grasp_point")
BACKED_OFF = {"grasp_ellipse": 1}
"""Approach back-off steps the closed-loop rollout of the bend adds to the saved plan."""
START_MOVED = {"case_1005": 3}
"""Back-off steps of a family case's approach that its start no longer follows."""
PLAN_FIELDS = ("waypoints", "configurations", "waypoint_clearances_m")


def _reference() -> dict[str, dict[str, np.ndarray]]:
    """name -> {field (grasp fields as ``grasp/<field>``): array}."""
    out: dict[str, dict[str, np.ndarray]] = {}
    with np.load(REFERENCE) as data:
        for key in data.files:
            name, field = key.split("/", 1)
            out.setdefault(name, {})[field] = data[key]
    return out


SAVED = _reference()


def _scenario(name: str):
    from twosr_drake.scenario import load_scenario
    from twosr_drake.task_cases import grasp_task_case

    if name.startswith("case_"):
        return grasp_task_case(int(name.split("_")[1]))
    return load_scenario(name)


def _compare(name: str, run) -> None:
    """The RunPlan's grasp plan (a grasp task) and VMMP plan against the saved ones."""
    saved = SAVED[name]
    plan = run.vmmp_plan
    steps = BACKED_OFF.get(name, 0)
    if run.scenario.goal.grasp:
        grasp = run.grasp_plan
        for field in GRASP_FIELDS:
            if field == "approach" and steps:
                backoff_m = steps * run.scenario.params.grasp.approach_backoff_step_m
                moved = (
                    saved["grasp/approach"] + np.r_[backoff_m * grasp.push_direction, 0.0, 0.0, 0.0]
                )
                # approach_at sums the offset before scaling d: a rounding apart.
                np.testing.assert_allclose(
                    grasp.approach,
                    moved,
                    rtol=0.0,
                    atol=1e-15,
                    err_msg=f"{name}: grasp plan's approach",
                )
                continue
            np.testing.assert_array_equal(
                getattr(grasp, field),
                saved[f"grasp/{field}"],
                err_msg=f"{name}: grasp plan's {field}",
            )
    if name in START_MOVED:
        backoff_m = START_MOVED[name] * run.scenario.params.grasp.approach_backoff_step_m
        moved = (
            saved["waypoints"][0] - np.r_[backoff_m * run.grasp_plan.push_direction, 0.0, 0.0, 0.0]
        )
        # The family places the start from the grasp of its drawn outline, which the case
        # stores rounded to 5 decimals: its push direction is that far from the case's.
        np.testing.assert_allclose(
            plan.waypoints[0], moved, rtol=0.0, atol=1e-6, err_msg=f"{name}: the traverse's start"
        )
    if steps or name in START_MOVED:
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


def test_the_reference_holds_the_shipped_plans():
    from twosr_drake.scenario import shipped_scenarios

    planned = set(shipped_scenarios()) - {"no_passage", "open_floor"}
    assert planned | {"case_1005"} == set(SAVED)
    assert all(
        f"grasp/{f}" in SAVED[n]
        for n in SAVED
        if "heart" in n or "grasp" in n
        for f in GRASP_FIELDS
    )


@pytest.mark.parametrize("name", sorted(n for n in SAVED if not n.startswith("heart_")))
def test_plans_are_the_saved_ones(name):
    from twosr_drake.run_plan import prepare_run

    _compare(name, prepare_run(_scenario(name)))


def test_heart_plans_are_the_saved_ones(heart_tasks):
    for name, run in heart_tasks.items():
        _compare(name, run)
