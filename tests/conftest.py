from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEARTS = tuple(f"heart_{i}" for i in range(1, 5))


@pytest.fixture
def repo_root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def heart_tasks():
    """name -> RunPlan of the shipped heart scenarios (the whole grasp task: the grasp plan and
    the VMMP plan of the traverse, task A, to the grasp's approach configuration), prepared
    once per session."""
    from twosr_drake.run_plan import prepare_run
    from twosr_drake.scenario import load_scenario

    return {
        name: prepare_run(load_scenario(ROOT / "scenarios" / f"{name}.yaml")) for name in HEARTS
    }


@pytest.fixture(scope="session")
def heart_plans(heart_tasks):
    """name -> (scenario, VmmpPlan) of the heart fields as planner cases: the scenario is the
    task's traverse (twosr_drake.task.traverse_scenario: its goal is the grasp's approach
    configuration, the heart a static obstacle), the plan the one of heart_tasks."""
    from twosr_drake.task import traverse_scenario

    return {
        name: (traverse_scenario(run.scenario, run.grasp_plan), run.vmmp_plan)
        for name, run in heart_tasks.items()
    }
