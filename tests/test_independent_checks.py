"""The independent checks themselves catch what they are meant to catch (tests/independent_checks.py)."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from independent_checks import assert_log_clear, assert_waypoints_clear, clearances

from twosr_drake.scenario import Goal, Obstacle, Scenario, Workspace


def scene(box_x_min: float) -> Scenario:
    # A straight robot at the origin heading +x: its head w1 wheel (y from -0.031 to -0.011)
    # reaches x = -0.1635, the LU square only -0.151 (paper §3.1, 12 mm thick
    # wheels); the box ends at box_x_min in front of that wheel.
    return Scenario(
        name="probe",
        workspace=Workspace(-1.0, 1.0, -1.0, 1.0),
        obstacles=[
            Obstacle(
                vertices=[
                    [box_x_min - 0.2, -0.03],
                    [box_x_min, -0.03],
                    [box_x_min, -0.015],
                    [box_x_min - 0.2, -0.015],
                ]
            )
        ],
        initial_configuration=[0.3, 0.0, 0.0, 0.0, 0.0],
        goal=Goal(configuration=[0.0, 0.0, 0.0, 0.0, 0.0]),
    )


def test_a_wheel_alone_touching_an_obstacle_counts_as_contact():
    q = np.zeros(5)
    assert clearances(q, scene(-0.158))[0] == 0.0  # between the LU edge and the wheel's
    assert clearances(q, scene(-0.170))[0] == pytest.approx(0.0065, abs=1e-9)


def test_a_log_that_drives_into_an_obstacle_fails_only_while_the_wheels_turn():
    scenario = scene(-0.158)
    xs = np.linspace(0.3, 0.0, 31)
    configuration = np.column_stack([xs, np.zeros((31, 4))])
    wheels = np.ones((31, 4))
    log = types.SimpleNamespace(
        time=np.arange(31) * 0.1, configuration=configuration, wheel_velocities=wheels
    )
    with pytest.raises(AssertionError, match="touches"):
        assert_log_clear(log, scenario)
    wheels[xs < 0.01] = 0.0  # parked (wheels still) where it touches: not a moving sample
    assert 0.0 < assert_log_clear(log, scenario) < 0.01


def test_waypoints_that_cut_through_an_obstacle_between_them_fail():
    scenario = scene(0.5)
    scenario.obstacles = [Obstacle(vertices=[[0.14, -0.5], [0.16, -0.5], [0.16, 0.5], [0.14, 0.5]])]
    scenario.initial_configuration = [-0.4, 0.0, 0.0, 0.0, 0.0]
    scenario.goal = Goal(configuration=[0.7, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(AssertionError, match="touch"):
        assert_waypoints_clear(
            np.array([scenario.initial_configuration, scenario.goal.configuration]), scenario
        )
    assert math.isfinite(clearances(np.array(scenario.initial_configuration), scenario)[0])
