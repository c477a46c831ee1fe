"""Typed parameters of the 2SR robot, with the defaults of the paper and of the authors' public code.

Every number a system or function uses lives here. The dataclasses load from YAML through
``twosr_drake.yaml_io.load_typed`` (unknown keys are rejected, keys of earlier versions are
named with what replaced them), so a lab can keep its own robot file and override any field:

    params = load_params("my_robot.yaml")                 # a file
    params = load_params(data="robot: {lu_side_m: 0.047}")  # an inline override

Each field is declared once, with ``twosr_drake.bounds.param``: its default, unit, bound and
description. A dataclass's ``BOUNDS`` table and the Args section of its docstring are built
from those declarations (``twosr_drake.bounds.parameters``), so ``help(RobotParams)`` lists every
field with its unit and bound.

Sources: paper sections 2-3 and the authors' public implementation and experiment logs.
Angles in rad, lengths in m, curvatures in 1/m.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path
from typing import ClassVar

from twosr_drake.bounds import (
    ANGLE_DEG,
    DISTANCE,
    DURATION,
    FLOOR_HALF_SIZE_M,
    FRACTION,
    MAX_ACCELERATION,
    MAX_AGENT_ID,
    MAX_ANGULAR_SPEED_RAD_S,
    MAX_APPROACH_BACKOFFS,
    MAX_CALIBRATION_RUNS,
    MAX_CONDUCTANCE_W_PER_K,
    MAX_CONTACT_STIFFNESS_N_PER_M,
    MAX_CURVATURE_INPUT_PER_M,
    MAX_DRAG_N_S_PER_M,
    MAX_EDGE_SAMPLES,
    MAX_FORCE_N,
    MAX_FOURIER_ORDER,
    MAX_FRICTION,
    MAX_HEATER_MODULES,
    MAX_HORIZON_STEPS,
    MAX_LATENT_HEAT_J,
    MAX_LINEAR_SPEED_M_S,
    MAX_OBJECT_MASS_KG,
    MAX_PATH_CHARS,
    MAX_PERIOD_S,
    MAX_PLANNER_ITERATIONS,
    MAX_RESISTANCE_OHM,
    MAX_ROBOT_DIMENSION_M,
    MAX_SAMPLE_COUNT,
    MAX_SEARCH_WIDTH,
    MAX_SEED,
    MAX_SOLVER_ITERATIONS,
    MAX_SUPPLY_VOLTAGE_V,
    MAX_THERMAL_CAPACITY_J_PER_K,
    MAX_WEIGHT,
    MAX_WHEEL_SPEED_RAD_S,
    MIN_CONTROL_PERIOD_S,
    MIN_PLANT_TIME_STEP_S,
    MIN_SAMPLE_SPACING_M,
    MIN_TOLERANCE_M,
    MIN_VORONOI_CURVE_STEP_M,
    MIN_VORONOI_RESOLUTION_M,
    MIN_WAYPOINT_STEP_PER_M,
    MIN_WAYPOINT_STEP_RAD,
    PERIOD,
    TEMPERATURE,
    TEMPERATURE_RANGE_DEGC,
    WEIGHT,
    Bound,
    ListBound,
    check_bounds,
    non_negative,
    one_of,
    param,
    parameters,
    positive,
    section,
    symmetric,
    text,
    vector,
    vectors,
)
from twosr_drake.errors import ConfigError

LENGTH = positive(MAX_ROBOT_DIMENSION_M)
TEMPERATURE_DIFFERENCE = positive(TEMPERATURE_RANGE_DEGC[1] - TEMPERATURE_RANGE_DEGC[0])
SPACING = Bound(MIN_SAMPLE_SPACING_M, MAX_ROBOT_DIMENSION_M)


@parameters
@dc.dataclass
class CardioidParams:
    """One cardioid of the flexible-state rate law (paper eq. 2-4, Table 1)."""

    r_m: float = param(0.0, "m", LENGTH, "radius of the two generating circles.")
    phi_min_rad: float = param(
        0.0, "rad", Bound(0.0, 2 * math.pi), "rolling angle at the positive curvature limit."
    )
    phi_max_rad: float = param(
        0.0, "rad", Bound(0.0, 2 * math.pi), "rolling angle at the negative curvature limit."
    )
    x_offset_m: float = param(
        0.0,
        "m",
        symmetric(MAX_ROBOT_DIMENSION_M),
        "shift of the cardioid origin along the bridge axis in the public code (with it the "
        "cardioid traces the moving segment end). Kept for reference; the pose rows here come from "
        "the exact arc geometry instead.",
    )

    @property
    def delta_phi_rad(self) -> float:
        return self.phi_max_rad - self.phi_min_rad


def _default_cardioids() -> list[CardioidParams]:
    return [
        CardioidParams(r_m=0.021, phi_min_rad=2.42, phi_max_rad=3.87, x_offset_m=0.006),
        CardioidParams(r_m=0.049, phi_min_rad=2.19, phi_max_rad=4.09, x_offset_m=0.042),
        CardioidParams(r_m=0.043, phi_min_rad=1.73, phi_max_rad=4.56, x_offset_m=0.015),
    ]


@parameters
@dc.dataclass
class ActuatorEfficiency:
    """Ratio of achieved to commanded velocity, for a digital twin of the real robot.

    The logged runs reached 0.42 (v_x), 0.54 (v_y), 0.59 (omega) of the commanded rigid
    velocities and 0.13-0.38 of the predicted curvature rates; the default 1.0 is the ideal
    kinematic model.
    """

    # Achieved never exceeds commanded; 0 is a dead actuator.
    rigid: list[float] = param(
        [1.0, 1.0, 1.0], "1", vectors(FRACTION, 3), "factors on [v_x, v_y, omega]."
    )
    soft: list[float] = param([1.0, 1.0], "1", vectors(FRACTION, 2), "factors on [v1, v2].")


@parameters
@dc.dataclass
class RobotParams:
    """Geometry, wheels and limits of one 2SR robot."""

    segment_length_m: float = param(
        0.077,
        "m",
        LENGTH,
        "length L of each variable-stiffness segment (77 mm in the code; the paper's 4 modules x "
        "20 mm).",
    )
    connector_length_m: float = param(
        0.032, "m", LENGTH, "straight connector from a segment end to its LU."
    )
    lu_side_m: float = param(
        0.042,
        "m",
        LENGTH,
        "LU side a (0.042 in the code the data were taken with; 47 mm in the paper).",
    )
    bridge_width_m: float = param(
        0.010, "m", LENGTH, "width of the cable chain, for the footprint (modules are 7 mm across)."
    )
    wheel_radius_m: float = param(
        0.010, "m", LENGTH, "omni-wheel radius r_w; a wheel is 2 r_w long on the floor plan."
    )
    wheel_thickness_m: float = param(
        0.012,
        "m",
        LENGTH,
        "width of an omni-wheel across its drive direction (12 mm). With the diameter it makes "
        "each wheel's rectangle in the footprint (paper §3.1 geometry: centred at the wheel "
        "centre, long side along the drive direction); the wheels stick out up to 12.5 mm beyond "
        "the LU squares.",
    )
    wheel_speed_limit_rad_s: float = param(
        10.0,
        "rad/s",
        positive(MAX_WHEEL_SPEED_RAD_S),
        "w_max used by the MPC constraint |w_i| <= w_max.",
    )
    wheel_speed_clip_rad_s: float = param(
        15.0,
        "rad/s",
        positive(MAX_WHEEL_SPEED_RAD_S),
        "hard clip applied to commands sent to the LUs.",
    )
    robot_width_m: float = param(
        0.07,
        "m",
        LENGTH,
        "planning width of the public code. Kept for reference and for tools that want a width; "
        "VMMP here checks the exact footprint (`robot_geometry().footprint()`).",
    )
    cardioids: list[CardioidParams] = param(
        _default_cardioids(),
        "-",
        ListBound(size=3),
        "the three cardioids of Table 1 (index 0 is cardioid 1).",
    )
    head_wheels_m: list[list[float]] = param(
        [[-0.0275, 0.0], [0.0105, -0.0275]],
        "m",
        ListBound(vectors(symmetric(MAX_ROBOT_DIMENSION_M), 2), size=2),
        "wheel positions [w1, w2] in the head LU's own frame.",
    )
    tail_wheels_m: list[list[float]] = param(
        [[0.0275, 0.0], [-0.0105, -0.027]],
        "m",
        ListBound(vectors(symmetric(MAX_ROBOT_DIMENSION_M), 2), size=2),
        "wheel positions [w1, w2] in the tail LU's own frame.",
    )
    drive_angle_offsets_rad: list[float] = param(
        [math.pi / 2, math.pi, -math.pi / 2, math.pi],
        "rad",
        vectors(symmetric(2 * math.pi), 4),
        "drive directions of [head w1, head w2, tail w1, tail w2] relative to the orientation of "
        "their LU.",
    )
    efficiency: ActuatorEfficiency = section(
        ActuatorEfficiency, "actuator-efficiency factors of the simulated plant."
    )

    @property
    def curvature_limit_per_m(self) -> float:
        """The cable chain allows at most pi/2 of bending per segment: |kappa| <= pi/(2L)."""
        return math.pi / (2.0 * self.segment_length_m)

    @property
    def wheel_diameter_m(self) -> float:
        """Length 2 r_w of a wheel's rectangle on the floor plan, along its drive direction."""
        return 2.0 * self.wheel_radius_m

    @property
    def tip_to_tip_m(self) -> float:
        """Length of the straight robot from the far edge of one LU to the other's."""
        return 2.0 * (self.segment_length_m + self.connector_length_m + self.lu_side_m)

    def validate(self, where: str = "robot") -> None:
        """Raise ConfigError naming the field when a value is not physical."""
        check_bounds(self, where)
        for i, c in enumerate(self.cardioids):
            if not c.delta_phi_rad > 0:
                raise ConfigError(f"{where}.cardioids[{i}]", "needs phi_max_rad > phi_min_rad")
            # rho = 2r(1 - cos(phi)) must stay away from 0 over the range, else K_n blows up.
            if min(1 - math.cos(c.phi_min_rad), 1 - math.cos(c.phi_max_rad)) <= 0.05 or (
                c.phi_min_rad <= 0 or c.phi_max_rad >= 2 * math.pi
            ):
                raise ConfigError(
                    f"{where}.cardioids[{i}]",
                    "the phi range must stay inside (0, 2 pi) away from the cusp",
                )
        if self.wheel_speed_clip_rad_s < self.wheel_speed_limit_rad_s:
            raise ConfigError(
                f"{where}.wheel_speed_clip_rad_s", "must be >= wheel_speed_limit_rad_s"
            )


@parameters
@dc.dataclass
class VoronoiParams:
    """Stage 1: the free space and its generalized Voronoi graph (voronoi.py)."""

    obstacle_inflation_m: float = param(
        0.02,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "obstacles are grown by this much before the Voronoi analysis (0.02 m in the experiments).",
    )
    # Coarser than 1 cm would move the obstacle boundaries by more than the clearances.
    resolution_m: float = param(
        1e-5,
        "m",
        Bound(MIN_VORONOI_RESOLUTION_M, 0.01),
        "grid step of pyvoronoi's integer input coordinates; boundaries are snapped to it before "
        "the diagram is built.",
    )
    curve_step_m: float = param(
        0.005,
        "m",
        Bound(MIN_VORONOI_CURVE_STEP_M, MAX_ROBOT_DIMENSION_M),
        "largest spacing of the points that discretize a Voronoi edge (parabolic arcs and long "
        "straight edges alike).",
    )


@parameters
@dc.dataclass
class TraversableParams:
    """Stage 2: the Lemma-1 subgraph, the edges with clearance >= tau (traversable.py)."""

    safety_margin_m: float = param(
        0.005,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "delta in the clearance threshold tau = a + delta (Lemma 1).",
    )
    edge_samples: int = param(
        10, "1", Bound(2, MAX_EDGE_SAMPLES), "k, clearance samples per Voronoi edge (Lemma 1)."
    )
    trim_tolerance_m: float = param(
        1e-4,
        "m",
        Bound(MIN_TOLERANCE_M, MAX_ROBOT_DIMENSION_M),
        "an edge that fails Lemma 1 is cut where its clearance crosses tau (traversable.py); the "
        "cut point is located to within this distance.",
    )


@parameters
@dc.dataclass
class RouteParams:
    """Stages 3-5: the control points' route, its coordination and smoothing (paths.py,
    coordination.py, smoothing.py).
    """

    merge_angle_deg: float = param(
        15.0,
        "deg",
        ANGLE_DEG,
        "beta_max, adjacent sections closer than this in direction merge (eq. 18).",
    )
    zigzag_angle_deg: float = param(
        15.0, "deg", ANGLE_DEG, "Delta beta_max of the zigzag test (eq. 19)."
    )
    section_split_deg: float = param(
        2.0, "deg", ANGLE_DEG, "direction change that starts a new straight section."
    )
    rear_sample_spacing_m: float = param(
        0.02, "m", SPACING, "spacing of the rear control point's samples along its path."
    )
    front_tie_ratio: float = param(
        0.1,
        "1",
        FRACTION,
        "relative difference of the two ends' accessibility under which either LU may lead (paper "
        "4.0.2); the tie goes to the end the route reaches last.",
    )
    entry_max_turn_deg: float = param(
        45.0,
        "deg",
        ANGLE_DEG,
        "largest turn between the straight leg from the start to the entry vertex and the route "
        "leaving it; a sharper entry is taken only when no other vertex is reachable (the body "
        "cannot follow a hairpin).",
    )
    corner_radius_m: float = param(
        0.1,
        "m",
        LENGTH,
        "radius of the arcs that round the corners of the smoothed route (smoothing.py). From the "
        "geometry, measured on straight-arc-straight routes: 0.1 m keeps the fit residual under 4 "
        "mm for turns up to 150 deg; the cable chain's own limit 1/kappa_max = 0.049 m gives 10 mm "
        "at 90 deg and 30 mm at 150 deg, because the connector and LU beyond each segment are "
        "rigid. A corner without room for this radius gets the largest one that fits, down to "
        "1/kappa_max. Checked on real-kind fields of TUNING_SEEDS 1000-1029 x 2 headings: 0.05 / "
        "0.075 / 0.1 / 0.15 m give 67 / 73 / 68 / 73 % of fits within fit.residual_limit_m (the "
        "passages, not the radius, limit the rest).",
    )
    corner_simplify_tolerance_m: float = param(
        0.003,
        "m",
        Bound(MIN_TOLERANCE_M, MAX_ROBOT_DIMENSION_M),
        "the route is simplified (Douglas-Peucker) to this tolerance to find its corners before "
        "they are rounded.",
    )
    leave_search_robot_lengths: float = param(
        1.0,
        "tip-to-tip lengths",
        positive(MAX_SEARCH_WIDTH),
        "the route may leave the guidance path for the goal's approach anywhere on its last "
        "this-many robot lengths (tip to tip), measured along the path (coordination.leave_graph). "
        "Re-derived on generated fields of TUNING_SEEDS (guide stages alone, share of fits within "
        "fit.residual_limit_m): real kind 1000-1029 x 2 headings 63 / 68 / 72 / 68 % at 0.5 / 1 / "
        "1.5 / 2, 20- and 60-box arenas 1000-1014 40 / 60 / 63 / 63 %: half a length leaves turns "
        "onto the goal that cannot be rounded; 1 to 2 are alike within the spread.",
    )


@parameters
@dc.dataclass
class FitParams:
    """Stage 6: the configuration fit of eq. 20 (fitting.py)."""

    weights: list[float] = param(
        [5.0, 1.0, 1.0],
        "1",
        vectors(WEIGHT, 3),
        "(w_m, w_f, w_r) of eq. 20 for the middle, front and rear points.",
    )
    lambda_theta: float = param(0.001, "1", WEIGHT, "lambda_theta of eq. 20.")
    lambda_kappa: float = param(
        5e-5,
        "1",
        WEIGHT,
        "lambda_kappa of eq. 20. The public code's 0.005 outweighs what a bend buys: a tip moves "
        "about L (L/2 + c + a) = 8.7 mm per 1/m, less once theta re-orients, so fits stayed "
        "straight where the paths bend (median |kappa| error 0.49 1/m, p95 11.5 1/m, residuals to "
        "17 mm on synthetic paths). 5e-5 still breaks ties towards straight "
        "(benchmarks/fitting.py).",
    )
    smoothness_diag: list[float] = param(
        [0.01 / 0.06**2, 0.01 / 0.06**2, 0.01 / math.pi**2, 0.01 / 40.8**2, 0.01 / 40.8**2],
        "1",
        vectors(positive(MAX_WEIGHT), 5),
        "diagonal of W in eq. 20 (per unit squared of x, y, theta, k1, k2).",
    )
    position_bound_m: float = param(0.03, "m", LENGTH, "|x, y - S_m(n)| bound of the fit.")
    heading_bound_rad: float = param(
        math.pi / 2, "rad", positive(math.pi), "|theta - gamma_n| bound of the fit."
    )
    smoothing_position_m: float = param(
        1e-3,
        "m",
        LENGTH,
        "eps of the smooth norm sqrt(r^2 + eps^2) - eps that replaces ||xi_i - S_i|| in the fit "
        "(the residual bias is about eps times the regularisers' pull over w_i, under 0.1 mm; a "
        "smaller eps costs SLSQP iterations).",
    )
    smoothing_heading_rad: float = param(
        1e-3, "rad", positive(math.pi), "eps of the smooth |theta - gamma_n|."
    )
    smoothing_curvature_per_m: float = param(
        0.01, "1/m", positive(MAX_CURVATURE_INPUT_PER_M), "eps of the smooth |kappa_j|."
    )
    max_iterations: int = param(
        100, "1", Bound(1, MAX_SOLVER_ITERATIONS), "SLSQP iteration limit per configuration."
    )
    tolerance: float = param(
        1e-9, "1", positive(1.0), "SLSQP ftol, the precision goal on the fit cost."
    )
    solver: str = param(
        "slsqp",
        "-",
        one_of("slsqp", "snopt"),
        '"slsqp" (scipy, the default) or "snopt" (Drake MathematicalProgram with the same cost and '
        "analytic gradient); benchmarks/fitting.py --solver compares them.",
    )
    residual_limit_m: float = param(
        0.02,
        "m",
        LENGTH,
        "largest control-point fit residual a plan may keep; past it the planner reports that no "
        "feasible fit exists.",
    )


@parameters
@dc.dataclass
class KeyConfigParams:
    """Stage 7: the key configurations of eqs. 21-23 (keyconfigs.py)."""

    curvature_eta_per_m: float = param(
        15.0,
        "1/m",
        non_negative(MAX_CURVATURE_INPUT_PER_M),
        "eta, curvature extrema count only where |kappa| > eta (eq. 21): a smaller extremum is a "
        "minor one. Tuned with min_distance_m on real-kind fields of TUNING_SEEDS for the paper's "
        "4-5 key configurations (keyconfigs.py).",
    )
    flat_epsilon_per_m: float = param(
        0.5,
        "1/m",
        non_negative(MAX_CURVATURE_INPUT_PER_M),
        "epsilon, mean |dkappa/dn| below which a region is flat (eq. 22).",
    )
    flat_min_samples: int = param(
        5, "1", Bound(2, MAX_SAMPLE_COUNT), "minimum length of a flat region, in samples."
    )
    min_distance_m: float = param(
        0.15,
        "m",
        DISTANCE,
        "d_min of the proximity filter (eq. 23), between body frame positions; tuned with "
        "curvature_eta_per_m (keyconfigs.py), about half the robot's tip-to-tip length.",
    )


@parameters
@dc.dataclass
class WaypointParams:
    """The waypoints interpolated between configurations (keyconfigs.py, modegraph.py).

    The steps bound the change of position, heading and curvature between consecutive waypoints
    interpolated between key configurations (paper 5.1). The source advances on a rising
    target_reached, so a step must exceed the controller's arrival tolerances: the dominant
    component of each step lies in (step/2, step], above 0.018 m, 0.05 rad and 1 1/m.
    """

    step_m: float = param(
        0.05, "m", SPACING, "largest change of position between consecutive waypoints."
    )
    step_rad: float = param(
        0.25,
        "rad",
        Bound(MIN_WAYPOINT_STEP_RAD, math.pi),
        "largest change of heading between consecutive waypoints.",
    )
    step_per_m: float = param(
        4.0,
        "1/m",
        Bound(MIN_WAYPOINT_STEP_PER_M, MAX_CURVATURE_INPUT_PER_M),
        "largest change of either curvature between consecutive waypoints.",
    )


@parameters
@dc.dataclass
class MarginParams:
    """The execution stage's planning margin: how much of the tracking envelope a plan keeps
    (margin.py, modegraph.py).
    """

    safety_allowance_m: float = param(
        0.002,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "the clearance the driven robot must still keep at its worst tracking error: every "
        "footprint of the execution stage's moves and reshapes keeps the tracking envelope's reach "
        "(Params.tracking) plus this from the un-inflated obstacles and walls, wheels included "
        "(twosr_drake.planning.margin.planning_margin_m). 2 mm: issue 16's floor for every logged "
        "sample of the tight fields (the envelope is the worst of a finite set of tuning runs; "
        "this is what a run beyond it still has). It replaces the fixed execution_clearance_m (5 "
        "mm, the tracking error assumed).",
    )
    envelope_fractions: list[float] = param(
        [1.0, 0.5, 0.0],
        "1",
        ListBound(item=FRACTION, max_items=MAX_SEARCH_WIDTH),
        "shares of the tracking envelope the plan's margin may take (planning_margin_m), "
        "descending. The execution stage plans at the last one first (the plan of last resort, "
        "within search.max_ompl_iterations), then at the others, largest first, and keeps the "
        "first plan within time_ratio of that one's time (modegraph.plan_mode_graph); a "
        "last-resort plan that keeps a larger share's margins already is that share's plan, "
        "unsearched. Below 1, the closed loop must track that much tighter than its envelope; the "
        "plan's margin_m says what it assumed.",
    )
    ompl_iterations: int = param(
        3000,
        "1",
        Bound(1, MAX_PLANNER_ITERATIONS),
        "RRTConnect budget of each search at a share but the last: a field the larger margin does "
        "not fit gives it up after this much work.",
    )
    # Up to this fraction slower than the last-resort plan.
    time_ratio: float = param(
        0.15,
        "1",
        non_negative(100.0),
        "a plan that keeps a larger share of the envelope is taken when its expected duration "
        "exceeds the last-resort plan's by at most this fraction: the clearance bought with time. "
        "0.15: the time a user is asked to give up for a plan that keeps the larger margin (at "
        "most 15 % longer).",
    )


@parameters
@dc.dataclass
class ExecutionParams:
    """The execution stage's footprint checks (execution.py) and the time budget it sets."""

    reshape_swing: float = param(
        0.4,
        "1",
        FRACTION,
        "fraction of a bend that the execution stage assumes the soft MPC makes by swinging {B} "
        "about the bending segment's LU end rather than with {B} still; closed-loop reshapes of "
        "the soft MPC measured at most 0.34 (heading drift over L |dkappa|), so 0.4.",
    )
    clearance_cap_m: float = param(
        0.05,
        "m",
        LENGTH,
        "the execution stage measures footprint clearances exactly up to this and counts larger "
        "ones as this: only the obstacles this near a footprint are measured (an STRtree query), "
        "so a check costs the same among 10 or 1000 boxes. A reshape's check measures up to its "
        "margin at least; larger clearances only break ties between equally good blocks "
        "(ExecutionPlan.min_clearance_m is measured uncapped).",
    )
    check_step_m: float = param(
        0.008,
        "m",
        SPACING,
        "a rigid move is checked at poses so close that no point of the body moves more than this "
        "between two of them (a reshape's swing too); every point of the swept area then lies "
        "within half of it of a checked footprint, so the checks ask for the planning margin plus "
        "half this.",
    )
    # The time budget is the plan's expected duration times this (at least the plan).
    duration_margin: float = param(
        2.0,
        "1",
        Bound(1.0, 100.0),
        "a scenario without duration_s gets this many times the plan's expected duration as its "
        "simulated time budget.",
    )


@parameters
@dc.dataclass
class RigidParams:
    """The execution stage's rigid moves: OMPL queries and the push from obstacles (rigid.py)."""

    corridor_iterations: int = param(
        300,
        "1",
        Bound(0, MAX_PLANNER_ITERATIONS),
        "RRTConnect iterations of a rigid move's first query, bounded to the corridor around the "
        "Voronoi route (twosr_drake.planning.rigid); 0 skips it. A count, not seconds, so a plan "
        "does not depend on the machine's load.",
    )
    free_iterations: int = param(
        1500,
        "1",
        Bound(1, MAX_PLANNER_ITERATIONS),
        "RRTConnect iterations of the second query, in the whole workspace.",
    )
    ompl_range_m: float = param(
        0.1,
        "m",
        LENGTH,
        "RRTConnect's range, the longest motion one extension of a tree tries (in the metric |dp| "
        "+ r |dtheta|, r the body radius): an extension that collides anywhere is dropped whole, "
        "so among obstacles a step of about a third of the robot's length grows the trees where "
        "OMPL's default (a fifth of the workspace's extent) only fails.",
    )
    ompl_seed: int = param(
        1,
        "1",
        Bound(0, MAX_SEED),
        "base of OMPL's seeds: each query is seeded with a hash of this and the query "
        "(rigid.query_seed), so every plan is reproducible in any process.",
    )
    corridor_half_width_m: float = param(
        0.15,
        "m",
        LENGTH,
        "the corridor holds the body frame origin within this distance of the smoothed "
        "middle-point route.",
    )
    push_rounds: int = param(
        10,
        "1",
        Bound(0, MAX_SEARCH_WIDTH),
        "rounds of rigid.push_from_obstacles on every rigid path.",
    )
    push_step_m: float = param(
        0.003, "m", SPACING, "step of one push round (and twice the finite-difference step)."
    )
    push_target_m: float = param(
        0.02,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "poses already this much clearer than the plan's margin are not pushed (the clearance "
        "worth seeking beyond the margin: the push walks the rest toward the middle of the free "
        "space).",
    )


@parameters
@dc.dataclass
class SearchParams:
    """The execution stage's mode-graph search (modegraph.py)."""

    max_anchors: int = param(
        24,
        "1",
        Bound(1, MAX_SEARCH_WIDTH),
        "at most this many fitted poses (spread evenly along the route) are nodes of the mode "
        "graph besides the start and the goal (modegraph.py).",
    )
    max_shapes: int = param(
        8,
        "1",
        Bound(1, MAX_SEARCH_WIDTH),
        "at most this many target shapes are proposed for reshapes.",
    )
    ompl_neighbours: int = param(
        2,
        "1",
        Bound(1, MAX_SEARCH_WIDTH),
        "a rigid move whose straight line is blocked is planned (with OMPL) only between anchors "
        "at most this many apart along the route (counting the anchors where the shape fits); "
        "straight moves join any two. Without the limit every blocked pair looks as short as the "
        "route between, and the search asks OMPL for the longest, hardest moves first.",
    )
    # Weighted search: 0 is optimal; beyond 100 the weight ignores the cost so far.
    suboptimality: float = param(
        1.0,
        "1",
        non_negative(100.0),
        "the lazy search stops once a fully checked path costs at most (1 + this) times the best "
        "lower bound.",
    )
    max_ompl_iterations: int = param(
        20000,
        "1",
        Bound(1, MAX_PLANNER_ITERATIONS),
        'the mode-graph search gives up (PlanningError at "execution") once its rigid-move queries '
        "have spent this many RRTConnect iterations without a checked path: a budget of work, so "
        "the verdict does not depend on the machine's load. It decides whether a query starts; a "
        "started one runs its whole rigid.free_iterations.",
    )


@parameters
@dc.dataclass
class PassageParams:
    """The execution stage's proposals where the guide sees no passage (passages.py)."""

    anchor_step_m: float = param(
        0.03,
        "m",
        SPACING,
        "where the guide sees no passage (narrower than tau), the search gets anchors proposed "
        "from the medial axis (planning/passages.py) this far apart along it; above "
        "position_tolerance_m, so each is a waypoint of its own.",
    )
    max_radius_m: float = param(
        1.0,
        "m",
        DISTANCE,
        "a narrow stretch of the medial axis whose fitted circle is larger than this counts as "
        "straight (no bent shape is proposed for it).",
    )
    station_reach_m: float = param(
        0.3,
        "m",
        DISTANCE,
        "the reshape stations of a narrow stretch are the widest points of the medial axis within "
        "this far before and after it.",
    )
    station_headings: int = param(
        4,
        "1",
        Bound(1, MAX_SEARCH_WIDTH),
        "headings tried at each reshape station, spread over a half turn from the medial axis's "
        "direction.",
    )
    entry_reach_m: float = param(
        0.05,
        "m",
        DISTANCE,
        "a narrow stretch's anchor where its circle runs on into a room and meets the room's wall "
        "beside the mouth (its footprint keeps less than the least planning margin) is moved "
        "across its heading by up to this much (planning/passages.py: the least change from the "
        "anchor before it that keeps the margin).",
    )
    entry_turn_rad: float = param(
        1.0,
        "rad",
        Bound(0.0, math.pi),
        "such an anchor is also turned about the stretch's end by up to this much: the body stays "
        "in the mouth, its part in the room swings clear of the wall.",
    )
    retreat_directions: int = param(
        24,
        "1",
        Bound(1, MAX_SEARCH_WIDTH),
        "directions tried (evenly over a turn) for sliding a goal out of a narrow pocket in its "
        "own shape.",
    )


@parameters
@dc.dataclass
class TrajectorySourceParams:
    """The trajectory source that feeds the waypoints to the controller (systems/vmmp_source.py)."""

    update_period_s: float = param(
        0.1,
        "s",
        PERIOD,
        "period at which the trajectory source samples target_reached (the controller's period).",
    )
    settle_s: float = param(
        0.3,
        "s",
        DURATION,
        "a target_reached held high this long after the source advanced also advances it: the next "
        "waypoint was already reached, so no rising edge will come. It must exceed two controller "
        "periods: the controller first reads the new waypoint one period after the advance, and "
        "its answer reaches the source one period later.",
    )


_PLANNING_STAGES = {
    "voronoi": VoronoiParams,
    "traversable": TraversableParams,
    "route": RouteParams,
    "fit": FitParams,
    "key": KeyConfigParams,
    "waypoint": WaypointParams,
    "margin": MarginParams,
    "execution": ExecutionParams,
    "rigid": RigidParams,
    "search": SearchParams,
    "passage": PassageParams,
    "source": TrajectorySourceParams,
}

# The flat keys of PlanningParams before it was grouped by stage (issue 18): key -> (stage, field).
_FLAT_PLANNING_KEYS = {
    "obstacle_inflation_m": ("voronoi", "obstacle_inflation_m"),
    "voronoi_resolution_m": ("voronoi", "resolution_m"),
    "voronoi_curve_step_m": ("voronoi", "curve_step_m"),
    **{
        name: ("traversable", name)
        for name in ("safety_margin_m", "edge_samples", "trim_tolerance_m")
    },
    **{
        name: ("route", name)
        for name in (
            "merge_angle_deg",
            "zigzag_angle_deg",
            "section_split_deg",
            "rear_sample_spacing_m",
            "front_tie_ratio",
            "entry_max_turn_deg",
            "corner_radius_m",
            "corner_simplify_tolerance_m",
            "leave_search_robot_lengths",
        )
    },
    "safety_allowance_m": ("margin", "safety_allowance_m"),
    "duration_margin": ("execution", "duration_margin"),
    # The prefix of the rest named the stage: fit_weights is fit.weights.
    **{
        f"{stage}_{f.name}": (stage, f.name)
        for stage in (
            "fit",
            "key",
            "waypoint",
            "margin",
            "execution",
            "rigid",
            "search",
            "passage",
            "source",
        )
        for f in dc.fields(_PLANNING_STAGES[stage])
        if (stage, f.name)
        not in {("margin", "safety_allowance_m"), ("execution", "duration_margin")}
    },
}


@parameters
@dc.dataclass
class PlanningParams:
    """VMMP planner settings (paper section 4), one section per stage of the pipeline
    (twosr_drake.planning.pipeline), in the order a plan runs through them.
    """

    voronoi: VoronoiParams = section(
        VoronoiParams, "stage 1, the free space and its Voronoi graph."
    )
    traversable: TraversableParams = section(
        TraversableParams, "stage 2, Lemma 1's clearance test."
    )
    route: RouteParams = section(
        RouteParams, "stages 3-5, the control points' route (paths, coordination, smoothing)."
    )
    fit: FitParams = section(FitParams, "stage 6, the configuration fit.")
    key: KeyConfigParams = section(KeyConfigParams, "stage 7, the key configurations.")
    waypoint: WaypointParams = section(
        WaypointParams, "the steps between the waypoints the controller is given."
    )
    margin: MarginParams = section(MarginParams, "the execution stage's planning margin.")
    execution: ExecutionParams = section(
        ExecutionParams, "the execution stage's footprint checks and the run's time budget."
    )
    rigid: RigidParams = section(RigidParams, "the execution stage's rigid moves.")
    search: SearchParams = section(SearchParams, "the execution stage's mode-graph search.")
    passage: PassageParams = section(
        PassageParams, "the execution stage's proposals in narrow passages."
    )
    source: TrajectorySourceParams = section(
        TrajectorySourceParams, "the trajectory source that plays the waypoints."
    )

    REMOVED_KEYS: ClassVar[dict] = {
        "execution_clearance_m": "removed: the margin is planned from the measured tracking "
        "envelope (params: tracking:) plus planning.margin.safety_allowance_m "
        "(twosr_drake.planning.margin.planning_margin_m); set margin.safety_allowance_m instead",
        **{
            old: f"moved to planning.{stage}.{name} (the planner's settings are grouped by stage)"
            for old, (stage, name) in _FLAT_PLANNING_KEYS.items()
        },
    }
    """YAML keys of earlier versions -> why they are gone and what replaces them."""

    def validate(self, where: str = "planning") -> None:
        check_bounds(self, where)
        fractions = self.margin.envelope_fractions
        if not fractions or any(b >= a for a, b in zip(fractions[:-1], fractions[1:])):
            raise ConfigError(
                f"{where}.margin.envelope_fractions", "must be a non-empty list in descending order"
            )


@parameters
@dc.dataclass
class SegmentThermalParams:
    """Lumped thermal model of one bridge segment: 4 modules and the NTC of its terminal module.

    The heated node lumps the Field's metal with the silicone, shell and coil around it. Values
    are calibrated against the in-robot transition durations (measured by the authors in the robot,
    docs/thermal_calibration.md); they are effective values, not measured material data.
    """

    heat_capacity_J_per_K: float = param(
        5.55,
        "J/K",
        positive(MAX_THERMAL_CAPACITY_J_PER_K),
        "sensible heat capacity C of the heated node (solid and liquid).",
    )
    latent_heat_J: float = param(
        27.0,
        "J",
        positive(MAX_LATENT_HEAT_J),
        "heat that melts all the alloy of the segment at the melting point.",
    )
    loss_conductance_W_per_K: float = param(
        0.0447,
        "W/K",
        positive(MAX_CONDUCTANCE_W_PER_K),
        "conductance G from the heated node to ambient air.",
    )
    sensor_time_constant_s: float = param(
        4.0, "s", DURATION, "lag tau_s of the thermistor reading behind the alloy."
    )

    @property
    def time_constant_s(self) -> float:
        """C / G: how fast the heated node relaxes to its steady temperature."""
        return self.heat_capacity_J_per_K / self.loss_conductance_W_per_K


def _default_thermal_segments() -> list[SegmentThermalParams]:
    # Segment 2 sits in better-insulated chain nodes: it loses heat more slowly (69-79 s to
    # solidify against 45-58 s for segment 1).
    return [
        SegmentThermalParams(
            heat_capacity_J_per_K=5.55,
            latent_heat_J=27.0,
            loss_conductance_W_per_K=0.0447,
            sensor_time_constant_s=4.0,
        ),
        SegmentThermalParams(
            heat_capacity_J_per_K=5.79,
            latent_heat_J=33.0,
            loss_conductance_W_per_K=0.0332,
            sensor_time_constant_s=4.0,
        ),
    ]


@parameters
@dc.dataclass
class ThermalParams:
    """Heaters, alloy and thermistors of the variable-stiffness bridge (paper section 2)."""

    segments: list[SegmentThermalParams] = param(
        _default_thermal_segments(),
        "-",
        ListBound(size=2),
        "per-segment thermal parameters (index 0 is segment 1, at the head LU).",
    )
    ambient_degC: float = param(
        20.0, "degC", TEMPERATURE, "air temperature the segments cool towards."
    )
    melting_point_degC: float = param(
        62.0, "degC", TEMPERATURE, "melting point of Field's metal (32.5 Bi, 51 In, 16.5 Sn wt%)."
    )
    supply_voltage_V: float = param(
        6.8,
        "V",
        positive(MAX_SUPPLY_VOLTAGE_V),
        "heater supply at full duty (4 x 1.7 ohm at about 1 A: <= 6.8 V).",
    )
    heater_module_resistance_ohm: float = param(
        1.7, "ohm", positive(MAX_RESISTANCE_OHM), "resistance of one module's coiled copper heater."
    )
    heater_modules: int = param(
        4, "1", Bound(1, MAX_HEATER_MODULES), "modules per segment, wired in series."
    )
    flexible_liquid_fraction: float = param(
        0.9, "1", FRACTION, "liquid fraction at which a melting segment can bend."
    )
    rigid_liquid_fraction: float = param(
        0.1,
        "1",
        FRACTION,
        "liquid fraction at which a solidifying segment is rigid again. Lower than "
        "flexible_liquid_fraction, so a segment held at the melting point does not chatter between "
        "the two phases.",
    )

    @property
    def heater_resistance_ohm(self) -> float:
        return self.heater_modules * self.heater_module_resistance_ohm

    @property
    def heater_current_A(self) -> float:
        return self.supply_voltage_V / self.heater_resistance_ohm

    @property
    def heater_power_W(self) -> float:
        """Electrical power of one segment's heater at full duty, V^2 / R."""
        return self.supply_voltage_V**2 / self.heater_resistance_ohm

    def validate(self, where: str = "thermal") -> None:
        """Raise ConfigError naming the field when a value is not physical."""
        check_bounds(self, where)
        if not self.ambient_degC < self.melting_point_degC:
            raise ConfigError(f"{where}.ambient_degC", "must be below melting_point_degC")
        if not 0.0 <= self.rigid_liquid_fraction < self.flexible_liquid_fraction <= 1.0:
            raise ConfigError(
                f"{where}.rigid_liquid_fraction",
                "needs 0 <= rigid_liquid_fraction < flexible_liquid_fraction <= 1",
            )
        for i, seg in enumerate(self.segments):
            # The closed-form transition times assume the thermistor is faster than the node.
            if not seg.sensor_time_constant_s < seg.time_constant_s:
                raise ConfigError(
                    f"{where}.segments[{i}].sensor_time_constant_s",
                    "must be shorter than heat_capacity / loss_conductance",
                )


@parameters
@dc.dataclass
class StiffnessFSMParams:
    """The stiffness finite-state machine of the LU firmware (paper section 2)."""

    control_period_s: float = param(
        0.1, "s", PERIOD, "period of the FSM update and of the heater duty it holds."
    )
    melt_threshold_degC: float = param(
        62.0,
        "degC",
        TEMPERATURE,
        "a melting segment is believed flexible once its sensor reads this.",
    )
    solidify_threshold_degC: float = param(
        53.0,
        "degC",
        TEMPERATURE,
        "a solidifying segment is believed rigid once its sensor reads this (the gap to "
        "melt_threshold_degC covers the alloy's thermal hysteresis).",
    )
    hold_setpoint_degC: float = param(
        63.0, "degC", TEMPERATURE, "the thermostat holds a flexible segment's sensor near this."
    )
    # Full duty from 1 K below the setpoint upwards; beyond 1000 per K a bang-bang switch.
    thermostat_gain_per_K: float = param(
        1.0, "1/K", positive(1e3), "duty per kelvin below hold_setpoint_degC (proportional band)."
    )
    melt_duty: float = param(1.0, "1", positive(1.0), "heater duty while melting.")
    max_temperature_degC: float = param(
        85.0, "degC", TEMPERATURE, "above this sensor reading the segment faults, heater off."
    )
    sensor_min_degC: float = param(
        -20.0,
        "degC",
        TEMPERATURE,
        "lowest reading the NTC calibration covers; below it the sensor faults.",
    )
    sensor_max_degC: float = param(
        125.0,
        "degC",
        TEMPERATURE,
        "highest reading the NTC calibration covers; above it the sensor faults.",
    )
    melt_timeout_s: float = param(
        120.0, "s", DURATION, "a segment still melting after this long faults."
    )
    solidify_timeout_s: float = param(
        240.0,
        "s",
        DURATION,
        "a segment still solidifying after this long faults (longer than the 65-146 s seen after "
        "overheating to 68-80 degC).",
    )
    observer_gain_per_s: float = param(
        0.2,
        "1/s",
        non_negative(1.0 / MIN_CONTROL_PERIOD_S),
        "correction rate of the thermal observer toward the sensor (twosr_drake.thermal_monitor): "
        "slow beside the heating rates a lying sensor leaves behind, fast enough to absorb the "
        "model's calibration error.",
    )
    observer_residual_bound_K: float = param(
        4.1,
        "K",
        TEMPERATURE_DIFFERENCE,
        "|sensor - observer prediction| above this latches SENSOR_IMPLAUSIBLE (or HEATER_STUCK): "
        "the worst honest residual (benchmarks/thermal_envelope.py: 3.64 K, the slowest accepted "
        "robot melting in 10 degC air, over the 64 corner robots of model_error_fraction, it and "
        "60 random TUNING robots with holds up to 600 s) plus twice its 5 % allowance, rounded up.",
    )
    observer_gate_K: float = param(
        3.9,
        "K",
        TEMPERATURE_DIFFERENCE,
        "the observer corrects toward the sensor only while they agree within this: the same worst "
        "honest residual plus the 5 % allowance, rounded up (every honest run is corrected all "
        "along; a lying sensor that passes the gate goes uncorrected until it passes the bound).",
    )
    observer_substep_s: float = param(
        0.05, "s", PERIOD, "Euler substep of the observer's model within one period."
    )
    stuck_rise_K: float = param(
        1.0,
        "K",
        TEMPERATURE_DIFFERENCE,
        "a reading that rose this much since the heater went off, while the observer disagrees, is "
        "a heater stuck on.",
    )
    melt_max_heating_s: float = param(
        118.5,
        "s",
        DURATION,
        "longest continuous full-duty heating while MELTING: the slowest honest melt "
        "(benchmarks/thermal_envelope.py: 112.8 s, the slowest accepted robot, every thermal "
        "parameter model_error_fraction off towards slow, from the coldest air it allows, "
        "ambient_degC - ambient_error_K) plus the benchmark's 5 % allowance, rounded up; below "
        "melt_timeout_s.",
    )
    flexible_max_full_heating_s: float = param(
        10.0,
        "s",
        DURATION,
        "longest continuous full-duty heating while FLEXIBLE; the thermostat needs full duty only "
        "for a few seconds after a dip below the setpoint, and 10 s at full power heats molten "
        "alloy by about 9 K.",
    )
    flexible_max_unheated_s: float = param(
        32.2,
        "s",
        DURATION,
        "longest stretch a FLEXIBLE segment's thermostat may stay off; it is off only while the "
        "reading is above the setpoint, and unheated alloy cools from there, so a reading that "
        "keeps it off longer is lying. The longest honest stretch (benchmarks/thermal_envelope.py: "
        "30.6 s, the sensor overshoot after the melt of a corner robot: strong heater, small "
        "losses, large capacity, warm air) plus the benchmark's 5 % allowance, rounded up; the "
        "still-reading check catches a sensor frozen there within seconds.",
    )
    still_band_K: float = param(
        0.03,
        "K",
        TEMPERATURE_DIFFERENCE,
        "a reading whose lowest and highest value since a stretch began differ by at most this "
        "stands still (twosr_drake.thermal_monitor); above the 0.01 K the legacy telemetry "
        "carries.",
    )
    still_window_s: float = param(
        3.0,
        "s",
        DURATION,
        "the shortest still stretch the still-reading check judges (the allowance for the alloy "
        "moving under a still reading shrinks as the stretch grows; a sensor frozen with the "
        "heater off is caught after this long).",
    )
    # Below 1: a factor 1 - fraction must leave every parameter positive.
    model_error_fraction: float = param(
        0.15,
        "1",
        Bound(0.0, 0.5),
        "how far a real robot's thermal parameters may lie from the model's (each segment's heat "
        "capacity, latent heat, losses and sensor lag, and the supply voltage), as a fraction "
        "either way: the thermal monitor's passive and active checks allow for every such robot "
        "(twosr_drake.thermal_monitor). 0.15: the spread issue 17 asks the monitor to cover "
        "without per-robot calibration.",
    )
    ambient_error_K: float = param(
        10.0,
        "K",
        non_negative(TEMPERATURE_RANGE_DEGC[1] - TEMPERATURE_RANGE_DEGC[0]),
        "how far the air around a real robot may lie from the model's ambient_degC, either way "
        "(the lab at 15-30 degC, issue 17, around the model's 20 degC): a still reading this close "
        "to ambient needs no heat to hold.",
    )
    sensor_resolution_K: float = param(
        0.01,
        "K",
        TEMPERATURE_DIFFERENCE,
        "the smallest step of the thermistor reading the FSM sees (the legacy telemetry carries "
        "0.01 K); the monitor's response and jump bounds allow one such step.",
    )
    telemetry_jitter_s: float = param(
        0.1,
        "s",
        non_negative(MAX_PERIOD_S),
        "how much earlier or later than the FSM's period the reading it sees may have been taken: "
        "on the robot a report of the LUs' telemetry (every 0.1 s) can arrive just before or just "
        "after a measurement, so one period may carry two reports' motion and the next none. The "
        "jump bound allows for it.",
    )

    REMOVED_KEYS: ClassVar[dict] = {
        "hold_duty_factor": "removed: the still-reading check now accepts every robot within "
        "fsm.model_error_fraction of the model in air within fsm.ambient_error_K; set those",
        "plateau_margin_K": "removed: the melting plateau is judged from the accepted robots' "
        "lagging reading (fsm.model_error_fraction, fsm.sensor_resolution_K); set those",
    }
    """YAML keys of earlier versions -> why they are gone and what replaces them."""

    def validate(self, where: str = "fsm") -> None:
        """Raise ConfigError naming the field when a value is not usable."""
        check_bounds(self, where)
        if not self.observer_gate_K <= self.observer_residual_bound_K:
            raise ConfigError(
                f"{where}.observer_gate_K", "must not exceed observer_residual_bound_K"
            )
        if not self.observer_gain_per_s * self.control_period_s < 1.0:
            raise ConfigError(f"{where}.observer_gain_per_s", "must be below 1 / control_period_s")
        order = [
            "sensor_min_degC",
            "solidify_threshold_degC",
            "melt_threshold_degC",
            "hold_setpoint_degC",
            "max_temperature_degC",
            "sensor_max_degC",
        ]
        for low, high in zip(order, order[1:]):
            if not getattr(self, low) < getattr(self, high):
                raise ConfigError(f"{where}.{high}", f"must be above {low}")


@parameters
@dc.dataclass
class ControlParams:
    """Mode-switched MPC and Motion & Morphology supervisor (paper section 3.2, eq. 10).

    Velocity limits and weights start from the public code's values (paper §3.2); the horizon is long enough to see the target (the public code's 0.1 s was not).
    """

    horizon_steps: int = param(
        10, "1", Bound(1, MAX_HORIZON_STEPS), "N, prediction steps of every MPC."
    )
    horizon_dt_s: float = param(
        0.1, "s", PERIOD, "Delta t of one prediction step (N * dt is the horizon in seconds)."
    )
    control_period_s: float = param(
        0.1, "s", PERIOD, "period of the MPC solve and of the supervisor update."
    )
    solver: str = param(
        "osqp",
        "-",
        one_of("osqp", "snopt"),
        '"osqp" (the linearized QP) or "snopt" (the nonlinear program with J(q_k) at every stage).',
    )
    linearization: str = param(
        "trajectory",
        "-",
        one_of("trajectory", "initial"),
        'where the QP evaluates J: "trajectory" (along the previous plan rolled out through the '
        'kinematics) or "initial" (J(q_0) at every stage).',
    )
    # Heading 6 (the public code's 2 x 3): the horizon follows a VMMP leg's heading too, so
    # the heading error while driving, x the footprint's reach, is not most of the tracking
    # envelope. TUNING seeds 1000 / 1003 (real kind, nominal and measured noisy twin,
    # benchmarks/tracking_envelope.py's errors): heading error moving max 0.078 / 0.052 / 0.070
    # / 0.030 rad -> 0.037 / 0.042 / 0.017 / 0.060, time to goal 18 % shorter (12: 0.046-0.081).
    rigid_state_weights: list[float] = param(
        [10.0, 10.0, 6.0, 0.0, 0.0],
        "1",
        vectors(WEIGHT, 5),
        "diagonal of Q in mode 00 on [x, y, theta, kappa1, kappa2].",
    )
    # R must be positive definite.
    rigid_input_weights: list[float] = param(
        [0.6, 1.4, 0.7],
        "1",
        vectors(positive(MAX_WEIGHT), 3),
        "diagonal of R on [v_x, v_y, omega].",
    )
    soft_state_weights: list[float] = param(
        [3.0, 3.0, 1.0, 0.05, 0.05], "1", vectors(WEIGHT, 5), "diagonal of Q in the soft modes."
    )
    soft_input_weights: list[float] = param(
        [1.0, 1.0], "1", vectors(positive(MAX_WEIGHT), 2), "diagonal of R on [v1, v2]."
    )
    rigid_velocity_limits: list[float] = param(
        [0.09, 0.07, 0.7],
        "m/s, m/s, rad/s",
        vector(
            positive(MAX_LINEAR_SPEED_M_S),
            positive(MAX_LINEAR_SPEED_M_S),
            positive(MAX_ANGULAR_SPEED_RAD_S),
        ),
        "|v_x|, |v_y| (m/s) and |omega| (rad/s) bounds.",
    )
    soft_velocity_limit_m_s: float = param(
        0.05,
        "m/s",
        positive(MAX_LINEAR_SPEED_M_S),
        "|v_j| bound of the LU speeds in the soft modes.",
    )
    rigid_rate_limits: list[float] = param(
        [0.5, 0.5, 5.0],
        "m/s^2, m/s^2, rad/s^2",
        vectors(positive(MAX_ACCELERATION), 3),
        "bounds on the change of [v_x, v_y, omega] per second.",
    )
    soft_rate_limit_m_s2: float = param(
        0.25, "m/s^2", positive(MAX_ACCELERATION), "bound on the change of v_j per second."
    )
    # 1 would leave the wheels no speed at all.
    wheel_speed_margin: float = param(
        0.02,
        "1",
        Bound(0.0, 0.99),
        "fraction of w_max the MPC leaves free, because the plant's wheel map changes with the "
        "curvature during a control period while the QP uses W(q_0).",
    )
    snopt_major_iterations: int = param(
        100,
        "1",
        Bound(1, MAX_SOLVER_ITERATIONS),
        "SNOPT major-iteration limit of the nonlinear variant.",
    )
    dkappa_min_per_m: float = param(
        4.0,
        "1/m",
        positive(MAX_CURVATURE_INPUT_PER_M),
        "a segment is softened when |kappa_i* - kappa_i| exceeds this.",
    )
    shape_tolerance_per_m: float = param(
        1.0,
        "1/m",
        positive(MAX_CURVATURE_INPUT_PER_M),
        "a flexible segment is solidified once its curvature error is below this (tighter than "
        "dkappa_min_per_m, so a solid segment stays settled).",
    )
    shape_stall_s: float = param(
        5.0,
        "s",
        DURATION,
        "a shaping phase that has not improved the curvature error by shape_progress_per_m for "
        "this long is over (mode 11 cannot reach every shape).",
    )
    shape_progress_per_m: float = param(
        0.2,
        "1/m",
        positive(MAX_CURVATURE_INPUT_PER_M),
        "curvature-error decrease that counts as progress.",
    )
    curvature_measurement_std_per_m: float = param(
        0.0,
        "1/m",
        non_negative(MAX_CURVATURE_INPUT_PER_M),
        "standard deviation of the curvature measurement the controllers see (the noisy twin's "
        "mocap_curvature_std_per_m, set by noise.controller_params): the supervisor and the MPC "
        "act on one curvature estimate made with it (control.estimate, "
        "systems/curvature_estimator.py); 0, the ideal measurement, takes each sample as exact.",
    )
    position_tolerance_m: float = param(
        0.018, "m", LENGTH, "the target is reached with the position within this."
    )
    angle_tolerance_rad: float = param(
        0.05, "rad", positive(math.pi), "the target is reached with the heading within this."
    )
    min_tolerance_fraction: float = param(
        0.3,
        "1",
        Bound(0.01, 1.0),
        "a VMMP plan's local arrival tolerances (control.tracking.local_tolerances) are never "
        "scaled below this share of the loose ones: the loop cannot stop arbitrarily precisely "
        "(motion-capture noise, slip). A waypoint the robot stops at (the goal, a reshape's "
        "station) gets exactly this share of the position and angle tolerances "
        "(control.tracking.stop_tolerances): the rest envelope Params.tracking is measured with "
        "it.",
    )
    min_speed_fraction: float = param(
        0.7, "1", Bound(0.01, 1.0), "nor its local speed below this share of the velocity limits."
    )
    shape_strategy: str = param(
        "auto",
        "-",
        one_of("sequential", "pipelined", "simultaneous", "auto"),
        'which segments to soften when both need shaping: "sequential" (one after the other), '
        '"pipelined" (one after the other, melting the next while the previous solidifies), '
        '"simultaneous" (both at once, mode 11), or "auto" (mode 11 when the target shape lies on '
        'the mode-11 reachable curve, else "pipelined"). See benchmarks/soften_strategy.py for the '
        "measured times.",
    )

    def validate(self, where: str = "control") -> None:
        """Raise ConfigError naming the field when a value is not usable."""
        check_bounds(self, where)
        if not self.shape_tolerance_per_m < self.dkappa_min_per_m:
            raise ConfigError(f"{where}.shape_tolerance_per_m", "must be below dkappa_min_per_m")


@parameters
@dc.dataclass
class HardwareParams:
    """The link to the real robot: the LU serial line, motion capture and the safety watchdogs."""

    serial_port: str = param(
        "/dev/ttyUSB0",
        "-",
        text(MAX_PATH_CHARS),
        'pyserial port name or URL of the radio bridge that reaches both LUs ("/dev/ttyUSB0", '
        '"COM7"; "loop://" in tests).',
    )
    # The standard serial rates up to what USB-serial bridges reach (4 Mbaud).
    baudrate: int = param(
        115200, "baud", Bound(300, 4_000_000), "serial speed; the public firmware runs at 115200."
    )
    framing: str = param(
        "legacy",
        "-",
        one_of("legacy", "checked"),
        '"legacy" (the public firmware\'s ASCII lines, no checksum) or "checked" (versioned binary '
        "frames with sequence number and CRC-32; needs firmware that speaks it).",
    )
    # The id is one byte of every frame.
    agent_id: int = param(
        1,
        "1",
        Bound(0, MAX_AGENT_ID),
        "robot id sent with every command; set it to the id flashed into the LUs.",
    )
    control_period_s: float = param(
        0.1,
        "s",
        PERIOD,
        "one command frame per period (the public code ran at 4-5 Hz; 10 Hz matches the simulated "
        "control loop and lets the firmware watchdog trip within watchdog_timeout_s + one period "
        "<= 0.3 s; a legacy frame is ~40 bytes, far below what 115200 baud carries).",
    )
    # Within the control period (validate checks the upper end against it).
    update_offset_s: float = param(
        0.001,
        "s",
        positive(1.0),
        "the interface measures at offset 0 of each period, before the controllers' updates of "
        "that instant, and sends their command this long after (in real time: as soon as they are "
        "done), so the robot acts on a measurement milliseconds old, not a period (a real-time "
        "reshape overshot its target by ~1.5 1/m with one period of latency).",
    )
    watchdog_timeout_s: float = param(
        0.2,
        "s",
        DURATION,
        "checked framing only: the firmware stops the wheels and switches the heaters off when no "
        "valid command frame arrived for this long (two periods, so one lost frame is tolerated); "
        "sent in every frame, in ms.",
    )
    link_timeout_s: float = param(
        1.0,
        "s",
        DURATION,
        "a segment temperature that has not arrived for this long means the link is lost; several "
        "telemetry periods, so one dropped line does not stop the robot.",
    )
    mocap_timeout_s: float = param(
        0.5,
        "s",
        DURATION,
        "a motion-capture estimate older than this is stale (Motive streams at 120 Hz, so this is "
        "many dropped frames but only a few control periods).",
    )
    write_timeout_s: float = param(
        0.05, "s", DURATION, "a serial write still blocked after this long counts as a lost link."
    )
    mocap_spline_samples: int = param(
        401,
        "1",
        Bound(3, MAX_SAMPLE_COUNT),
        "samples along the bridge spline per estimate, for the arc length and the curvature "
        "integrals.",
    )
    # A cubic spline needs 4 points.
    mocap_min_bridge_markers: int = param(
        4,
        "1",
        Bound(4, MAX_SAMPLE_COUNT),
        "fewer bridge markers than this give no estimate (a cubic spline needs four points).",
    )
    # A multiple of the robot's top speed; beyond 100x any jump passes.
    mocap_speed_margin: float = param(
        2.0,
        "1",
        positive(100.0),
        "an estimate whose {B} moved faster than this many times the fastest wheel rim "
        "(robot.wheel_radius_m * robot.wheel_speed_clip_rad_s) since the previous estimate, or "
        "whose heading turned faster than that speed over half a segment length, is physically "
        "impossible: MOCAP_IMPLAUSIBLE.",
    )
    mocap_jump_tolerance_m: float = param(
        0.01,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "allowance for marker noise and spline error added to the position bound (a few mm per "
        "frame in the tests' noise model).",
    )
    mocap_jump_tolerance_rad: float = param(
        0.1, "rad", non_negative(2 * math.pi), "the same allowance on the heading."
    )
    mocap_fit_iterations: int = param(
        10,
        "1",
        Bound(1, 1000),
        "Gauss-Newton iterations of the two-arc refinement at most (it starts from the spline "
        "estimate and converges in two or three).",
    )
    # Below a marker's size; NatNet positions are float32 (~0.1 um here).
    mocap_fit_tolerance_m: float = param(
        1e-9, "m", positive(0.01), "the refinement stops once no step moves a marker by more."
    )
    # NatNet rigid-body ids are 32-bit ints.
    natnet_head_body_id: int = param(
        1, "1", Bound(0, 2**31 - 1), "Motive rigid-body id of the head LU's 3-marker body."
    )
    natnet_object_body_id: int = param(
        2, "1", Bound(0, 2**31 - 1), "Motive rigid-body id of the object's 3-marker body."
    )
    natnet_bridge_markers: int = param(
        6,
        "1",
        Bound(4, MAX_SAMPLE_COUNT),
        "single markers on the bridge and tail, ordered head -> tail by the client (the authors' "
        "lab set-up: 6).",
    )

    @property
    def watchdog_timeout_ms(self) -> int:
        return int(round(self.watchdog_timeout_s * 1000.0))

    def validate(self, where: str = "hardware") -> None:
        """Raise ConfigError naming the field when a value is not usable."""
        check_bounds(self, where)
        if not self.serial_port:
            raise ConfigError(f"{where}.serial_port", "must name a port")
        # A watchdog shorter than the period it is checked at would fire between two reads.
        for name in ("link_timeout_s", "mocap_timeout_s", "watchdog_timeout_s"):
            if not getattr(self, name) > self.control_period_s:
                raise ConfigError(f"{where}.{name}", "must be longer than control_period_s")
        if not self.update_offset_s < self.control_period_s:
            raise ConfigError(f"{where}.update_offset_s", "must be shorter than control_period_s")
        if not self.write_timeout_s < self.control_period_s:
            raise ConfigError(f"{where}.write_timeout_s", "must be shorter than control_period_s")
        if not 0 < self.watchdog_timeout_ms <= 65535:
            raise ConfigError(f"{where}.watchdog_timeout_s", "must fit a u16 in ms (<= 65.535 s)")
        if self.mocap_fit_iterations < 1:
            raise ConfigError(f"{where}.mocap_fit_iterations", "must be >= 1")
        if not (math.isfinite(self.mocap_fit_tolerance_m) and self.mocap_fit_tolerance_m > 0):
            raise ConfigError(f"{where}.mocap_fit_tolerance_m", "must be > 0")
        if self.mocap_min_bridge_markers > self.natnet_bridge_markers:
            raise ConfigError(
                f"{where}.natnet_bridge_markers", "fewer than mocap_min_bridge_markers"
            )
        if self.natnet_head_body_id == self.natnet_object_body_id:
            raise ConfigError(
                f"{where}.natnet_object_body_id", "must differ from natnet_head_body_id"
            )


@parameters
@dc.dataclass
class AnimationParams:
    """The browser animation of a run (``twosr simulate --animate``, diagrams/animation.py)."""

    # Browsers draw at most ~60-120 Hz; the recording's size grows with the rate.
    frames_per_second: float = param(
        10.0,
        "Hz",
        positive(120.0),
        "the log is resampled to this rate (Hz); the robot drives a few cm/s, so 10 Hz is smooth "
        "and keeps a 3-minute run a few MB. The live view (``--meshcat``) updates the scene at "
        "this rate too.",
    )
    links_per_segment: int = param(
        10,
        "1",
        Bound(1, 100),
        "rigid links drawn along each bridge segment. A Meshcat recording can only move objects, "
        "never reshape them, so a bent segment is a chain of links.",
    )
    body_height_m: float = param(0.01, "m", LENGTH, "height of the LU and link boxes.")
    obstacle_height_m: float = param(
        0.02, "m", LENGTH, "extrusion height of the obstacles and the manipulandum."
    )
    line_lift_m: float = param(
        0.03,
        "m",
        LENGTH,
        "height of the outlines (workspace, goal, planned path); above every box and wheel, which "
        "would hide a line drawn lower.",
    )
    camera_height_m: float = param(
        1.0,
        "m",
        positive(2 * FLOOR_HALF_SIZE_M),
        "height of the top-down orthographic camera; above everything drawn.",
    )
    view_margin_m: float = param(0.05, "m", DISTANCE, "free floor shown around the workspace.")
    still_tolerance: float = param(
        1e-6,
        "m, rad, 1/m",
        non_negative(1.0),
        "largest change of any entry of q (m, rad, 1/m) that still counts as standing still; the "
        "frames inside a still stretch are not recorded, since interpolating between its two ends "
        "replays it.",
    )
    # Faster than 1000x a ten-minute run flashes by in under a second.
    motion_speed: float = param(
        1.0,
        "s/s",
        positive(1000.0),
        "simulated seconds per animation second while the robot is not in a thermal wait (1: real "
        "time).",
    )
    wait_speed: float = param(
        20.0,
        "s/s",
        positive(1000.0),
        "simulated seconds per animation second through a thermal wait (the robot standing still "
        "while a segment melts or solidifies, about a minute each): 20 shows a minute's wait in 3 "
        "s.",
    )
    wait_min_s: float = param(
        2.0,
        "s",
        DURATION,
        "shorter waits are played at motion_speed (a readout that jumps for a fraction of a second "
        "is harder to follow than the wait).",
    )
    lu_rgba: list[float] = param(
        [0.20, 0.35, 0.80, 1.0], "1", vectors(FRACTION, 4), "color [r, g, b, a] of the LU boxes."
    )
    wheel_rgba: list[float] = param(
        [0.10, 0.10, 0.10, 1.0], "1", vectors(FRACTION, 4), "color [r, g, b, a] of the wheels."
    )
    rigid_rgba: list[float] = param(
        [0.25, 0.25, 0.25, 1.0],
        "1",
        vectors(FRACTION, 4),
        "color [r, g, b, a] of the bridge links while their segment is physically rigid.",
    )
    soft_rgba: list[float] = param(
        [0.95, 0.45, 0.10, 1.0],
        "1",
        vectors(FRACTION, 4),
        "color [r, g, b, a] of the bridge links while their segment is flexible.",
    )
    obstacle_rgba: list[float] = param(
        [0.55, 0.55, 0.55, 1.0], "1", vectors(FRACTION, 4), "color [r, g, b, a] of the obstacles."
    )
    manipulandum_rgba: list[float] = param(
        [0.90, 0.70, 0.20, 1.0],
        "1",
        vectors(FRACTION, 4),
        "color [r, g, b, a] of the manipulandum.",
    )
    goal_rgba: list[float] = param(
        [0.85, 0.10, 0.10, 1.0],
        "1",
        vectors(FRACTION, 4),
        "color [r, g, b, a] of the goal's outline.",
    )
    workspace_rgba: list[float] = param(
        [0.0, 0.0, 0.0, 1.0],
        "1",
        vectors(FRACTION, 4),
        "color [r, g, b, a] of the workspace's outline.",
    )
    plan_rgba: list[float] = param(
        [0.10, 0.60, 0.20, 1.0],
        "1",
        vectors(FRACTION, 4),
        "color [r, g, b, a] of the planned path.",
    )

    def validate(self, where: str = "animation") -> None:
        """Raise ConfigError naming the field when a value is not usable."""
        check_bounds(self, where)
        if not self.line_lift_m > max(self.body_height_m, self.obstacle_height_m):
            raise ConfigError(
                f"{where}.line_lift_m", "must be above body_height_m and obstacle_height_m"
            )
        if not self.camera_height_m > self.line_lift_m:
            raise ConfigError(f"{where}.camera_height_m", "must be above line_lift_m")


@parameters
@dc.dataclass
class ObjectParams:
    """The manipulandum as a rigid body on three low-friction casters, and its contact model.

    The object is a free planar body (x, y, yaw) in a discrete Drake MultibodyPlant; its
    outline (the scenario's ``manipulandum.outline``) is extruded to ``height_m``. Mass is not
    recorded in the experiments (a few hundred grams is plausible for a 3D-printed part on
    casters); inertia follows from the mass spread uniformly over the outline.
    """

    mass_kg: float = param(0.3, "kg", positive(MAX_OBJECT_MASS_KG), "object mass.")
    height_m: float = param(
        0.03, "m", LENGTH, "extrusion height of the outline (and of the contact slab)."
    )
    caster_drag_n_s_per_m: float = param(
        2.5,
        "1/m",
        non_negative(MAX_DRAG_N_S_PER_M),
        "viscous drag of the casters against translation. Default: a rolling resistance of 5 % of "
        "the weight (0.15 N for 0.3 kg) at the transport speed 0.06 m/s. The Monte-Carlo spread "
        "varies this.",
    )
    caster_radius_m: float = param(
        0.07,
        "m",
        LENGTH,
        "distance of the casters from the object's origin; the rotational drag is "
        "caster_drag_n_s_per_m * caster_radius_m^2.",
    )
    robot_friction: float = param(
        0.3,
        "1",
        non_negative(MAX_FRICTION),
        "Coulomb friction coefficient between the bridge/LUs and the object.",
    )
    obstacle_friction: float = param(
        0.3,
        "1",
        non_negative(MAX_FRICTION),
        "Coulomb friction coefficient between the object and obstacles.",
    )
    contact_stiffness_n_per_m: float = param(
        2.0e4,
        "1/m",
        positive(MAX_CONTACT_STIFFNESS_N_PER_M),
        "point-contact stiffness of every collision geometry.",
    )
    contact_relaxation_time_s: float = param(
        0.005, "s", positive(1.0), "SAP's dissipation time scale of the point contacts."
    )
    time_step_s: float = param(
        0.005,
        "s",
        Bound(MIN_PLANT_TIME_STEP_S, MAX_PERIOD_S),
        "time step of the discrete MultibodyPlant (Drake's SAP contact solver).",
    )
    update_period_s: float = param(
        0.1,
        "s",
        PERIOD,
        "period at which the contact system reads the robot's configuration and advances the plant "
        "over the period just ended (several plant steps), the robot's bodies moving uniformly "
        "from the last configuration to the new one. The controllers' period: the wheel command is "
        "constant over it.",
    )
    # The robot's bodies only have to outweigh the object by far (the robot is kinematic).
    robot_body_mass_kg: float = param(
        1000.0,
        "kg",
        positive(1e6),
        "mass of each robot collision body. The robot is kinematic (its motion comes from the "
        "hybrid-kinematic plant, contact does not change it); bodies thousands of times heavier "
        "than the object move as commanded to within the mass ratio over one update period, and "
        "they are put back on the robot's configuration at every update.",
    )
    robot_height_m: float = param(
        0.04,
        "m",
        LENGTH,
        "height of the robot's collision boxes (LUs, wheels, bridge links); they span the object's "
        "slab so contact normals lie in the floor plane.",
    )
    bridge_links_per_segment: int = param(
        6,
        "1",
        Bound(1, 100),
        "short boxes along each segment's arc in the collision model (and one along each "
        "connector).",
    )
    wake_margin_m: float = param(
        0.01,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "the plant is only stepped while the object moves, or while the robot moves with its "
        "middle within the object's bounding radius plus the robot's reach plus this; otherwise "
        "the step would return the same state.",
    )
    rest_speed_m_s: float = param(
        1e-4,
        "m/s",
        non_negative(MAX_LINEAR_SPEED_M_S),
        "the object counts as at rest below this speed (m/s, and rad/s for the yaw rate); at rest, "
        "with no robot body near it moving faster, its velocity is set to zero and the plant is "
        "not stepped (with the default drag a released object's speed falls by e every m / c = "
        "0.12 s, so it comes to rest within about a second).",
    )

    def validate(self, where: str = "object") -> None:
        check_bounds(self, where)
        for name in ("robot_friction", "obstacle_friction"):
            # Drake's combination rule reaches at most twice the object's own coefficient
            # (contact_model.OBJECT_MATERIAL_FRICTION = 1), and only approaches it.
            if not getattr(self, name) < 2.0:
                raise ConfigError(f"{where}.{name}", "must be < 2")
        steps = self.update_period_s / self.time_step_s
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ConfigError(f"{where}.update_period_s", "must be a whole number of time_step_s")
        if not self.robot_height_m > self.height_m:
            raise ConfigError(
                f"{where}.robot_height_m",
                "must exceed height_m (the robot's boxes span the object's slab)",
            )


@parameters
@dc.dataclass
class GraspParams:
    """Full-body grasp planning (paper 5.2, grasp_transport spec)."""

    fourier_order: int = param(
        10,
        "1",
        Bound(1, MAX_FOURIER_ORDER),
        "order of the elliptic Fourier descriptors that smooth the outline.",
    )
    grasp_point_samples: int = param(
        200,
        "1",
        Bound(8, MAX_SAMPLE_COUNT),
        "samples of the contour parameter searched for the grasp point.",
    )
    arc_curvature_samples: int = param(
        21,
        "1",
        Bound(2, MAX_SAMPLE_COUNT),
        "samples of the mean curvature over one segment length.",
    )
    curvature_relaxation_per_m: float = param(
        3.0,
        "1/m",
        non_negative(MAX_CURVATURE_INPUT_PER_M),
        "each segment's target curvature is moved this much toward zero from the contour's mean "
        "curvature (the bridge wraps loosely).",
    )
    final_contact_offset_m: float = param(
        0.012,
        "m",
        LENGTH,
        "distance of the final-contact, pre-grasp and approach poses out from the grasp point "
        "along the push direction.",
    )
    pregrasp_offset_m: float = param(
        0.032,
        "m",
        LENGTH,
        "distance of the final-contact, pre-grasp and approach poses out from the grasp point "
        "along the push direction.",
    )
    approach_offset_m: float = param(
        0.052,
        "m",
        LENGTH,
        "distance of the final-contact, pre-grasp and approach poses out from the grasp point "
        "along the push direction.",
    )
    tangent_offset_m: float = param(
        -0.005,
        "m",
        symmetric(MAX_ROBOT_DIMENSION_M),
        "shift of the three poses along the contour tangent.",
    )
    final_contact_tolerance_m: float = param(
        0.003,
        "m",
        LENGTH,
        "the final-contact phase ends when the robot is within this of the final-contact position "
        "(or the bridge touches the object first); the general position tolerance (0.018 m) is "
        "nearly the whole 0.02 m of this move.",
    )
    contact_force_threshold_n: float = param(
        0.05, "N", positive(MAX_FORCE_N), "a robot-on-object force above this counts as touching."
    )
    reshape_clearance_m: float = param(
        0.01,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "the swept footprint of the bend from the straight approach shape to the grasp shape keeps "
        "this far from the object, the obstacles and the walls (the traverse ends within the "
        "controller's position tolerance of the approach pose, measured 5 mm; "
        "diagrams/grasp_rollout.py).",
    )
    # Both the backoff's offsets and the collision checks of the move to pre-grasp are
    # spaced by it: a 1e-12 m step allocated 29 GiB of poses.
    approach_backoff_step_m: float = param(
        0.01,
        "m",
        SPACING,
        "where the bend at the approach pose would come closer than reshape_clearance_m, the "
        "approach pose backs off along the push direction in steps of this...",
    )
    approach_max_offset_m: float = param(
        0.3, "m", LENGTH, "...up to this offset from the grasp point; beyond, GraspError."
    )

    def validate(self, where: str = "grasp") -> None:
        check_bounds(self, where)
        if not self.final_contact_offset_m < self.pregrasp_offset_m < self.approach_offset_m:
            raise ConfigError(
                f"{where}.pregrasp_offset_m",
                "needs final_contact_offset_m < pregrasp_offset_m < approach_offset_m",
            )
        if self.approach_max_offset_m < self.approach_offset_m:
            raise ConfigError(
                f"{where}.approach_max_offset_m", "needs approach_offset_m <= approach_max_offset_m"
            )
        backoffs = (
            self.approach_max_offset_m - self.approach_offset_m
        ) / self.approach_backoff_step_m
        if backoffs > MAX_APPROACH_BACKOFFS:
            raise ConfigError(
                f"{where}.approach_backoff_step_m",
                f"steps approach_offset_m..approach_max_offset_m ({self.approach_offset_m:g}.."
                f"{self.approach_max_offset_m:g} m) in {backoffs:.3g} offsets; at most "
                f"{MAX_APPROACH_BACKOFFS}: use a larger step",
            )


@parameters
@dc.dataclass
class TransportParams:
    """Object transport along a cubic Bezier path with the object-frame MPC (paper 5.3)."""

    path_samples: int = param(
        100, "1", Bound(3, MAX_SAMPLE_COUNT), "points of the sampled reference path."
    )
    horizon_steps: int = param(20, "1", Bound(1, MAX_HORIZON_STEPS), "MPC horizon N.")
    # The spec's dt = 0.01 s, Q_yaw = 0 and R_yaw = 0.001 are the authors' (a faster loop). Here
    # the command is held over control_period_s, so the model steps at that period (a 2 s
    # horizon); the object's yaw is tracked (the pushing grasp slides when the robot turns
    # off the path heading) and its yaw-rate correction is dearer (a fast turn pulls the bridge
    # off the object). Chosen on twosr_drake.task_cases.TUNING_SEEDS[:12] (benchmarks/
    # grasp_family.py): tracking-error worst mean / max 8.5 / 22.5 mm -> 3.4 / 14.6 mm.
    horizon_dt_s: float = param(0.1, "s", PERIOD, "MPC step dt.")
    control_period_s: float = param(
        0.1,
        "s",
        PERIOD,
        "period of the MPC solve (the command is held in between); the controllers' period, so the "
        "simulation has no extra event times.",
    )
    lookahead_m: float = param(
        0.04,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "the reference point sits this far along the path past the object's projection onto it.",
    )
    state_weights: list[float] = param(
        [10.0, 10.0, 1.0], "1", vectors(WEIGHT, 3), "Q on the error [x, y, yaw]."
    )
    terminal_weights: list[float] = param(
        [10.0, 10.0, 1.0], "1", vectors(WEIGHT, 3), "Q_f on the last error."
    )
    # R must be positive definite.
    input_weights: list[float] = param(
        [10000.0, 1.05, 0.1],
        "1",
        vectors(positive(MAX_WEIGHT), 3),
        "R on u = [heading-speed correction, lateral speed, yaw rate].",
    )
    rate_weights: list[float] = param(
        [5.0, 0.01, 0.001],
        "1",
        vectors(WEIGHT, 3),
        "R_d on the change of u between steps (and from the last command).",
    )
    goal_tolerance_m: float = param(
        0.018, "m", LENGTH, "transport ends when the object is within this of the path end."
    )

    def validate(self, where: str = "transport") -> None:
        check_bounds(self, where)


@parameters
@dc.dataclass
class TrackingEnvelopeParams:
    """The closed loop's measured tracking envelope: how far the driven robot strays from its
    VMMP plan (the planning margin is built on it, ``twosr_drake.planning.margin``).

    Measured by ``benchmarks/tracking_envelope.py`` (the statistic: the MAX over every run,
    nominal and on the measured noisy twin ``noise: {preset: measured}``, of generated
    real-kind fields, tight fields and bent goals on an open floor, TUNING_SEEDS; the figures
    and the command are in benchmarks/README.md). Errors of the true configuration:
    """

    # Measured on TUNING seeds 1000-1002 (6 real-kind fields, 3 bent goals, a tight channel,
    # hairpin and bay; each nominal and noisy; benchmarks/README.md), max rounded up, with the
    # robot stopping at min_tolerance_fraction of the tolerances where it stands
    # (control.tracking.stops). At rest: measured 4.8 mm / 0.0143 rad, below the stop
    # tolerances (5.4 mm / 0.015 rad), so those: the robot may stop anywhere inside them.
    # (Measured at the tolerance circle the moving robot entered, the rest figures were that
    # circle, 15.4 mm; the shape errors were 1.43 1/m with mode 11 leaving a segment up to
    # dkappa_min off, now the noisy twin's curvature noise on the shape tolerance.)
    position_moving_m: float = param(
        0.0053,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "distance of {B} from the planned leg (the segment between two waypoints) while the rigid "
        "robot drives it.",
    )
    heading_moving_rad: float = param(
        0.064,
        "rad",
        non_negative(math.pi),
        "heading error against the leg's heading interpolated at {B}'s projection onto it, while "
        "driving.",
    )
    curvature_moving_per_m: float = param(
        1.24,
        "1/m",
        non_negative(MAX_CURVATURE_INPUT_PER_M),
        "largest curvature error against the leg's shape while driving.",
    )
    position_rest_m: float = param(
        0.0054,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "distance of {B} from a waypoint the robot stands at (control.tracking.stops: arrival "
        "there, a reshape's start, the run's end).",
    )
    heading_rest_rad: float = param(0.015, "rad", non_negative(math.pi), "heading error there.")
    curvature_rest_per_m: float = param(
        1.24, "1/m", non_negative(MAX_CURVATURE_INPUT_PER_M), "largest curvature error there."
    )

    def validate(self, where: str = "tracking") -> None:
        check_bounds(self, where)


@parameters
@dc.dataclass
class CalibrationParams:
    """What ``twosr calibrate`` measured on one robot, beside the values it fitted in place
    (``thermal.segments``, ``robot.efficiency``): None where it was not measured.

    The noisy twin (``twosr_drake.noise``) of a calibrated robot (``runs`` not empty) takes
    these figures where the scenario's ``noise:`` leaves a field to its preset.
    """

    # Gains as ActuatorEfficiency's (achieved never exceeds commanded); the scatter as the
    # noisy twin's (NoiseParams).
    runs: list[str] = param(
        [],
        "-",
        ListBound(item=text(MAX_PATH_CHARS), max_items=MAX_CALIBRATION_RUNS),
        "the ``twosr run`` folders the calibration was fitted to (empty: not calibrated).",
    )
    rigid_gains: list[float | None] = param(
        [None] * 3,
        "1",
        vectors(positive(1.0), 3),
        "measured gains on [v_x, v_y, omega] (None: the input was not exercised).",
    )
    soft_gains: list[float | None] = param(
        [None] * 2, "1", vectors(positive(1.0), 2), "measured gains on [v1, v2]."
    )
    mocap_position_std_m: float | None = param(
        None,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "measured scatter of the motion-capture x and y.",
    )
    mocap_heading_std_rad: float | None = param(
        None, "rad", non_negative(math.pi), "measured scatter of theta."
    )
    mocap_curvature_std_per_m: float | None = param(
        None,
        "1/m",
        non_negative(MAX_CURVATURE_INPUT_PER_M),
        "measured scatter of kappa1 and kappa2.",
    )

    def validate(self, where: str = "calibration") -> None:
        check_bounds(self, where)


@parameters
@dc.dataclass
class Params:
    """All parameters of the project, one section per room."""

    robot: RobotParams = section(RobotParams, "geometry, wheels and limits.")
    planning: PlanningParams = section(PlanningParams, "VMMP planner settings.")
    thermal: ThermalParams = section(ThermalParams, "heaters, alloy and thermistors of the bridge.")
    fsm: StiffnessFSMParams = section(StiffnessFSMParams, "the stiffness finite-state machine.")
    hardware: HardwareParams = section(
        HardwareParams, "the link to the real robot and its safety watchdogs."
    )
    control: ControlParams = section(
        ControlParams, "the mode-switched MPC and the Motion & Morphology supervisor."
    )
    animation: AnimationParams = section(AnimationParams, "the browser animation of a run.")
    object: ObjectParams = section(ObjectParams, "the manipulandum's body and contact model.")
    grasp: GraspParams = section(GraspParams, "full-body grasp planning.")
    transport: TransportParams = section(TransportParams, "object transport control.")
    tracking: TrackingEnvelopeParams = section(
        TrackingEnvelopeParams, "the closed loop's measured tracking envelope."
    )
    calibration: CalibrationParams = section(
        CalibrationParams, "what ``twosr calibrate`` measured on this robot (empty by default)."
    )

    def validate(self) -> None:
        self.robot.validate("robot")
        self.planning.validate("planning")
        self.thermal.validate("thermal")
        self.fsm.validate("fsm")
        self.hardware.validate("hardware")
        self.control.validate("control")
        self.animation.validate("animation")
        self.object.validate("object")
        self.grasp.validate("grasp")
        self.transport.validate("transport")
        self.tracking.validate("tracking")
        if not self.animation.line_lift_m > self.robot.wheel_diameter_m:
            # The wheels stand on the floor, 2 r_w tall: an outline below would be hidden.
            raise ConfigError(
                "animation.line_lift_m", "must be above the wheels (robot.wheel_radius_m x 2)"
            )
        self.calibration.validate("calibration")
        if not self.planning.source.settle_s > 2 * self.control.control_period_s:
            raise ConfigError(
                "planning.source.settle_s",
                "must exceed two control periods (control.control_period_s)",
            )


def load_params(
    filename: str | Path | None = None, *, data: str | None = None, defaults: Params | None = None
) -> Params:
    """Load parameters from a YAML file and/or an inline YAML string on top of defaults.

    Raises ConfigError naming the file, the field and the reason.
    """
    from twosr_drake.yaml_io import load_typed

    result = defaults if defaults is not None else Params()
    if filename is not None:
        result = load_typed(Params, filename=filename, defaults=result)
    if data is not None:
        result = load_typed(Params, data=data, defaults=result)
    try:
        result.validate()
    except ConfigError as e:
        raise e.with_source(str(filename) if filename is not None else "<inline>") from None
    return result
