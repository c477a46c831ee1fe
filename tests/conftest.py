from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEARTS = tuple(f"heart_{i}" for i in range(1, 5))


@pytest.fixture
def repo_root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def heart_tasks():
    """name -> (scenario, VmmpPlan) of the shipped heart scenarios (the whole grasp task), with
    the plan of their traverse (task A, to the grasp's approach configuration), planned once
    per session."""
    from twosr_drake.diagrams.simulation import plan_scenario
    from twosr_drake.scenario import load_scenario

    out = {}
    for name in HEARTS:
        scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        out[name] = (scenario, plan_scenario(scenario))
    return out


@pytest.fixture(scope="session")
def heart_plans(heart_tasks):
    """name -> (scenario, VmmpPlan) of the heart fields as planner cases: the scenario is the
    task's traverse (twosr_drake.task.traverse_scenario: its goal is the grasp's approach
    configuration, the heart a static obstacle), the plan the one of heart_tasks."""
    from twosr_drake.task import traverse_scenario

    return {name: (traverse_scenario(scenario), plan) for name, (scenario, plan) in heart_tasks.items()}
