"""Issue 18's figure: the walk of a scenario from ``twosr simulate`` to the built diagram enters
each module of the package once (benchmarks/pipeline_walk.py states the definitions: a stop
is a package function receiving the Scenario, its ScenarioView or its RunPlan, a module is
entered when a stop is in another module than the previous stop).

The figure holds with the views walked (benchmarks/README.md, "The walk ..."): every stage
receives the run's view at its entry and hands its helpers plain values, the CLI calls the
pipeline once per step, and no stage resolves the view again. The test asserts it on
open_floor and on a grasp task: a change that re-enters any module fails."""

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


# grasp_bean: a grasp task (the grasp's bend rolled out, a VMMP plan to its approach, the
# task's supervisor and transport in the diagram), cheaper to plan than heart_1 (the
# benchmark's scenario), but still about 20 s CPU under the tracer: slow, so the whole suite
# runs it and the quick subset keeps open_floor's walk.
@pytest.mark.parametrize(
    "scenario", [pytest.param("grasp_bean", marks=pytest.mark.slow), "open_floor"]
)
def test_the_walk_from_the_cli_to_the_diagram_enters_each_module_once(pipeline_walk, scenario):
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
    # Issue 18's figure: every module entered once (the walk's REENTERED table, measured
    # re-entries held as a ceiling while the restructuring went on, emptied row by row:
    # heart_1 and grasp_bean 64 -> 13 entries, open_floor 22 -> 10).
    assert walk.reentered() == {}, "\n".join(names)


def test_the_overrides_are_loaded_with_the_file_so_yaml_io_is_entered_once(pipeline_walk):
    """``twosr simulate --overrides``: the overrides are YAML converted with the file's, once
    (yaml_io.load_typed), so the loader is handed no Scenario and yaml_io is entered once, to
    save scenario.yaml (loading them onto the file's Scenario entered it twice)."""
    walk = pipeline_walk.walk("open_floor", overrides="duration_s: 30")
    names = [stop.name for stop in walk.stops]
    assert "yaml_io:dump_typed" in names and "scenario:validate_scenario" in names, names
    assert walk.entries["twosr_drake.yaml_io"] == 1, "\n".join(names)
    assert walk.reentered() == {}, "\n".join(names)
