"""Issue 18's figure: the walk of a scenario from ``twosr simulate`` to the built diagram enters
each module of the package once (benchmarks/pipeline_walk.py states the definitions: a stop
is a package function receiving the Scenario, its ScenarioView or its RunPlan, a module is
entered when a stop is in another module than the previous stop).

With the views walked the figure does not hold yet (benchmarks/README.md, "The walk ..."):
the run path still calls back into ``scenario_view`` (``view_of`` of a view) after
``prepare_run``. The test holds the
walk to the modules measured re-entered (REENTERED) and their entries: a change that
re-enters another module, or enters one more often, fails; one that removes re-entries
shrinks the table."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pipeline_walk():
    spec = importlib.util.spec_from_file_location(
        "pipeline_walk", ROOT / "benchmarks" / "pipeline_walk.py"
    )
    module = importlib.util.module_from_spec(spec)
    # dataclasses look their module up in sys.modules.
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def test_entries_count_a_return_to_a_module_as_a_second_entry(pipeline_walk):
    """The figure's arithmetic on a made-up walk: a -> b -> a enters a twice."""
    Stop, Walk = pipeline_walk.Stop, pipeline_walk.Walk
    walk = Walk(
        [
            Stop("twosr_drake.a", "f", 0, False),
            Stop("twosr_drake.a", "g", 1, False),
            Stop("twosr_drake.b", "h", 2, False),
            Stop("twosr_drake.a", "k", 1, True),
        ]
    )
    assert walk.entries == {"twosr_drake.a": 2, "twosr_drake.b": 1}
    assert walk.reentered() == {"twosr_drake.a": 2}
    assert (walk.modules, walk.climbs) == (2, 1)


REENTERED = {
    "open_floor": {
        "twosr_drake.scenario_view": 2,
    },
    "grasp_bean": {
        "twosr_drake.scenario_view": 3,
    },
}
"""Entries of the modules the walk (views walked) re-enters, measured on main 8899a45 (the
traverse's one home in ``task`` since 9e41ff8: grasp_bean's two traverse stops moved from
``run_plan``, 8 -> 6 entries, to ``task``, 4 -> 6; 64 entries in all either way; open_floor's
``run_plan`` 5 -> 4). The run side enters each of its modules once since the CLI calls the
pipeline once per step (no ``cli`` helper between them), the plan's figures read the view
once and draw plain data, and ``make_simulation_diagram`` reads the RunPlan before it builds
(the station last): ``cli``, ``planning.plotting`` and ``diagrams.simulation`` left the
table, and grasp_bean's ``scenario_view`` went 27 -> 23 (51 entries in all). The prepare
side enters each of its modules once since ``prepare_run`` reads straight through its stages
(the grasp rollout, the task, the planner), each handed the view, which is plain data (no
method), its helpers plain values: ``run_plan``, ``task``, ``diagrams.grasp_rollout``,
``diagrams.station`` (the bend runs on ``MakeSimulatedStation``) and ``planning.pipeline``
left the table, ``scenario_view`` 23 -> 3 (grasp_bean 15 entries in all, open_floor 11): the
view resolved again (``view_of`` of a view) by the plan's figures (``plotting._scene``) and
the collision witness (``simulation.footprint_clearance_system``)."""


# grasp_bean: a grasp task (the grasp's bend rolled out, a VMMP plan to its approach, the
# task's supervisor and transport in the diagram), cheaper to plan than heart_1 (the
# benchmark's scenario), but still about 20 s CPU under the tracer: slow, so the whole suite
# runs it and the quick subset keeps open_floor's walk.
@pytest.mark.parametrize(
    "scenario", [pytest.param("grasp_bean", marks=pytest.mark.slow), "open_floor"]
)
def test_the_walk_from_the_cli_to_the_diagram_reenters_no_more_than_measured(
    pipeline_walk, scenario
):
    walk = pipeline_walk.walk(scenario)
    names = [stop.name for stop in walk.stops]
    # The walk is traced at all: it loads, prepares and builds.
    for expected in (
        "scenario:validate_scenario",
        "run_plan:prepare_run",
        "diagrams.simulation:make_simulation_diagram",
        # the views are walked: the station receives the run's view only
        "diagrams.station:MakeRobotStation",
    ):
        assert expected in names, names
    # Every module not in the table is entered once, the table's no more often than measured.
    reentered = walk.reentered()
    known = REENTERED[scenario]
    assert set(reentered) <= set(known), "\n".join(names)
    assert all(n <= known[m] for m, n in reentered.items()), reentered


def test_the_overrides_are_loaded_with_the_file_so_yaml_io_is_entered_once(pipeline_walk):
    """``twosr simulate --overrides``: the overrides are YAML converted with the file's, once
    (yaml_io.load_typed), so the loader is handed no Scenario and yaml_io is entered once, to
    save scenario.yaml (loading them onto the file's Scenario entered it twice)."""
    walk = pipeline_walk.walk("open_floor", overrides="duration_s: 30")
    names = [stop.name for stop in walk.stops]
    assert "yaml_io:dump_typed" in names and "scenario:validate_scenario" in names, names
    assert walk.entries["twosr_drake.yaml_io"] == 1, "\n".join(names)
    assert set(walk.reentered()) <= set(REENTERED["open_floor"]), walk.reentered()
