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

Same means bit for bit: the refactor moved formulas, it did not change them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REFERENCE = Path(__file__).resolve().parent / "data" / "plans_before_one_model.npz"
GRASP_FIELDS = ("approach", "pregrasp", "final_contact", "curvatures", "grasp_point")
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
    if run.scenario.goal.grasp:
        grasp = run.grasp_plan
        for field in GRASP_FIELDS:
            np.testing.assert_array_equal(getattr(grasp, field), saved[f"grasp/{field}"],
                                          err_msg=f"{name}: grasp plan's {field}")
    for field in PLAN_FIELDS:
        if field in saved:
            np.testing.assert_array_equal(getattr(plan, field), saved[field],
                                          err_msg=f"{name}: VMMP plan's {field}")


def test_the_reference_holds_the_shipped_plans():
    from twosr_drake.scenario import shipped_scenarios

    planned = set(shipped_scenarios()) - {"no_passage", "open_floor"}
    assert planned | {"case_1005"} == set(SAVED)
    assert all(f"grasp/{f}" in SAVED[n] for n in SAVED if "heart" in n or "grasp" in n
               for f in GRASP_FIELDS)


@pytest.mark.parametrize("name", sorted(n for n in SAVED if not n.startswith("heart_")))
def test_plans_are_the_saved_ones(name):
    from twosr_drake.run_plan import prepare_run

    _compare(name, prepare_run(_scenario(name)))


def test_heart_plans_are_the_saved_ones(heart_tasks):
    for name, run in heart_tasks.items():
        _compare(name, run)
