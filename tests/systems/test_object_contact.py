"""ObjectContact alone: its input fixed per update, stepped by hand, outputs read back.

The robot stands straight with theta = pi/2 (bridge along +y, its LUs on the +x side, the
bridge facing -x) and pushes a disc lying to its left. Checks are against hand physics: a
pushed object on viscous casters moves with the robot and is pushed with the drag c v; one
left alone stays where it is.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

from twosr_drake.contact_model import (
    convex_pieces,
    polygon_mass_properties,
    robot_body_boxes,
    robot_body_poses,
)
from twosr_drake.geometry import robot_geometry, rot
from twosr_drake.params import ObjectParams, RobotParams
from twosr_drake.systems.object_contact import ObjectContact

RADIUS = 0.08
DISC = np.column_stack(
    [RADIUS * np.cos(a := np.linspace(0, 2 * math.pi, 48, endpoint=False)), RADIUS * np.sin(a)]
)
PARAMS = ObjectParams()
ROBOT = RobotParams()


def run(system, q_of_t, duration_s):
    """Step the system's periodic update with the input fixed to q_of_t(t) at each update time;
    returns the update times and the object pose and contact force after each."""
    context = system.CreateDefaultContext()
    period = PARAMS.update_period_s
    times, poses, forces = [], [], []
    for k in range(int(round(duration_s / period)) + 1):
        t = k * period
        context.SetTime(t)
        system.get_input_port(0).FixValue(context, q_of_t(t))
        update = system.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(update)
        poses.append(system.GetOutputPort("object_pose").Eval(context).copy())
        forces.append(system.GetOutputPort("contact_force").Eval(context).copy())
        times.append(t)
    return np.array(times), np.array(poses), np.array(forces)


def pushing_robot(x0, speed):
    return lambda t: np.array([x0 - speed * t, 0.0, math.pi / 2, 0.0, 0.0])


def test_a_robot_pushing_straight_moves_the_object_along():
    speed, x0, duration = 0.05, 0.12, 4.0
    system = ObjectContact(DISC, [0.0, 0.0, 0.0], robot=ROBOT, params=PARAMS)
    times, poses, forces = run(system, pushing_robot(x0, speed), duration)
    # The bridge's face is half a bridge width ahead of {B}; contact begins when it reaches the
    # polygon's edge (the 48-gon's vertex radius), from then on the object moves with it.
    gap = x0 - ROBOT.bridge_width_m / 2 - RADIUS
    expected_x = -(speed * times[-1] - gap)
    assert poses[-1, 0] == pytest.approx(expected_x, abs=0.004)
    assert abs(poses[-1, 1]) < 1e-4 and abs(poses[-1, 2]) < 1e-3
    # steady push: the force balances the casters' drag c v, along -x
    late = forces[-10:]
    assert late[:, 0] == pytest.approx(-PARAMS.caster_drag_n_s_per_m * speed, rel=0.05)
    assert np.abs(late[:, 1]).max() < 1e-3
    assert system.plant_steps > 0


def test_the_controllers_read_on_an_update_instant_the_object_the_update_stores():
    """On the control grid the outputs are the object advanced to that instant (what the
    controllers' own updates of that instant read), before the contact's update stores it,
    and the same after; between instants nothing is stored."""
    system = ObjectContact(DISC, [0.0, 0.0, 0.0], robot=ROBOT, params=PARAMS)
    context = system.CreateDefaultContext()
    q_of_t, period = pushing_robot(0.12, 0.05), PARAMS.update_period_s
    ports = [
        system.GetOutputPort(name) for name in ("object_pose", "object_velocity", "contact_force")
    ]
    moved = False
    for k in range(40):
        context.SetTime(k * period)
        system.get_input_port(0).FixValue(context, q_of_t(k * period))
        read = [port.Eval(context).copy() for port in ports]
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
        for port, before in zip(ports, read):
            np.testing.assert_array_equal(port.Eval(context), before)
        moved = moved or read[0][0] < -1e-3
    assert moved  # the robot reached the disc and pushed it along -x
    assert system.GetUniquePeriodicDiscreteUpdateAttribute().offset_sec() == 0.0


def test_a_robot_standing_still_leaves_the_object_at_rest():
    # 2 mm between the bridge and the disc, nothing moves
    x0 = RADIUS + ROBOT.bridge_width_m / 2 + 0.002
    system = ObjectContact(DISC, [0.0, 0.0, 0.3], robot=ROBOT, params=PARAMS)
    _, poses, forces = run(system, lambda t: np.array([x0, 0.0, math.pi / 2, 0.0, 0.0]), 5.0)
    assert np.array_equal(poses, np.tile([0.0, 0.0, 0.3], (len(poses), 1)))
    assert not forces.any()


def test_a_robot_driving_past_out_of_reach_leaves_the_object_at_rest():
    system = ObjectContact(DISC, [0.0, 0.0, 0.0], robot=ROBOT, params=PARAMS)
    _, poses, _ = run(
        system, lambda t: np.array([0.3, -0.3 + 0.05 * t, math.pi / 2, 0.0, 0.0]), 8.0
    )
    assert np.array_equal(poses, np.zeros_like(poses))


def test_an_obstacle_stops_a_pushed_object():
    # A wall 5 cm beyond the disc's far side. The kinematic robot drives on until its bridge is
    # 4 mm past where the disc would touch the wall, then stands: the disc stops at the wall,
    # squeezed by at most those 4 mm (shared by the two contacts), and it is pressed on.
    wall = box(-RADIUS - 0.05 - 0.1, -0.3, -RADIUS - 0.05, 0.3)
    system = ObjectContact(DISC, [0.0, 0.0, 0.0], [wall], robot=ROBOT, params=PARAMS)
    face = ROBOT.bridge_width_m / 2
    stop = -0.05 + RADIUS + face - 0.004
    _, poses, forces = run(
        system, lambda t: np.array([max(0.12 - 0.03 * t, stop), 0.0, math.pi / 2, 0, 0]), 4.0
    )
    assert poses[:, 0].min() > -0.05 - 0.004
    assert poses[-1, 0] < -0.045  # it did travel up to the wall
    assert forces[-1, 0] < -PARAMS.contact_stiffness_n_per_m * 0.001


def test_convex_pieces_cover_the_outline_with_convex_parts():
    heart_like = Polygon(
        [(0, 0.03), (0.05, 0.08), (0.1, 0.05), (0.0, -0.12), (-0.1, 0.05), (-0.05, 0.08)]
    )
    pieces = convex_pieces(heart_like)
    assert 1 < len(pieces) < 6
    for piece in pieces:
        assert piece.convex_hull.area == pytest.approx(piece.area, rel=1e-9)
    assert unary_union(pieces).symmetric_difference(heart_like).area < 1e-12


def test_polygon_mass_properties_of_a_rectangle():
    w, h = 0.2, 0.1
    rect = [(0.1, 0.2), (0.1 + w, 0.2), (0.1 + w, 0.2 + h), (0.1, 0.2 + h)]
    area, centroid, polar = polygon_mass_properties(rect)
    assert area == pytest.approx(w * h)
    assert centroid == pytest.approx([0.1 + w / 2, 0.2 + h / 2])
    assert polar == pytest.approx(w * h * (w * w + h * h) / 12.0)


@pytest.mark.parametrize(
    "q", [[0.1, -0.2, 0.4, 0.0, 0.0], [0.0, 0.0, -1.0, 14.0, -9.0], [0.3, 0.1, 2.0, -20.0, 20.0]]
)
def test_collision_boxes_make_up_the_footprint(q):
    """Every robot collision box lies inside the shapely footprint (wheels included), and the
    boxes cover all but a sliver of it."""
    links = PARAMS.bridge_links_per_segment
    poses = robot_body_poses(q, ROBOT, links)
    parts = []
    for (x, y, yaw), boxes in zip(poses, robot_body_boxes(ROBOT, links)):
        for b in boxes:
            corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [b.length / 2, b.width / 2]
            local = corners @ rot(b.yaw).T + b.center
            parts.append(Polygon(local @ rot(yaw).T + [x, y]))
    footprint = robot_geometry(q, ROBOT).footprint()
    model = unary_union(parts)
    # the chord boxes poke out of the arc by at most their sagitta
    assert model.difference(footprint.buffer(1e-3)).area < 1e-7
    assert footprint.difference(model).area < 0.03 * footprint.area


def test_pair_friction_combines_to_the_named_coefficients():
    """Drake's rule 2 a b / (a + b) applied to the object's and the other material's values."""
    from twosr_drake.contact_model import OBJECT_MATERIAL_FRICTION, pair_material_friction

    for mu in (0.0, 0.1, 0.3, 0.8, 1.5):
        a, b = OBJECT_MATERIAL_FRICTION, pair_material_friction(mu)
        combined = 0.0 if a + b == 0 else 2 * a * b / (a + b)
        assert combined == pytest.approx(mu)
