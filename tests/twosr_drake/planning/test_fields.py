"""The seeded field generator (twosr_drake.planning.fields) against issue 8's description of
the fields the robot really ran in, measured with shapely on the generated scenarios.

Fields of the real kind: an irregular object of 0.02-0.06 m^2 in the middle, 5-6 convex
quadrilaterals of about 0.16 x 0.10 m around it, the straight goal 30-60 mm (wheel-inclusive
footprint) from the nearest obstacle, the straight start 0.6-0.9 m below the object, all in
the experiments' workspace (paper §2 and the authors' public code).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, box

from twosr_drake.geometry import footprint_polygon
from twosr_drake.planning import fields
from twosr_drake.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
SEEDS = list(fields.TEST_SEEDS[:12])


def edge_lengths(polygon: Polygon) -> np.ndarray:
    pts = np.asarray(polygon.exterior.coords)
    return np.linalg.norm(np.diff(pts, axis=0), axis=1)


@pytest.mark.parametrize("seed", SEEDS)
def test_real_fields_look_like_the_experiments(seed):
    scenario = fields.real_field(seed)
    room = box(-0.7, -1.0, 0.4, 0.55)  # paper §2 and the authors' public code
    ws = scenario.workspace
    assert box(ws.x_min, ws.y_min, ws.x_max, ws.y_max).equals(room)
    thing = scenario.manipulandum_polygon()
    assert thing.is_valid and 0.02 <= thing.area <= 0.06
    # irregular, not a disc: its radius about the centroid varies by more than 10 %
    radii = np.linalg.norm(np.asarray(thing.exterior.coords) - thing.centroid.coords[0], axis=1)
    assert radii.max() > 1.1 * radii.min()
    quads = scenario.obstacle_polygons()
    assert 5 <= len(quads) <= 6
    for q in quads:
        assert len(q.exterior.coords) == 5 and q.convex_hull.area == pytest.approx(q.area, rel=1e-9)
        sides = np.sort(edge_lengths(q))
        assert 0.07 <= sides[0] and sides[-1] <= 0.19 and sides[2] >= 0.13  # ~0.16 x 0.10
        assert room.contains(q) and not q.intersects(thing)
    assert not any(a.intersects(b) for i, a in enumerate(quads) for b in quads[i + 1 :])
    everything = shapely.union_all(quads + [thing])
    goal, start = (
        np.asarray(scenario.goal.configuration),
        np.asarray(scenario.initial_configuration),
    )
    assert np.all(goal[3:] == 0) and np.all(start[3:] == 0)
    goal_fp = footprint_polygon(goal, scenario.params.robot)
    assert 0.030 <= goal_fp.distance(everything) <= 0.060
    assert 0.030 <= goal_fp.distance(thing) <= 0.060  # beside the object itself
    assert room.contains(goal_fp)
    below = thing.centroid.y - start[1]
    assert 0.6 <= below <= 0.9
    start_fp = footprint_polygon(start, scenario.params.robot)
    assert room.contains(start_fp) and not start_fp.intersects(everything)


def test_real_fields_are_seeded_and_differ_between_seeds():
    a, b = fields.real_field(3), fields.real_field(3)
    assert fields.scenario_yaml(a) == fields.scenario_yaml(b)
    c = fields.real_field(4)
    assert fields.scenario_yaml(a) != fields.scenario_yaml(c)
    # the start heading is a parameter and changes nothing else
    turned = fields.real_field(3, start_heading_rad=0.0)
    assert turned.initial_configuration[2] == 0.0
    assert turned.initial_configuration[:2] == a.initial_configuration[:2]
    assert turned.obstacles == a.obstacles and turned.goal == a.goal
    # the objects differ: their areas spread over the range
    areas = [fields.real_field(s).manipulandum_polygon().area for s in SEEDS]
    assert len(set(np.round(areas, 6))) == len(SEEDS) and max(areas) - min(areas) > 0.015


def test_tuning_and_test_seeds_do_not_overlap():
    assert not set(fields.TUNING_SEEDS) & set(fields.TEST_SEEDS)
    assert len(fields.TUNING_SEEDS) >= 100 and len(fields.TEST_SEEDS) >= 100


def test_a_written_field_loads_back_as_the_same_scenario(tmp_path):
    scenario = fields.real_field(5, name="pocket_x")
    path = fields.write_scenario_yaml(
        scenario, tmp_path / "pocket_x.yaml", comment="seed 5\nline 2"
    )
    text = path.read_text()
    assert text.startswith("# seed 5\n# line 2\nname: pocket_x\n")
    loaded = load_scenario(path)
    assert loaded.name == "pocket_x" and loaded.random_seed == 5
    assert loaded.obstacles == scenario.obstacles
    assert loaded.manipulandum == scenario.manipulandum
    assert loaded.initial_configuration == scenario.initial_configuration
    assert loaded.goal == scenario.goal and loaded.duration_s == scenario.duration_s


@pytest.mark.parametrize("name", sorted(fields.POCKET_CASES))
def test_shipped_pocket_scenarios_are_generated_test_fields_with_the_goal_in_a_pocket(name):
    seed, heading = fields.POCKET_CASES[name]
    assert seed in fields.TEST_SEEDS
    path = SCENARIOS / f"{name}.yaml"
    text = path.read_text()
    assert f"seed {seed}" in text.splitlines()[1]
    body = "\n".join(line for line in text.splitlines() if not line.startswith("#")) + "\n"
    assert fields.scenario_yaml(fields.real_field(seed, heading, name=name)) == body
    scenario = load_scenario(path)
    # Pocket: the straight goal robot backed out along its own axis, either way, by one
    # robot length (0.302 m tip to tip) runs into an obstacle or a wall.
    goal = np.asarray(scenario.goal.configuration)
    union = shapely.union_all(scenario.obstacle_polygons() + [scenario.manipulandum_polygon()])
    room = scenario.workspace.polygon()
    axis = np.array([math.cos(goal[2]), math.sin(goal[2]), 0.0, 0.0, 0.0])
    for sign in (1.0, -1.0):
        leg = [
            footprint_polygon(goal + sign * s * np.r_[axis[:2], 0, 0, 0])
            for s in np.linspace(0.0, 0.302, 31)[1:]
        ]
        assert any(fp.intersects(union) or not room.contains(fp) for fp in leg), (name, sign)


@pytest.mark.parametrize("count, seed", [(20, 0), (60, 1)])
def test_box_arenas_keep_their_size_coverage_and_start_goal_clearance(count, seed):
    scenario = fields.box_arena(count, seed)
    assert scenario.name == f"random_{count}_{seed}"
    boxes = scenario.obstacle_polygons()
    assert len(boxes) == count
    ws = scenario.workspace
    floor = (ws.x_max - ws.x_min) * (ws.y_max - ws.y_min)
    assert sum(b.area for b in boxes) / floor == pytest.approx(0.10, rel=1e-9)
    for b in boxes:
        assert sorted(np.round(edge_lengths(b), 9))[::2] == [0.1, 0.16]
    for q in (scenario.initial_configuration, scenario.goal.configuration):
        fp = footprint_polygon(np.asarray(q))
        assert min(fp.distance(b) for b in boxes) >= 0.15 - 1e-9
    assert min(a.distance(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :]) >= 0.01 - 1e-9
    assert math.isclose(scenario.goal.configuration[2], math.pi / 2)


def test_open_box_arenas_run_corner_to_corner():
    scenario = fields.open_box_arena(10, 0)
    ws = scenario.workspace
    assert ws.x_min == 0 and ws.y_min == 0 and ws.x_max == ws.y_max
    assert scenario.initial_configuration[:3] == [0.3, 0.3, math.pi / 4]
    assert scenario.goal.configuration[:2] == [ws.x_max - 0.3, ws.y_max - 0.3]
    assert sum(b.area for b in scenario.obstacle_polygons()) / ws.x_max**2 < 0.08


def test_a_box_arena_too_small_for_its_boxes_says_so_instead_of_drawing_for_ever():
    # 10 boxes at 30 % coverage make a 0.73 m arena, 47 % of it the start's and goal's
    # keep-out (footprints + 0.15 m): it drew for ever before.
    with pytest.raises(ValueError, match="box_arena: 10 boxes at coverage 0.3 make a 0.73 m"):
        fields.box_arena(10, 0, coverage=0.3)
    with pytest.raises(ValueError, match="count must be at least 1"):
        fields.box_arena(0, 0)
    with pytest.raises(ValueError, match=r"coverage must be in \(0, 1\)"):
        fields.box_arena(20, 0, coverage=1.5)
