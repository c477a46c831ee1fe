import pytest

from twosr_drake.scenario import Goal, Manipulandum, Obstacle, Scenario


@pytest.fixture
def drawn_scenario() -> Scenario:
    """A scenario for the drawings of a run (the animation, run.mcap): a non-convex (L-shaped)
    obstacle, a triangular object to push and a bent goal, the default parameters."""
    return Scenario(
        obstacles=[
            Obstacle(
                vertices=[
                    [0.2, 0.2],
                    [0.35, 0.2],
                    [0.35, 0.3],
                    [0.25, 0.3],
                    [0.25, 0.4],
                    [0.2, 0.4],
                ]
            )
        ],
        manipulandum=Manipulandum(
            outline=[[0, 0], [0.05, 0], [0.025, 0.04]], pose=[-0.3, 0.3, 0.2]
        ),
        goal=Goal(configuration=[0.1, 0.1, 0.2, 5.0, -5.0]),
    )
