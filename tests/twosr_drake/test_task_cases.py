"""The seeded family of whole-task cases (twosr_drake.task_cases), checked against the spec's
object figures with shapely and against the paper's path construction."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from twosr_drake.scenario_view import view_of
from twosr_drake.task import grasp_plan
from twosr_drake.task_cases import (
    SHAPES,
    SIZE_SPREAD,
    TEST_SEEDS,
    TUNING_SEEDS,
    grasp_task_case,
    object_outline,
)

# grasp_transport spec: area (m^2) and perimeter (m) of the objects used
SPEC = {"heart": (0.037, 0.75), "bean": (0.060, 0.98), "ellipse": (0.020, 0.52)}


@pytest.mark.parametrize("shape", SHAPES)
def test_objects_have_the_spec_size(shape):
    polygon = Polygon(object_outline(shape, 1.0))
    area, perimeter = SPEC[shape]
    assert polygon.is_valid
    assert polygon.area == pytest.approx(area, rel=0.08)
    assert polygon.length == pytest.approx(perimeter, rel=0.08)
    # the area centroid is near the object frame's origin (the pose is the object's position)
    assert np.hypot(polygon.centroid.x, polygon.centroid.y) < 0.3 * np.sqrt(area)


def test_cases_are_seeded_and_the_seed_sets_apart():
    assert set(TEST_SEEDS).isdisjoint(TUNING_SEEDS)

    def key(scenario):  # (SimulatorConfig has no value equality)
        return (scenario.manipulandum, scenario.transport, scenario.initial_configuration)

    a, b = grasp_task_case(TEST_SEEDS[4]), grasp_task_case(TEST_SEEDS[4])
    assert key(a) == key(b) and key(a) != key(grasp_task_case(TEST_SEEDS[5]))


@pytest.mark.parametrize("seed", list(TEST_SEEDS[:6]) + list(TUNING_SEEDS[:3]))
def test_a_case_is_a_graspable_task_of_the_experiments_kind(seed):
    scenario = grasp_task_case(seed)
    shape = scenario.name.split("_")[-1]
    assert shape == SHAPES[seed % 3] and scenario.goal.grasp and not scenario.obstacles
    area = Polygon(scenario.manipulandum.outline).area
    nominal = Polygon(object_outline(shape, 1.0)).area
    assert (1 - SIZE_SPREAD) ** 2 - 1e-6 <= area / nominal <= (1 + SIZE_SPREAD) ** 2 + 1e-6
    p = np.asarray(scenario.transport.control_points)
    np.testing.assert_allclose(p[0], scenario.manipulandum.pose[:2])
    assert 0.6 - 1e-4 <= np.hypot(*(p[3] - p[0])) <= 0.8 + 1e-4
    assert np.hypot(*(p[1] - p[0])) == pytest.approx(0.3, abs=1e-4)  # paper 5.3
    assert np.hypot(*(p[3] - p[2])) == pytest.approx(0.2, abs=1e-4)
    grasp = grasp_plan(view_of(scenario))  # plannable
    start = np.asarray(scenario.initial_configuration)
    assert 0.2 < np.hypot(*(start[:2] - grasp.approach[:2])) < 0.6
