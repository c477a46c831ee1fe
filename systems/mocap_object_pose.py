"""MocapObjectPose: the object's pose from its motion-capture rigid body (hardware station)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake.systems.lifetime import weak_callback


class MocapObjectPose(LeafSystem):
    """Holds the newest pose of the object's rigid body reported by the marker source.

    Every ``period_s`` it asks ``marker_source.object_pose()`` (world [x, y, theta], None while
    the body is not tracked) and keeps the newest; until the first report it outputs the
    scenario's object pose.

    Output ports:
        object_pose (3): [x, y, yaw] (world), state.

    Args:
        marker_source: a hardware_interface.mocap.MarkerSource.
        initial_pose: the pose before the first report.
        period_s: how often the source is asked (the hardware control period).
    """

    __slots__ = ()

    def __init__(self, marker_source, initial_pose, period_s: float):
        super().__init__()
        self._source = marker_source
        self._pose_index = self.DeclareDiscreteState(BasicVector(np.asarray(initial_pose, float)))
        self.DeclareStateOutputPort("object_pose", self._pose_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, weak_callback(self._update))

    def _update(self, context, discrete_state):
        pose = self._source.object_pose() if self._source is not None else None
        if pose is not None:
            previous = context.get_discrete_state(self._pose_index).get_value()
            pose = np.array(pose, dtype=float)
            # Keep the yaw continuous, so a yaw error or a plot does not jump by 2 pi.
            pose[2] = previous[2] + np.angle(np.exp(1j * (pose[2] - previous[2])))
            discrete_state.get_mutable_vector(self._pose_index).SetFromVector(pose)
        return EventStatus.Succeeded()
