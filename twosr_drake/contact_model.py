"""The manipulandum, the robot's collision bodies and the obstacles in a Drake MultibodyPlant.

A discrete MultibodyPlant (SAP contact solver, point contact) holds:
- the object: a rigid body on a PlanarJoint (x, y, yaw) to the world, its outline cut into
  convex pieces and extruded to ``ObjectParams.height_m`` (``Convex`` meshes built in memory),
  mass spread uniformly over the outline, the casters as viscous joint damping;
- the robot as kinematically driven bodies, each on its own PlanarJoint: the two LU boxes with
  their four wheel boxes (paper §3.1, the footprint of ``geometry.robot_geometry``), the
  two connectors and the bridge as a chain of short boxes along the two arcs. Their poses come
  from the configuration q (``robot_body_poses``); they are heavy, so contact does not change
  their motion (the hybrid-kinematic plant owns it), and the contact force on the object is
  what a robot that does not yield would exert;
- the obstacles: static convex prisms welded to the world.
Robot bodies collide with the object only (not with each other or the obstacles: the planner
keeps the robot clear of obstacles, and a kinematic robot could not respond anyway).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import shapely
from pydrake.common import MemoryFile
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    CollisionFilterDeclaration,
    Convex,
    GeometrySet,
    InMemoryMesh,
    ProximityProperties,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import PlanarJoint, RotationalInertia, SpatialInertia
from pydrake.systems.framework import Diagram, DiagramBuilder
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from twosr_drake.geometry import (
    lu_poses_and_ends,
    segment_point,
    wheel_rectangles_local,
    wrap_angle,
)
from twosr_drake.params import ObjectParams, RobotParams


def convex_pieces(polygon: Polygon) -> list[Polygon]:
    """A simple polygon cut into convex pieces (counter-clockwise), for convex collision shapes.

    Constrained Delaunay triangles, merged greedily across shared edges while the union stays
    convex (Hertel-Mehlhorn style): a heart of 40 vertices gives a handful of pieces.
    """
    pieces = [orient(t, 1.0) for t in shapely.constrained_delaunay_triangles(polygon).geoms]
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                shared = pieces[i].intersection(pieces[j])
                if shared.length <= 0:
                    continue
                union = pieces[i].union(pieces[j])
                if union.geom_type == "Polygon" and union.convex_hull.area - union.area <= 1e-12:
                    pieces[i] = orient(Polygon(union.convex_hull.exterior.coords), 1.0)
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return pieces


def prism_obj(vertices_xy, height_m: float) -> str:
    """Wavefront OBJ text of a convex prism over a counter-clockwise polygon, z in [0, h]."""
    pts = np.asarray(vertices_xy, dtype=float)
    n = len(pts)
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for z in (0.0, height_m) for x, y in pts]
    lines.append("f " + " ".join(str(i + 1) for i in reversed(range(n))))
    lines.append("f " + " ".join(str(n + i + 1) for i in range(n)))
    for i in range(n):
        j = (i + 1) % n
        lines.append(f"f {i + 1} {j + 1} {n + j + 1} {n + i + 1}")
    return "\n".join(lines) + "\n"


def convex_prism(vertices_xy, height_m: float, name: str) -> Convex:
    mesh = InMemoryMesh(mesh_file=MemoryFile(prism_obj(vertices_xy, height_m), ".obj", name))
    return Convex(mesh)


def polygon_mass_properties(outline) -> tuple[float, np.ndarray, float]:
    """(area, centroid, polar second moment of area about the centroid) of a simple polygon."""
    pts = np.asarray(orient(Polygon(outline), 1.0).exterior.coords)[:-1]
    x, y = pts[:, 0], pts[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    cx = ((x + xn) * cross).sum() / (6.0 * area)
    cy = ((y + yn) * cross).sum() / (6.0 * area)
    ixx = ((y * y + y * yn + yn * yn) * cross).sum() / 12.0  # about the origin
    iyy = ((x * x + x * xn + xn * xn) * cross).sum() / 12.0
    polar = ixx + iyy - area * (cx * cx + cy * cy)
    return float(area), np.array([cx, cy]), float(polar)


@dc.dataclass(frozen=True)
class RobotBox:
    """One box of the robot's collision model in its body's frame (m, rad)."""

    center: tuple[float, float]
    yaw: float
    length: float
    width: float


def robot_body_boxes(robot: RobotParams, links_per_segment: int) -> list[list[RobotBox]]:
    """Boxes of each robot body: [head LU, tail LU, head connector, tail connector, links...].

    An LU body carries its square and its two wheel rectangles (in the LU frame); a connector
    or arc link is one bridge_width-wide box along its own x axis.
    """
    a = robot.lu_side_m
    wheels = wheel_rectangles_local(robot)
    bodies = []
    for j in range(2):
        boxes = [RobotBox((0.0, 0.0), 0.0, a, a)]
        for corners in wheels[2 * j : 2 * j + 2]:
            center = corners.mean(axis=0)
            edge = corners[1] - corners[0]
            boxes.append(
                RobotBox(
                    tuple(center),
                    float(np.arctan2(edge[1], edge[0])),
                    float(np.hypot(*edge)),
                    float(np.hypot(*(corners[3] - corners[0]))),
                )
            )
        bodies.append(boxes)
    w = robot.bridge_width_m
    bodies += [[RobotBox((0.0, 0.0), 0.0, robot.connector_length_m, w)] for _ in range(2)]
    link = robot.segment_length_m / links_per_segment
    bodies += [[RobotBox((0.0, 0.0), 0.0, link, w)] for _ in range(2 * links_per_segment)]
    return bodies


def robot_body_poses(q, robot: RobotParams, links_per_segment: int) -> np.ndarray:
    """World poses [x, y, yaw] (n_bodies, 3) of the robot bodies at configuration q.

    Order of robot_body_boxes: LU centres with their orientations, connectors centred between
    segment end and connector end, arc links on the chord between their two arc points.
    """
    q = np.asarray(q, dtype=float)
    ends, headings, connectors, centers = lu_poses_and_ends(q, robot)
    poses = [[*centers[0], headings[0]], [*centers[1], headings[1]]]
    for j in range(2):
        mid = 0.5 * (ends[j] + connectors[j])
        poses.append([*mid, headings[j]])
    ell = np.linspace(0.0, robot.segment_length_m, links_per_segment + 1)
    for j in (1, 2):
        pts = segment_point(q, j, ell, robot)
        chords = np.diff(pts, axis=0)
        mids = 0.5 * (pts[1:] + pts[:-1])
        yaw = np.arctan2(chords[:, 1], chords[:, 0])
        poses += np.column_stack([mids, yaw]).tolist()
    return np.asarray(poses)


@dc.dataclass
class ContactPlant:
    """The built plant and the indices the contact system needs.

    Fields:
        diagram: MultibodyPlant + SceneGraph.
        plant: the MultibodyPlant (named "object_plant").
        object_body_index: BodyIndex of the object.
        object_positions, object_velocities: indices of the object's [x, y, yaw] and
            [vx, vy, omega] in the plant's q and v.
        robot_positions, robot_velocities: (n_bodies, 3) indices of each robot body's.
        robot_body_indices: BodyIndex of each robot body.
        bounding_radius_m: largest distance of the outline from the object's origin.
        links_per_segment: bridge links per segment of the robot model.
    """

    diagram: Diagram
    plant: MultibodyPlant
    object_body_index: object
    object_positions: np.ndarray
    object_velocities: np.ndarray
    robot_positions: np.ndarray
    robot_velocities: np.ndarray
    robot_body_indices: list
    robot_body_extents_m: np.ndarray
    bounding_radius_m: float
    links_per_segment: int


OBJECT_MATERIAL_FRICTION = 1.0
"""Friction coefficient given to the object's own material. Drake combines a pair's two
coefficients as 2 mu_a mu_b / (mu_a + mu_b); with the object at 1, the robot's and the
obstacles' materials get pair_material_friction(mu), so each pair has exactly the coefficient
ObjectParams names (robot_friction, obstacle_friction)."""


def pair_material_friction(pair_friction: float) -> float:
    """The material coefficient that, against the object's OBJECT_MATERIAL_FRICTION, combines
    to pair_friction (below 2 mu_object)."""
    mu = OBJECT_MATERIAL_FRICTION
    if not 0.0 <= pair_friction < 2.0 * mu:
        raise ValueError(f"a pair friction must lie in [0, {2.0 * mu}), got {pair_friction}")
    return pair_friction * mu / (2.0 * mu - pair_friction)


def _contact_properties(params: ObjectParams, friction: float) -> ProximityProperties:
    props = ProximityProperties()
    AddContactMaterial(
        dissipation=None,
        point_stiffness=params.contact_stiffness_n_per_m,
        friction=CoulombFriction(friction, friction),
        properties=props,
    )
    props.AddProperty("material", "relaxation_time", params.contact_relaxation_time_s)
    return props


def _planar_joint(plant, name, body, damping=(0.0, 0.0, 0.0)) -> PlanarJoint:
    return plant.AddJoint(
        PlanarJoint(
            name, plant.world_frame(), body.body_frame(), damping=np.asarray(damping, dtype=float)
        )
    )


def build_contact_plant(
    outline, obstacles, robot: RobotParams, params: ObjectParams
) -> ContactPlant:
    """The object, robot bodies and obstacles as a discrete MultibodyPlant (see module doc).

    Args:
        outline: the object's outline in its own frame (n, 2).
        obstacles: shapely polygons of the static obstacles (world).
        robot: the robot's geometry parameters.
        params: object and contact parameters.
    """
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=params.time_step_s, discrete_contact_approximation="sap", contact_model="point"
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    plant.set_name("object_plant")
    h = params.height_m
    outline_poly = orient(Polygon(np.asarray(outline, dtype=float)), 1.0)
    area, centroid, polar = polygon_mass_properties(outline_poly.exterior.coords[:-1])
    m = params.mass_kg
    izz = m * polar / area
    # A lamina extruded to h: I_xx = I_yy = I_zz / 2 + m h^2 / 12 about the centroid.
    ixx = izz / 2.0 + m * h * h / 12.0
    inertia = SpatialInertia.MakeFromCentralInertia(
        m, [centroid[0], centroid[1], h / 2.0], RotationalInertia(ixx, ixx, izz)
    )
    body = plant.AddRigidBody("object", inertia)
    c = params.caster_drag_n_s_per_m
    joint = _planar_joint(plant, "object_joint", body, (c, c, c * params.caster_radius_m**2))
    object_props = _contact_properties(params, OBJECT_MATERIAL_FRICTION)
    for i, piece in enumerate(convex_pieces(outline_poly)):
        plant.RegisterCollisionGeometry(
            body,
            RigidTransform(),
            convex_prism(np.asarray(piece.exterior.coords)[:-1], h, f"object_{i}"),
            f"object_piece_{i}",
            object_props,
        )
    # Robot boxes span the object's slab with a margin above and below.
    z_mid = h / 2.0
    robot_props = _contact_properties(params, pair_material_friction(params.robot_friction))
    robot_geometries = GeometrySet()
    robot_joints, robot_bodies, extents = [], [], []
    n_links = params.bridge_links_per_segment
    box_mass = params.robot_body_mass_kg
    for k, boxes in enumerate(robot_body_boxes(robot, n_links)):
        size = max(max(b.length, b.width) for b in boxes)
        rb = plant.AddRigidBody(
            f"robot_body_{k}",
            SpatialInertia.SolidBoxWithMass(box_mass, size, size, params.robot_height_m),
        )
        for i, b in enumerate(boxes):
            pose = RigidTransform(RotationMatrix.MakeZRotation(b.yaw), [*b.center, z_mid])
            gid = plant.RegisterCollisionGeometry(
                rb,
                pose,
                Box(b.length, b.width, params.robot_height_m),
                f"robot_{k}_{i}",
                robot_props,
            )
            robot_geometries.Add(gid)
        robot_joints.append(_planar_joint(plant, f"robot_joint_{k}", rb))
        extents.append(max(np.hypot(*b.center) + 0.5 * np.hypot(b.length, b.width) for b in boxes))
        robot_bodies.append(rb.index())
    obstacle_props = _contact_properties(params, pair_material_friction(params.obstacle_friction))
    obstacle_geometries = GeometrySet()
    for i, obstacle in enumerate(obstacles):
        for j, piece in enumerate(convex_pieces(orient(obstacle, 1.0))):
            gid = plant.RegisterCollisionGeometry(
                plant.world_body(),
                RigidTransform(),
                convex_prism(np.asarray(piece.exterior.coords)[:-1], h, f"obstacle_{i}_{j}"),
                f"obstacle_{i}_{j}",
                obstacle_props,
            )
            obstacle_geometries.Add(gid)
    plant.Finalize()
    manager = scene_graph.collision_filter_manager()
    manager.Apply(CollisionFilterDeclaration().ExcludeWithin(robot_geometries))
    manager.Apply(
        CollisionFilterDeclaration().ExcludeBetween(robot_geometries, obstacle_geometries)
    )
    diagram = builder.Build()

    def indices(j):
        return (
            np.arange(j.position_start(), j.position_start() + 3),
            np.arange(j.velocity_start(), j.velocity_start() + 3),
        )

    obj_q, obj_v = indices(joint)
    robot_q = np.array([indices(j)[0] for j in robot_joints])
    robot_v = np.array([indices(j)[1] for j in robot_joints])
    radius = float(np.max(np.hypot(*np.asarray(outline, dtype=float).T)))
    return ContactPlant(
        diagram=diagram,
        plant=plant,
        object_body_index=body.index(),
        object_positions=obj_q,
        object_velocities=obj_v,
        robot_positions=robot_q,
        robot_velocities=robot_v,
        robot_body_indices=robot_bodies,
        robot_body_extents_m=np.asarray(extents),
        bounding_radius_m=radius,
        links_per_segment=n_links,
    )


def body_velocities(poses_now: np.ndarray, poses_before: np.ndarray, period_s: float) -> np.ndarray:
    """Finite-difference velocities [vx, vy, omega] of body poses over one period (yaw wrapped)."""
    delta = poses_now - poses_before
    delta[:, 2] = wrap_angle(delta[:, 2])
    return delta / period_s
