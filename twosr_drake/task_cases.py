"""A seeded family of whole-task cases on the open floor: grasp an object, push it along a path.

Issue 9's transport figures are tuned on these cases, never on the shipped scenarios: an
object of one of the spec's three shapes (heart, bean, ellipse; grasp_transport spec) at its
size +-``SIZE_SPREAD``, in a random orientation, a random cubic Bezier transport path of the
experiments' kind (paper 5.3: p1 = p0 + 0.3 t(psi), p2 = end - 0.2 t(psi + beta), the end
0.6-0.8 m away), and the robot starting straight some way behind the grasp's approach
configuration. ``grasp_task_case(seed)`` is the case of one seed; tuning uses TUNING_SEEDS,
reported figures TEST_SEEDS (as twosr_drake.planning.fields does for the planner).

    from twosr_drake.task_cases import TEST_SEEDS, grasp_task_case
    scenario = grasp_task_case(TEST_SEEDS[0])      # a validated Scenario, goal: {grasp: true}
"""

from __future__ import annotations

import math

import numpy as np
import yaml

from twosr_drake.geometry import tangent
from twosr_drake.grasping import GraspError, plan_grasp
from twosr_drake.params import Params

TEST_SEEDS = range(0, 1000)
"""Seeds of the cases figures are reported on."""
TUNING_SEEDS = range(1000, 2000)
"""Seeds of the cases parameters may be tuned on."""

SHAPES = ("heart", "bean", "ellipse")
SIZE_SPREAD = 0.1
"""Relative spread of an object's size about the spec's (uniform, +-10 %)."""
HEART_SCALE_M = 0.0079
"""The heart curve's unit (0.035 m^2, perimeter 0.80 m: the spec's heart)."""
BEAN_SEMI_AXES_M = (0.175, 0.112)
BEAN_BEND_PER_M = 2.5
"""The bean: an ellipse 0.35 x 0.224 m bent by y += 2.5 x^2 (0.061 m^2, perimeter 0.95 m)."""
ELLIPSE_SEMI_AXES_M = (0.1, 0.0635)
"""The ellipse: 0.2 x 0.127 m (0.020 m^2, perimeter 0.52 m)."""
PATH_END_DISTANCE_M = (0.6, 0.8)
PATH_TURN_RAD = 0.7
"""The path turns by beta uniform in +-PATH_TURN_RAD (about 40 degrees) from its start heading."""
START_BACKOFF_M = (0.25, 0.4)
"""The robot starts this far behind the approach configuration (along the push direction)."""
START_LATERAL_M = 0.1
START_HEADING_RAD = 0.4
WORKSPACE_MARGIN_M = 0.4
SPEED_M_S = 0.06
"""Commanded object speed (paper: 6 cm/s)."""
DURATION_S = 600.0
MAX_DRAWS = 100


def heart_outline(scale_m: float, samples: int = 40) -> np.ndarray:
    """x = 16 sin^3 t, y = 13 cos t - 5 cos 2t - 2 cos 3t - cos 4t, times scale_m (n, 2)."""
    t = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
    x = 16 * np.sin(t) ** 3
    y = 13 * np.cos(t) - 5 * np.cos(2 * t) - 2 * np.cos(3 * t) - np.cos(4 * t)
    return scale_m * np.column_stack([x, y])


def ellipse_outline(
    a_m: float, b_m: float, bend_per_m: float = 0.0, samples: int = 48
) -> np.ndarray:
    """An ellipse of semi-axes a, b, bent by y += bend x^2 and shifted so its area centroid
    is the origin (n, 2); bend 0 is the plain ellipse."""
    t = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
    x, y = a_m * np.cos(t), b_m * np.sin(t) + bend_per_m * (a_m * np.cos(t)) ** 2
    # The bend shifts every chord by the same amount, so the area centroid moves by the
    # mean of bend x^2 weighted by chord length: bend a^2 / 4.
    return np.column_stack([x, y - bend_per_m * a_m * a_m / 4])


def object_outline(shape: str, size_factor: float) -> np.ndarray:
    """The outline of one of SHAPES scaled by size_factor about the spec's size."""
    if shape == "heart":
        return heart_outline(HEART_SCALE_M * size_factor)
    if shape == "bean":
        a, b = BEAN_SEMI_AXES_M
        return ellipse_outline(a * size_factor, b * size_factor, BEAN_BEND_PER_M / size_factor)
    if shape == "ellipse":
        a, b = ELLIPSE_SEMI_AXES_M
        return ellipse_outline(a * size_factor, b * size_factor)
    raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")


def transport_control_points(
    start_xy, heading_rad: float, turn_rad: float, end_distance_m: float
) -> np.ndarray:
    """The four Bezier control points of paper 5.3 from the object's position: the end
    end_distance_m away in the mean direction, the path turning by turn_rad (4, 2)."""
    p0 = np.asarray(start_xy, dtype=float)
    end = p0 + end_distance_m * tangent(heading_rad + turn_rad / 2)
    return np.array(
        [p0, p0 + 0.3 * tangent(heading_rad), end - 0.2 * tangent(heading_rad + turn_rad), end]
    )


def _draw(rng: np.random.Generator, shape: str, params: Params) -> dict:
    outline = object_outline(shape, 1.0 + rng.uniform(-SIZE_SPREAD, SIZE_SPREAD))
    pose = [0.0, 0.0, float(rng.uniform(-math.pi, math.pi))]
    heading = float(rng.uniform(-math.pi, math.pi))
    points = transport_control_points(
        pose[:2],
        heading,
        float(rng.uniform(-PATH_TURN_RAD, PATH_TURN_RAD)),
        float(rng.uniform(*PATH_END_DISTANCE_M)),
    )
    plan = plan_grasp(outline, pose, heading, robot=params.robot, grasp=params.grasp)
    d = plan.push_direction
    lateral = np.array([-d[1], d[0]])
    start_xy = (
        plan.approach[:2]
        + rng.uniform(*START_BACKOFF_M) * d
        + rng.uniform(-START_LATERAL_M, START_LATERAL_M) * lateral
    )
    heading_start = plan.approach[2] + rng.uniform(-START_HEADING_RAD, START_HEADING_RAD)
    start = [*start_xy, float(math.remainder(heading_start, 2 * math.pi)), 0.0, 0.0]
    everything = np.vstack([points, outline, start_xy[None]])
    low, high = (
        everything.min(axis=0) - WORKSPACE_MARGIN_M,
        everything.max(axis=0) + WORKSPACE_MARGIN_M,
    )
    return {
        "scenario": {
            "workspace": {
                "x_min": float(low[0]),
                "x_max": float(high[0]),
                "y_min": float(low[1]),
                "y_max": float(high[1]),
            },
            "obstacles": [],
            "manipulandum": {"outline": np.round(outline, 5).tolist(), "pose": pose},
            "initial_configuration": [float(v) for v in start],
            "goal": {"grasp": True},
            "transport": {"control_points": np.round(points, 5).tolist(), "speed_m_s": SPEED_M_S},
            "duration_s": DURATION_S,
        }
    }


def grasp_task_case(seed: int, params_overrides: dict | None = None):
    """The validated Scenario of one seed (name ``case_<seed>_<shape>``), its shape
    SHAPES[seed % 3] (the family holds the three alike).

    Draws again (from the same seeded generator) while the grasp cannot be planned (an outline
    part the bridge cannot wrap, a pose in collision) or the scenario does not validate.
    ``params_overrides`` (a ``params:`` mapping, e.g. ``{"transport": {...}}``) is applied to
    the scenario's parameters, so tuning runs the same case with other settings.
    """
    from twosr_drake.errors import ConfigError
    from twosr_drake.scenario import load_scenario

    rng = np.random.default_rng(seed)
    params = Params()
    shape = SHAPES[seed % len(SHAPES)]
    for _ in range(MAX_DRAWS):
        try:
            case = _draw(rng, shape, params)
        except GraspError:
            continue
        data = {"name": f"case_{seed}_{shape}", "random_seed": int(seed), **case["scenario"]}
        if params_overrides:
            data["params"] = params_overrides
        try:
            return load_scenario(overrides=yaml.safe_dump(data, default_flow_style=None))
        except ConfigError:
            continue
    raise RuntimeError(f"seed {seed}: no valid grasp case in {MAX_DRAWS} draws")
