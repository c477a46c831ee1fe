"""Issue 18's figure: the walk of a scenario from ``twosr simulate`` to the built diagram enters
each module of the package once (benchmarks/pipeline_walk.py states the definitions: a stop
is a package function receiving the Scenario or its RunPlan, a module is entered when a stop
is in another module than the previous stop)."""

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
    ):
        assert expected in names, names
    assert walk.reentered() == {}, "\n".join(names)
