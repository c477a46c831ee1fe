from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEARTS = tuple(f"heart_{i}" for i in range(1, 5))


@pytest.fixture
def repo_root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def heart_plans():
    """name -> (scenario, VmmpPlan) of the shipped heart scenarios, planned once per session."""
    from twosr_drake.planning import plan_vmmp
    from twosr_drake.scenario import load_scenario

    out = {}
    for name in HEARTS:
        scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        out[name] = (scenario, plan_vmmp(scenario))
    return out
