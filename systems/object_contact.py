"""ObjectContact: the manipulandum pushed by the robot, as physics in a Drake MultibodyPlant."""

from __future__ import annotations

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake.contact_model import body_velocities, build_contact_plant, robot_body_poses
from twosr_drake.geometry import wrap_angle
from twosr_drake.systems.lifetime import weak_callback
from twosr_drake.params import ObjectParams, RobotParams


class ObjectContact(LeafSystem):
    """The object as a free planar body, pushed by the kinematic robot, stopped by obstacles.

    Wraps the discrete MultibodyPlant of ``twosr_drake.contact_model.build_contact_plant``.
    Every ``ObjectParams.update_period_s`` it advances the plant over the period just ended
    (``update_period_s / time_step_s`` SAP steps): the robot's collision bodies start where the
    configuration was at the last update and move at the constant velocity that brings them to
    where it is now (the wheel command is held over a control period, so the motion between two
    samples is nearly uniform). The plant's context is scratch space: the object's state, the
    last configuration and the contact force live in this system's discrete state and are
    written into the plant before every step. The step is skipped when it would return the same
    state: the object at rest and the robot either out of reach or standing still.

    Input ports:
        configuration (5): the robot's q = [x, y, theta, kappa1, kappa2].
    Output ports:
        object_pose (3): [x, y, yaw] of the object frame (world).
        object_velocity (3): [vx, vy, omega] (world).
        contact_force (3): [fx, fy, tau_z], the robot's force on the object (world, N) and
            its moment about the object's origin (N m), at the end of the last plant step.

    Args:
        outline: the object's outline in its own frame (n, 2).
        pose: its initial pose [x, y, yaw].
        obstacles: shapely polygons of the static obstacles.
        robot: robot geometry (the collision bodies follow ``robot_geometry``).
        params: object and contact parameters.
    """

    __slots__ = ()

    def __init__(self, outline, pose, obstacles=(), robot: RobotParams | None = None,
                 params: ObjectParams | None = None):
        super().__init__()
        self._robot = robot if robot is not None else RobotParams()
        self._params = params if params is not None else ObjectParams()
        self._model = build_contact_plant(outline, list(obstacles), self._robot, self._params)
        self._plant_context_root = self._model.diagram.CreateDefaultContext()
        self._plant_context = self._model.plant.GetMyMutableContextFromRoot(self._plant_context_root)
        self._simulator = Simulator(self._model.diagram, self._plant_context_root)
        self._simulator.Initialize()
        straight = robot_body_poses(np.zeros(5), self._robot, self._model.links_per_segment)
        self._robot_reach_m = float(np.max(np.hypot(*straight[:, :2].T) + self._model.robot_body_extents_m))
        self._q_port = self.DeclareVectorInputPort("configuration", 5)
        self._object_index = self.DeclareDiscreteState(
            BasicVector(np.r_[np.asarray(pose, dtype=float), np.zeros(3)]))
        # [q at the last update (5), 1 once there was a last update]
        self._robot_index = self.DeclareDiscreteState(6)
        self._force_index = self.DeclareDiscreteState(3)
        state = {self.discrete_state_ticket(self._object_index)}
        self.DeclareVectorOutputPort("object_pose", 3, weak_callback(self._calc_pose),
                                     prerequisites_of_calc=state)
        self.DeclareVectorOutputPort("object_velocity", 3, weak_callback(self._calc_velocity),
                                     prerequisites_of_calc=state)
        self.DeclareStateOutputPort("contact_force", self._force_index)
        # One plant step before the controllers' instants (multiples of the period): a discrete
        # update is seen by other systems only after their own update at the same instant, so
        # at t_k they read the object at t_k - time_step with the robot at t_k, not the object
        # of one period before.
        period = self._params.update_period_s
        self.DeclarePeriodicDiscreteUpdateEvent(period, period - self._params.time_step_s,
                                                weak_callback(self._update))
        self._steps_taken = 0

    @property
    def model(self):
        """The ContactPlant (plant, diagram and indices)."""
        return self._model

    @property
    def plant_steps(self) -> int:
        """Updates that advanced the plant so far (skipped ones excluded), all contexts."""
        return self._steps_taken

    def _calc_pose(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._object_index).get_value()[:3])

    def _calc_velocity(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._object_index).get_value()[3:])

    def _awake(self, obj: np.ndarray, q_before: np.ndarray, q: np.ndarray) -> bool:
        """Whether stepping can change anything: the object moves, or the robot moves within
        reach of it (its bounding circle plus the robot's reach plus wake_margin_m)."""
        rest = self._params.rest_speed_m_s
        if np.any(np.abs(obj[3:]) > rest):
            return True
        if np.all(np.abs(q - q_before) <= rest * self._params.update_period_s):
            return False
        reach = self._model.bounding_radius_m + self._robot_reach_m + self._params.wake_margin_m
        # The bridge middle moves on a straight segment between the two samples (to first order).
        a, b = q_before[:2] - obj[:2], q[:2] - obj[:2]
        ab = b - a
        t = np.clip(-(a @ ab) / max(ab @ ab, 1e-18), 0.0, 1.0)
        return bool(np.hypot(*(a + t * ab)) < reach)

    def _update(self, context, discrete_state):
        q = np.array(self._q_port.Eval(context))
        robot_state = context.get_discrete_state(self._robot_index).get_value()
        q_before = robot_state[:5] if robot_state[5] > 0.5 else q
        obj = context.get_discrete_state(self._object_index).get_value().copy()
        force = np.zeros(3)
        if self._awake(obj, q_before, q):
            obj, force = self._step(obj, q_before, q)
        else:
            obj[3:] = 0.0
        discrete_state.get_mutable_vector(self._object_index).SetFromVector(obj)
        discrete_state.get_mutable_vector(self._robot_index).SetFromVector(np.r_[q, 1.0])
        discrete_state.get_mutable_vector(self._force_index).SetFromVector(force)
        return EventStatus.Succeeded()

    def _step(self, obj, q_before, q):
        m = self._model
        period = self._params.update_period_s
        start = robot_body_poses(q_before, self._robot, m.links_per_segment)
        velocities = body_velocities(robot_body_poses(q, self._robot, m.links_per_segment), start, period)
        plant, ctx = m.plant, self._plant_context
        x = plant.GetPositionsAndVelocities(ctx)
        nq = plant.num_positions()
        x[m.object_positions] = obj[:3]
        x[nq + m.object_velocities] = obj[3:]
        x[m.robot_positions.ravel()] = start.ravel()
        x[nq + m.robot_velocities.ravel()] = velocities.ravel()
        plant.SetPositionsAndVelocities(ctx, x)
        self._simulator.AdvanceTo(self._plant_context_root.get_time() + period)
        self._steps_taken += 1
        x = plant.GetPositionsAndVelocities(ctx)
        new = np.r_[x[m.object_positions], x[nq + m.object_velocities]]
        new[2] = obj[2] + wrap_angle(new[2] - obj[2])
        return new, self._robot_force(new)

    def _robot_force(self, obj) -> np.ndarray:
        """[fx, fy, tau_z] of the robot bodies on the object from the last step's contacts."""
        m = self._model
        results = m.plant.get_contact_results_output_port().Eval(self._plant_context)
        robot = set(m.robot_body_indices)
        total = np.zeros(3)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = info.bodyA_index(), info.bodyB_index()
            if b == m.object_body_index and a in robot:
                f = np.asarray(info.contact_force())[:2]
            elif a == m.object_body_index and b in robot:
                f = -np.asarray(info.contact_force())[:2]
            else:
                continue
            r = np.asarray(info.contact_point())[:2] - obj[:2]
            total += [f[0], f[1], r[0] * f[1] - r[1] * f[0]]
        return total
