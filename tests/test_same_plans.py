"""The plans are the pinned ones: the planner's (tests/twosr_drake/planning/search_plans.json)
and the model's (tests/data/plans_before_one_model.npz), both from one planning per scenario.

What each fixture holds, its stated exceptions and the comparisons are in tests/pinned_plans.py;
a change that is meant to change plans rewrites both (and the runs' record) with
``.venv/bin/python -m tests.rewrite_pinned`` and says why in its commit.

A shipped scenario in both is prepared once (run_plan.prepare_run: the grasp plan, the bend's
rollout and the VMMP plan); its RunPlan is compared with the model's fixture, and its traverse
and plan with the planner's (the recorded approach included), except grasp_ellipse's, whose
recorded traverse goes to the approach before the bend's back-off and is planned apart.
"""

from __future__ import annotations

import math

import pytest
from pinned_plans import (
    BACKED_OFF,
    CASES,
    HEARTS,
    REWRITE,
    ROOT,
    SEARCH_NAMES,
    SEEDED,
    SHIPPED,
    SLOW_SEEDED,
    SLOW_SHIPPED,
    assert_model_saved,
    assert_search_recorded,
    differences,
    model_names,
    model_scenario,
    recorded_searches,
    saved_models,
)

SAVED = saved_models()
BOTH = sorted(n for n in SAVED if n in SHIPPED)
"""Shipped scenarios pinned by both fixtures (the hearts apart: prepared once per session)."""


def _check_both(name: str, run) -> None:
    assert_model_saved(name, run, SAVED[name])
    if name in BACKED_OFF:
        assert_search_recorded(name)
    else:
        assert_search_recorded(name, run.traverse_view, run.vmmp_plan)


def test_the_reference_holds_the_shipped_plans():
    assert model_names() == set(SAVED)
    assert all(
        f"grasp/{f}" in SAVED[n]
        for n in SAVED
        if "heart" in n or "grasp" in n
        for f in ("approach", "pregrasp", "final_contact", "curvatures", "grasp_point")
    )


@pytest.mark.parametrize("name", BOTH + CASES)
def test_plans_are_the_pinned_ones(name):
    from twosr_drake.run_plan import prepare_run

    run = prepare_run(model_scenario(name))
    if name in CASES:
        assert_model_saved(name, run, SAVED[name])
    else:
        _check_both(name, run)


@pytest.mark.parametrize("name", HEARTS)
def test_heart_plans_are_the_pinned_ones(heart_tasks, name):
    _check_both(name, heart_tasks[name])


@pytest.mark.parametrize("name", sorted(set(SHIPPED) - set(BOTH)) + list(SEEDED))
def test_plan_is_the_recorded_one(name):
    assert_search_recorded(name)


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW_SHIPPED + list(SLOW_SEEDED))
def test_plan_is_the_recorded_one_more_cases(name):
    assert_search_recorded(name)


def test_every_shipped_planning_scenario_is_recorded():
    """A scenario added to scenarios/ is pinned too (or named here as one that does not plan:
    a replayed schedule needs no plan)."""
    shipped = {p.stem for p in (ROOT / "scenarios").glob("*.yaml")}
    assert shipped == set(HEARTS + SHIPPED + SLOW_SHIPPED), f"record the new scenarios: {REWRITE}"
    assert set(recorded_searches()) == set(SEARCH_NAMES)


def test_differences_sees_one_ulp_and_a_sign():
    """The comparison is exact: one ulp, the sign of a zero, a changed count all show."""
    assert differences("x", [1.0, 2.0], [1.0, math.nextafter(2.0, 3.0)])
    assert differences("x", [0.0], [-0.0])
    assert differences("x", {"n": 3}, {"n": 4})
    assert not differences(
        "x", {"a": [1.5, float("nan")], "b": "s"}, {"a": [1.5, float("nan")], "b": "s"}
    )
