"""How a 2SR run is drawn in Drake's Meshcat: the one home of the scene's geometry.

Both the offline animation (``diagrams/animation.py``, a recording played in a browser) and
the live view (``systems/meshcat_live_view.py``, a LeafSystem publishing while the run goes)
draw through these functions, so the two show the same scene:

- the workspace outline, the obstacles and the manipulandum as extruded polygon meshes, the
  goal footprint as an outline (``draw_static``), and the plan (``draw_plan``);
- the robot (``draw_robot``): two LU boxes with their connectors and wheels, and each bridge
  segment as a chain of short rigid links. Meshcat can move objects but never reshape them,
  so a segment's changing curvature is shown by moving its links onto the exact arc
  (``pose_robot``), and its physical stiffness by showing either a rigid- or a soft-coloured
  box on each link (``show_stiffness``).

Polygons are triangle meshes (TriangleSurfaceMesh) rather than boxes: scenario obstacles are
any simple polygons (rotated quadrilaterals in the heart scenarios), and one mesh draws all of
them, rectangles included, without a special case.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from pydrake.geometry import Box, Cylinder, Meshcat, Rgba, SurfaceTriangle, TriangleSurfaceMesh
from pydrake.math import RigidTransform, RotationMatrix
from shapely.geometry import Polygon

from twosr_drake.geometry import SIGMA, robot_geometry, segment_point
from twosr_drake.params import AnimationParams, RobotParams
from twosr_drake.scenario import Scenario
from twosr_drake.scenario_view import ScenarioView, view_of

ROOT = "/twosr"
"""Meshcat path under which everything of the scene is drawn."""

LU_PATHS = (f"{ROOT}/robot/head_lu", f"{ROOT}/robot/tail_lu")
"""Posed paths of the head (LU1) and tail (LU2); their box, connector and wheels are children."""

WHEEL_NAMES = (("w1", "w2"), ("w1", "w2"))
"""Child names of each LU's wheels, in the order of RobotParams.head_wheels_m / tail_wheels_m."""

OBJECT_PATH = f"{ROOT}/object"
"""Meshcat path of a moving manipulandum, drawn in its own frame and posed per frame."""

PLAN_PATH = f"{ROOT}/plan"
"""Meshcat path of the planned path: the VMMP waypoints' body-frame polyline and, for a grasp
task, the transport reference."""

COLORINGS = ("rigid", "soft")
"""Child boxes of every link; exactly one is visible, per the segment's physical stiffness."""


def link_path(segment: int, link: int) -> str:
    """Meshcat path of link ``link`` (0 nearest {B}) of bridge segment 1 or 2."""
    return f"{ROOT}/robot/segment{segment}/link{link:02d}"


def wheel_paths() -> list[str]:
    """Meshcat paths of the four wheels [head w1, head w2, tail w1, tail w2]."""
    return [f"{lu}/{name}" for lu, names in zip(LU_PATHS, WHEEL_NAMES) for name in names]


def link_poses(q, segment: int, robot: RobotParams, links: int) -> np.ndarray:
    """Planar poses [x (m), y (m), yaw (rad)] of the links of one segment, shape (links, 3).

    Link i covers arc lengths [i, i + 1] L / links from {B}; its centre is the arc point at
    the middle of that span and its x axis the arc tangent there, theta + sigma kappa s.
    """
    s = (np.arange(links) + 0.5) * robot.segment_length_m / links
    centres = segment_point(q, segment, s, robot)
    yaw = q[2] + SIGMA[segment - 1] * q[2 + segment] * s
    return np.column_stack([centres, yaw])


def planar_transform(x: float, y: float, yaw: float, z: float) -> RigidTransform:
    """The pose at (x, y, z) turned by yaw about the vertical."""
    return RigidTransform(RotationMatrix.MakeZRotation(yaw), [x, y, z])


def _rgba(values) -> Rgba:
    return Rgba(*values)


def extruded_polygon_mesh(polygon: Polygon, height_m: float) -> TriangleSurfaceMesh:
    """A prism over a simple polygon from z = 0 to height_m: both caps and the side walls.

    The caps come from shapely's constrained Delaunay triangulation, which stays inside
    non-convex outlines.
    """
    ring = np.asarray(polygon.exterior.coords)[:-1]
    n = len(ring)
    index = {tuple(p): i for i, p in enumerate(ring)}
    vertices = [np.array([x, y, z]) for z in (0.0, height_m) for x, y in ring]
    triangles = []
    for tri in shapely.constrained_delaunay_triangles(polygon).geoms:
        a, b, c = (index[tuple(p)] for p in np.asarray(tri.exterior.coords)[:3])
        # Wind each cap triangle counter-clockwise seen from above, so its normal points up.
        (ux, uy), (vx, vy) = ring[b] - ring[a], ring[c] - ring[a]
        if ux * vy - uy * vx < 0:
            b, c = c, b
        triangles += [SurfaceTriangle(a + n, b + n, c + n), SurfaceTriangle(a, c, b)]
    for i in range(n):
        j = (i + 1) % n
        triangles += [SurfaceTriangle(i, j, j + n), SurfaceTriangle(i, j + n, i + n)]
    return TriangleSurfaceMesh(triangles, vertices)


def _outline(meshcat: Meshcat, path: str, xy: np.ndarray, z: float, rgba) -> None:
    points = np.vstack([np.asarray(xy, dtype=float).T, np.full(len(xy), z)])
    meshcat.SetLine(path, points, rgba=_rgba(rgba))


def draw_static(
    meshcat: Meshcat,
    scenario: Scenario | ScenarioView,
    view: AnimationParams,
    moving_object: bool = False,
) -> None:
    """Workspace outline, obstacles, manipulandum and the goal footprint (not animated; a
    moving object is drawn in its own frame at OBJECT_PATH, posed by ``pose_object``) of a
    scenario or its view (twosr_drake.scenario_view)."""
    scene = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    x_min, y_min, x_max, y_max = scene.workspace_bounds
    corners = [(x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max), (x_min, y_min)]
    _outline(meshcat, f"{ROOT}/workspace", np.array(corners), view.line_lift_m, view.workspace_rgba)
    for i, polygon in enumerate(scene.obstacles):
        meshcat.SetObject(
            f"{ROOT}/obstacles/{i}",
            extruded_polygon_mesh(polygon, view.obstacle_height_m),
            _rgba(view.obstacle_rgba),
        )
    manipulandum = scene.object_polygon
    if scene.object_outline is not None and scene.object_pose is not None and moving_object:
        meshcat.SetObject(
            OBJECT_PATH,
            extruded_polygon_mesh(Polygon(scene.object_outline), view.obstacle_height_m),
            _rgba(view.manipulandum_rgba),
        )
        pose_object(meshcat, scene.object_pose)
    elif manipulandum is not None:
        meshcat.SetObject(
            f"{ROOT}/manipulandum",
            extruded_polygon_mesh(manipulandum, view.obstacle_height_m),
            _rgba(view.manipulandum_rgba),
        )
    if scene.goal is not None:
        footprint = robot_geometry(scene.goal, scene.params.robot).footprint()
        _outline(
            meshcat,
            f"{ROOT}/goal",
            np.asarray(footprint.exterior.coords),
            view.line_lift_m,
            view.goal_rgba,
        )


def draw_plan(meshcat: Meshcat, view: AnimationParams, waypoints=None, transport_xy=None) -> None:
    """The planned path as lines: the body-frame origin {B} through the VMMP waypoints
    ((w, 5) configurations) and the transport reference ((n, 2) points, a grasp task)."""
    if waypoints is not None and len(waypoints):
        _outline(
            meshcat,
            f"{PLAN_PATH}/waypoints",
            np.asarray(waypoints, dtype=float)[:, :2],
            view.line_lift_m,
            view.plan_rgba,
        )
    if transport_xy is not None and len(transport_xy):
        _outline(
            meshcat,
            f"{PLAN_PATH}/transport",
            np.asarray(transport_xy, dtype=float)[:, :2],
            view.line_lift_m,
            view.plan_rgba,
        )


def wheel_poses_in_lu(robot: RobotParams, view: AnimationParams) -> list[RigidTransform]:
    """Poses of the four wheel cylinders [head w1, head w2, tail w1, tail w2] in their LU's
    Meshcat frame: centred on the wheel centre (RobotParams.head_wheels_m, tail_wheels_m),
    standing on the floor, the cylinder's axis (its z) along the axle, across the drive
    direction (the LU's x turned by drive_angle_offsets_rad)."""
    # The LU frames are posed at half the body height (pose_robot): the wheels stand on z = 0.
    wheel_z = robot.wheel_radius_m - view.body_height_m / 2.0
    centres = [*robot.head_wheels_m, *robot.tail_wheels_m]
    poses = []
    for centre, offset in zip(centres, robot.drive_angle_offsets_rad):
        axle = RotationMatrix.MakeZRotation(offset) @ RotationMatrix.MakeXRotation(math.pi / 2)
        poses.append(RigidTransform(axle, [centre[0], centre[1], wheel_z]))
    return poses


def draw_robot(meshcat: Meshcat, robot: RobotParams, view: AnimationParams) -> None:
    """The LU boxes with their connectors and wheels and, per link, one box in each
    stiffness colour.

    The connector is rigid and fixed to its LU, so it is drawn once in the LU's frame: it
    runs from the LU corner where the bridge meets it (x_LU = -sigma a/2, y_LU = a/2) a
    connector length away from the LU (geometry.lu_poses_and_ends). Each wheel is a cylinder
    of radius r_w and width wheel_thickness_m, standing on the floor, its axle across its
    drive direction (the LU's orientation plus drive_angle_offsets_rad): seen from above it is
    the wheel's rectangle of the footprint (geometry.wheel_rectangles_local).
    """
    h, half_a, c_len = view.body_height_m, robot.lu_side_m / 2.0, robot.connector_length_m
    wheel = Cylinder(robot.wheel_radius_m, robot.wheel_thickness_m)
    for wheel_path, pose in zip(wheel_paths(), wheel_poses_in_lu(robot, view)):
        meshcat.SetObject(wheel_path, wheel, _rgba(view.wheel_rgba))
        meshcat.SetTransform(wheel_path, pose)
    for path, sigma in zip(LU_PATHS, SIGMA):
        meshcat.SetObject(
            f"{path}/box", Box(robot.lu_side_m, robot.lu_side_m, h), _rgba(view.lu_rgba)
        )
        meshcat.SetObject(
            f"{path}/connector", Box(c_len, robot.bridge_width_m, h), _rgba(view.rigid_rgba)
        )
        meshcat.SetTransform(
            f"{path}/connector", planar_transform(-sigma * (half_a + c_len / 2.0), half_a, 0.0, 0.0)
        )
    link = Box(robot.segment_length_m / view.links_per_segment, robot.bridge_width_m, h)
    for segment in (1, 2):
        for i in range(view.links_per_segment):
            for coloring, rgba in zip(COLORINGS, (view.rigid_rgba, view.soft_rgba)):
                meshcat.SetObject(f"{link_path(segment, i)}/{coloring}", link, _rgba(rgba))


def pose_robot(
    meshcat: Meshcat, q, robot: RobotParams, view: AnimationParams, time_s: float | None = None
) -> None:
    """Place the LUs and links at configuration q, recorded at time_s when given."""
    z = view.body_height_m / 2.0
    for path, pose in zip(LU_PATHS, robot_geometry(q, robot).lu_poses):
        (x, y), yaw = pose.center, pose.theta
        meshcat.SetTransform(path, planar_transform(x, y, yaw, z), time_s)
    for segment in (1, 2):
        for i, (x, y, yaw) in enumerate(link_poses(q, segment, robot, view.links_per_segment)):
            meshcat.SetTransform(link_path(segment, i), planar_transform(x, y, yaw, z), time_s)


def pose_object(meshcat: Meshcat, pose, time_s: float | None = None) -> None:
    """Place the moving manipulandum at pose [x, y, yaw], recorded at time_s when given."""
    x, y, yaw = pose
    meshcat.SetTransform(OBJECT_PATH, planar_transform(x, y, yaw, 0.0), time_s)


def show_stiffness(
    meshcat: Meshcat, segment: int, flexible: bool, links: int, time_s: float | None = None
) -> None:
    """Show segment 1 or 2 in its soft colour when flexible, else in its rigid colour."""
    for i in range(links):
        for coloring in COLORINGS:
            meshcat.SetProperty(
                f"{link_path(segment, i)}/{coloring}",
                "visible",
                (coloring == "soft") == flexible,
                time_s,
            )
