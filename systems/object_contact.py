"""ObjectContact: the manipulandum pushed by the robot, as physics in a Drake MultibodyPlant."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, ValueProducer

from twosr_drake.contact_model import body_velocities, build_contact_plant, robot_body_poses
from twosr_drake.geometry import wrap_angle
from twosr_drake.params import ObjectParams, RobotParams
from twosr_drake.systems.lifetime import weak_callback


class ObjectContact(LeafSystem):
    """The object as a free planar body, pushed by the kinematic robot, stopped by obstacles.

    Wraps the discrete MultibodyPlant of ``twosr_drake.contact_model.build_contact_plant``.
    The object's motion since the last update is computed when an output is asked for: the
    plant is advanced over the time elapsed since then (``elapsed / time_step_s`` SAP steps),
    the robot's collision bodies starting where the configuration was at the last update and
    moving at the constant velocity that brings them to where it is now (the wheel command is
    held over a control period, so the motion between two samples is nearly uniform). Every
    ``ObjectParams.update_period_s``, on the controllers' instants (offset 0), a discrete update
    stores that advanced object as the new start. At those instants the controllers' updates
    and the log read the object advanced to that very instant (one plant pass, cached, serves
    them all), so the contact needs no event of its own between the control instants; between
    them (a live view's frame) the outputs are the object advanced to that time. The plant's
    context is scratch space: the object's state, the last configuration and time and the
    contact force live in this system's discrete state and are written into the plant before
    every pass. The pass is skipped when it would return the same state: the object at rest and
    the robot either out of reach or standing still.

    Input ports:
        configuration (5): the robot's q = [x, y, theta, kappa1, kappa2].
    Output ports:
        object_pose (3): [x, y, yaw] of the object frame (world).
        object_velocity (3): [vx, vy, omega] (world).
        contact_force (3): [fx, fy, tau_z], the robot's force on the object (world, N) and
            its moment about the object's origin (N m), at the end of the last plant step.
    All three depend on the configuration input (direct feedthrough), the time and the state.

    Args:
        outline: the object's outline in its own frame (n, 2).
        pose: its initial pose [x, y, yaw].
        obstacles: shapely polygons of the static obstacles.
        robot: robot geometry (the collision bodies follow ``robot_geometry``).
        params: object and contact parameters.
    """

    __slots__ = ()

    def __init__(
        self,
        outline,
        pose,
        obstacles=(),
        robot: RobotParams | None = None,
        params: ObjectParams | None = None,
    ):
        super().__init__()
        self._robot = robot if robot is not None else RobotParams()
        self._params = params if params is not None else ObjectParams()
        self._model = build_contact_plant(outline, list(obstacles), self._robot, self._params)
        self._plant_context_root = self._model.diagram.CreateDefaultContext()
        self._plant_context = self._model.plant.GetMyMutableContextFromRoot(
            self._plant_context_root
        )
        self._simulator = Simulator(self._model.diagram, self._plant_context_root)
        self._simulator.Initialize()
        straight = robot_body_poses(np.zeros(5), self._robot, self._model.links_per_segment)
        self._robot_reach_m = float(
            np.max(np.hypot(*straight[:, :2].T) + self._model.robot_body_extents_m)
        )
        self._q_port = self.DeclareVectorInputPort("configuration", 5)
        self._object_index = self.DeclareDiscreteState(
            BasicVector(np.r_[np.asarray(pose, dtype=float), np.zeros(3)])
        )
        # [q at the last update (5), 1 once there was a last update, the update's time (s)]
        self._robot_index = self.DeclareDiscreteState(7)
        self._force_index = self.DeclareDiscreteState(3)
        # [object state (6), contact force (3)] advanced to the context's time and input.
        self._advanced_index = self.DeclareCacheEntry(
            "advanced_object",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(object()),
                calc=weak_callback(self._calc_advanced),
            ),
            {
                self.xd_ticket(),
                self.time_ticket(),
                self.input_port_ticket(self._q_port.get_index()),
            },
        ).cache_index()
        advanced = {self.cache_entry_ticket(self._advanced_index)}
        for name, part in (
            ("object_pose", slice(0, 3)),
            ("object_velocity", slice(3, 6)),
            ("contact_force", slice(6, 9)),
        ):
            self.DeclareVectorOutputPort(
                name, 3, weak_callback(self._calc_output, part), prerequisites_of_calc=advanced
            )
        # On the controllers' instants: a discrete update is seen by other systems only after
        # their own update at the same instant, which is why they read the advanced object (the
        # cache) and not this state.
        self.DeclarePeriodicDiscreteUpdateEvent(
            self._params.update_period_s, 0.0, weak_callback(self._update)
        )
        self._steps_taken = 0

    @property
    def model(self):
        """The ContactPlant (plant, diagram and indices)."""
        return self._model

    @property
    def plant_steps(self) -> int:
        """Plant passes so far (skipped ones excluded), all contexts: one per update period in
        a run, plus one per output read between the updates."""
        return self._steps_taken

    def _calc_output(self, context, output, part: slice):
        output.SetFromVector(self.get_cache_entry(self._advanced_index).Eval(context)[part])

    def _awake(
        self, obj: np.ndarray, q_before: np.ndarray, q: np.ndarray, elapsed_s: float
    ) -> bool:
        """Whether stepping can change anything: the object moves, or the robot moves within
        reach of it (its bounding circle plus the robot's reach plus wake_margin_m)."""
        rest = self._params.rest_speed_m_s
        if np.any(np.abs(obj[3:]) > rest):
            return True
        if np.all(np.abs(q - q_before) <= rest * elapsed_s):
            return False
        reach = self._model.bounding_radius_m + self._robot_reach_m + self._params.wake_margin_m
        # The bridge middle moves on a straight segment between the two samples (to first order).
        a, b = q_before[:2] - obj[:2], q[:2] - obj[:2]
        ab = b - a
        t = np.clip(-(a @ ab) / max(ab @ ab, 1e-18), 0.0, 1.0)
        return bool(np.hypot(*(a + t * ab)) < reach)

    def _calc_advanced(self, context, value):
        obj = context.get_discrete_state(self._object_index).get_value().copy()
        force = context.get_discrete_state(self._force_index).get_value().copy()
        robot_state = context.get_discrete_state(self._robot_index).get_value()
        elapsed_s = context.get_time() - robot_state[6]
        # Before the first update, and right after one, the stored object is the current one.
        if robot_state[5] > 0.5 and elapsed_s > 0.0:
            q_before, q = robot_state[:5], np.array(self._q_port.Eval(context))
            if self._awake(obj, q_before, q, elapsed_s):
                obj, force = self._step(obj, q_before, q, elapsed_s)
            else:
                obj[3:], force = 0.0, np.zeros(3)
        value.set_value(np.r_[obj, force])

    def _update(self, context, discrete_state):
        advanced = self.get_cache_entry(self._advanced_index).Eval(context)
        q = np.array(self._q_port.Eval(context))
        discrete_state.get_mutable_vector(self._object_index).SetFromVector(advanced[:6])
        discrete_state.get_mutable_vector(self._force_index).SetFromVector(advanced[6:])
        discrete_state.get_mutable_vector(self._robot_index).SetFromVector(
            np.r_[q, 1.0, context.get_time()]
        )
        return EventStatus.Succeeded()

    def _step(self, obj, q_before, q, elapsed_s: float):
        m = self._model
        start = robot_body_poses(q_before, self._robot, m.links_per_segment)
        velocities = body_velocities(
            robot_body_poses(q, self._robot, m.links_per_segment), start, elapsed_s
        )
        plant, ctx = m.plant, self._plant_context
        x = plant.GetPositionsAndVelocities(ctx)
        nq = plant.num_positions()
        x[m.object_positions] = obj[:3]
        x[nq + m.object_velocities] = obj[3:]
        x[m.robot_positions.ravel()] = start.ravel()
        x[nq + m.robot_velocities.ravel()] = velocities.ravel()
        plant.SetPositionsAndVelocities(ctx, x)
        self._simulator.AdvanceTo(self._plant_context_root.get_time() + elapsed_s)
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
