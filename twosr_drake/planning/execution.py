"""Footprints and reshapes of the execution stage (twosr_drake.planning.modegraph).

The clearance of many footprints at once (footprint_clearances: geometry.footprint_corners
through shapely 2 array functions against an STRtree of the obstacles), the configurations a
reshape in place passes through as the supervisor and the soft MPC make it (reshape_configurations,
end_fixed_configuration; from one waypoint to the next, waypoint_move_configurations), and
which curvature changes the supervisor makes at all
(needs_reshape, supervised_shape: a segment within dkappa_min of its target is left alone).
"""

from __future__ import annotations

import numpy as np
import shapely

from twosr_drake.control.supervisor import Supervisor
from twosr_drake.geometry import (
    SIGMA,
    body_travel_scales,
    footprint_corners,
    interpolate_configurations,
    segment_end,
    segment_ends,
)
from twosr_drake.params import Params


def footprint_clearances(
    configurations, obstacles, workspace, params: Params, cap_m: float | None = None
) -> np.ndarray:
    """Distance (m) of each configuration's footprint to the nearest obstacle or wall.

    Vectorized over the configurations (shapely 2 array functions on geometry.footprint_corners, 20x
    faster than one robot_geometry footprint each). The bridge counts as its centreline
    buffered with round ends, which contains the footprint's flat-ended bridge, so the value
    is a lower bound of the footprint's distance, below it by under 1 mm (0.9 mm at most on
    500 random configurations near boxes and walls); the LU squares and wheel rectangles are
    exact. The walls are the box ``workspace``: a convex room, so the smallest distance of a
    part to a wall is at one of its vertices.

    Args:
        configurations: (n, 5) configurations.
        obstacles: shapely polygons, un-inflated, or one (prepared) geometry, or None; with
            cap_m a shapely STRtree of the polygons.
        workspace: (x_min, y_min, x_max, y_max) of the walls.
        cap_m: when given, distances are exact up to cap_m and cap_m beyond it: only the
            obstacles within cap_m of a part (an STRtree query) are measured, which keeps the
            cost per footprint flat in the number of obstacles.

    Returns:
        (n,) distances, 0 for a footprint that touches or crosses an obstacle or a wall.
    """
    robot = params.robot
    corners, centreline = footprint_corners(configurations, robot)
    half_w = robot.bridge_width_m / 2.0
    x0, y0, x1, y1 = workspace

    def wall(points):
        return np.minimum.reduce(
            [points[..., 0] - x0, x1 - points[..., 0], points[..., 1] - y0, y1 - points[..., 1]]
        )

    clearance = np.minimum(wall(corners).min(axis=(1, 2)), wall(centreline).min(axis=1) - half_w)
    if cap_m is not None:
        clearance = np.minimum(clearance, cap_m)
        if obstacles is None:
            return np.maximum(clearance, 0.0)
        quads = corners.shape[0] * corners.shape[1]
        parts = np.concatenate(
            [shapely.polygons(corners.reshape(-1, 4, 2)), shapely.linestrings(centreline)]
        )
        near_part, near_obstacle = obstacles.query(
            parts, predicate="dwithin", distance=cap_m + half_w
        )
        d = np.full(len(parts), cap_m + half_w)
        np.minimum.at(
            d, near_part, shapely.distance(parts[near_part], obstacles.geometries[near_obstacle])
        )
        d[:quads] = np.minimum(d[:quads], cap_m)
        return np.maximum(
            np.minimum.reduce(
                [clearance, d[:quads].reshape(corners.shape[:2]).min(axis=1), d[quads:] - half_w]
            ),
            0.0,
        )
    union = obstacles
    if isinstance(obstacles, (list, tuple)):
        union = shapely.union_all(obstacles) if obstacles else None
    if union is not None and not union.is_empty:
        quads = corners.shape[0] * corners.shape[1]
        parts = np.concatenate(
            [shapely.polygons(corners.reshape(-1, 4, 2)), shapely.linestrings(centreline)]
        )
        d = shapely.distance(parts, union)
        clearance = np.minimum.reduce(
            [clearance, d[:quads].reshape(corners.shape[:2]).min(axis=1), d[quads:] - half_w]
        )
    return np.maximum(clearance, 0.0)


def end_fixed_configuration(q, segment: int, shape_new, params: Params) -> np.ndarray:
    """q reshaped to shape_new = (kappa1, kappa2) with segment's LU end held still.

    The soft-mode inputs that swing the body bend this way (twosr_drake.kinematics: the far
    LU drags {B} around the still one; in mode 11 both curvatures change so), so {B} and the
    rest of the body swing about the end E_j.
    """
    q = np.asarray(q, dtype=float)
    end, heading = segment_end(q, segment, params.robot)
    moved = q.copy()
    moved[3:5] = shape_new
    moved[2] = heading - SIGMA[segment - 1] * moved[2 + segment] * params.robot.segment_length_m
    moved[:2] = 0.0
    moved[:2] = end - segment_end(moved, segment, params.robot)[0]
    return moved


def end_fixed_configurations(q, segment: int, shapes_new, params: Params) -> np.ndarray:
    """end_fixed_configuration of many configurations (n, 5) and new shapes (n, 2) at once."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    length = params.robot.segment_length_m
    end, heading = segment_ends(q, segment, length)
    moved = q.copy()
    moved[:, 3:5] = shapes_new
    moved[:, 2] = heading - SIGMA[segment - 1] * moved[:, 2 + segment] * length
    moved[:, :2] = 0.0
    moved[:, :2] = end - segment_ends(moved, segment, length)[0]
    return moved


def mode11_configurations(q, shapes, params: Params) -> np.ndarray:
    """(n, 5) the robot at q bent through shapes (n, 2) in turn with both segments soft, as
    mode 11 bends it, and the heading held.

    In mode 11 the rigid columns of J are zero (twosr_drake.kinematics.jacobian): v1 bends
    with the tail LU's end still, v2 with the head's, and each changes both curvatures, so the
    soft MPC chooses only how a bend is split between them. {B} still is not among the
    choices; the two end-fixed bends turn {B} oppositely (+L dkappa1 about the head end,
    -L dkappa2 about the tail's), and the split that holds the heading (the MPC's heading
    weight) does a share dkappa2 / (dkappa1 + dkappa2) of each step about the head end and the
    rest about the tail's: {B} moves across its heading by about the chain's sagitta (34 mm
    at 11.8 1/m from straight in a closed-loop run, to 0.2 mm of this model)."""
    c = np.asarray(q, dtype=float).copy()
    out = []
    for shape in np.atleast_2d(np.asarray(shapes, dtype=float)):
        dk = shape - c[3:5]
        total = dk[0] + dk[1]
        head = float(np.clip(dk[1] / total, 0.0, 1.0)) if total != 0.0 else 0.5
        c = end_fixed_configuration(c, 1, c[3:5] + head * dk, params)
        c = end_fixed_configuration(c, 2, shape, params)
        out.append(c)
    return np.array(out)


def reshape_configurations(pose, shape_from, shape_to, params: Params) -> np.ndarray:
    """Configurations the robot may pass through when it reshapes at ``pose``.

    The order is the supervisor's (twosr_drake.control.supervisor): the segments it softens
    first (the one with the larger error, or both in mode 11, checked along the straight line
    in curvature) reach their target, then the rest, in steps so small that no body point
    moves more than planning.execution.check_step_m between two (geometry.body_travel_scales: the
    whole swing is checked, not only its end shapes). A soft segment is bent by two inputs, one with {B} still and one
    swinging {B} about that segment's LU end; the soft MPC holds {B} only as well as its pose
    weights let it, so each step is checked with {B} still and with the last
    planning.execution.reshape_swing fraction of the bend done by a swing about either LU end (about
    the end of a segment that does not bend, the swing is no motion). Both segments bent
    together (mode 11) cannot hold {B} still: there the heading-held bend of
    mode11_configurations takes {B}'s place, with the same swings from it, and then the rigid
    drive back to the pose in the new shape (tight_hairpin_1014 touched its pocket's wall 34 mm
    off its station, in mid-bend, when {B} still was checked).
    """
    step = params.planning.execution.check_step_m / body_travel_scales(params.robot)[3]
    swing = params.planning.execution.reshape_swing
    a = np.asarray(shape_from, dtype=float)
    b = np.asarray(shape_to, dtype=float)
    pose = np.asarray(pose, dtype=float)[:3]
    first = Supervisor(params.robot, params.control).segments_to_soften(
        np.r_[pose, a], np.r_[pose, b]
    )
    corner = np.where(first > 0.5, b, a)
    out = []
    for start, end in ((a, corner), (corner, b)):
        n = int(np.ceil(np.abs(end - start).max() / step))
        if n == 0:
            continue
        shapes = start + np.outer(np.arange(1, n + 1) / n, end - start)
        if np.all(first > 0.5):
            # Mode 11: {B} cannot stay; the heading-held bend (mode11_configurations), its
            # last `swing` about either end, and the rigid drive back to the pose after it.
            held = mode11_configurations(np.r_[pose, start], shapes, params)
            # Step i's swing starts from the held bend's (1 - swing) i-th step.
            early = np.vstack([np.r_[pose, start], held])[
                np.floor((1.0 - swing) * np.arange(1, n + 1)).astype(int)
            ]
            back = interpolate_configurations(
                np.vstack([held[-1], np.r_[pose, end]]),
                params.robot,
                params.planning.execution.check_step_m,
            )
            out.append(
                np.stack(
                    [
                        held,
                        end_fixed_configurations(early, 1, shapes, params),
                        end_fixed_configurations(early, 2, shapes, params),
                    ],
                    axis=1,
                ).reshape(-1, 5)
            )
            out.append(back[1:])
            continue
        still = np.column_stack([np.tile(pose, (n, 1)), start + (1.0 - swing) * (shapes - start)])
        # Per step: {B} still, then the swings about either end (the order of the loop this
        # replaced, so the configurations are the same ones in the same order).
        out.append(
            np.stack(
                [
                    np.column_stack([np.tile(pose, (n, 1)), shapes]),
                    end_fixed_configurations(still, 1, shapes, params),
                    end_fixed_configurations(still, 2, shapes, params),
                ],
                axis=1,
            ).reshape(-1, 5)
        )
    if not out:
        return np.r_[pose, b][None]
    return np.vstack(out)


def waypoint_move_configurations(q_from, q_to, params: Params) -> np.ndarray:
    """Configurations the robot passes through from waypoint q_from to waypoint q_to.

    A reshape (needs_reshape) at q_to's pose: reshape_configurations, its swings included. A
    rigid move: the straight interpolation the rigid MPC makes between the two waypoints,
    sampled so that no body point moves more than planning.execution.check_step_m between two
    samples (geometry.interpolate_configurations). q_from is the first row, q_to the last.
    """
    q_from = np.asarray(q_from, dtype=float)
    q_to = np.asarray(q_to, dtype=float)
    if needs_reshape(q_from[3:5], q_to[3:5], params):
        return np.vstack(
            [q_from, reshape_configurations(q_to[:3], q_from[3:5], q_to[3:5], params), q_to]
        )
    return interpolate_configurations(
        np.vstack([q_from, q_to]), params.robot, params.planning.execution.check_step_m
    )


def needs_reshape(shape_from, shape_to, params: Params) -> bool:
    """True when the supervisor would reshape: some segment differs by more than dkappa_min."""
    return bool(
        np.abs(np.asarray(shape_to) - np.asarray(shape_from)).max()
        > params.control.dkappa_min_per_m
    )


def supervised_shape(shape_from, shape_to, params: Params) -> np.ndarray:
    """The shape the supervisor leaves when asked for shape_to from shape_from.

    It reshapes only the segments whose error exceeds dkappa_min (and then to within its
    shape tolerance); the others keep their curvature.
    """
    shape_from = np.asarray(shape_from, dtype=float)
    shape_to = np.asarray(shape_to, dtype=float)
    return np.where(
        np.abs(shape_to - shape_from) > params.control.dkappa_min_per_m, shape_to, shape_from
    )
