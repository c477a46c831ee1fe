"""FootprintClearance: the robot's wheel-inclusive footprint against the obstacles, and the
witness that ends a run the instant they meet."""

from __future__ import annotations

import numpy as np
import shapely
from pydrake.systems.framework import (
    BasicVector,
    EventStatus,
    LeafSystem,
    PublishEvent,
    WitnessFunctionDirection,
)

from twosr_drake.params import Params
from twosr_drake.planning.execution import footprint_clearances
from twosr_drake.systems.lifetime import weak_callback

COLLISION = "collision"
"""The termination message of a run whose footprint met an obstacle (SimulationLog.termination)."""


class FootprintClearance(LeafSystem):
    """Distance of the footprint (LU squares, omni-wheels, bridge) to the nearest obstacle or
    workspace wall, and a collision witness.

    The distance is ``twosr_drake.planning.execution.footprint_clearances`` (the planner's own
    vectorised check: exact for the squares and wheels, the bridge a round-ended lower bound
    by under 1 mm), 0 once the footprint touches or crosses an obstacle or a wall.

    Input ports:
        configuration (5): the robot's q (the true configuration in simulation).
    Output ports:
        footprint_clearance (1): the distance (m); it feeds through from the configuration.

    Witness ``footprint_touches_obstacle``: the clearance going from positive to 0. Its
    publish event ends the simulation at that instant (EventStatus ReachedTermination with
    the message COLLISION); the run's simulator isolates the instant to the context's
    accuracy. A run that starts touching never crosses from positive, so the scenario's
    validation (a start in collision is rejected) is what keeps that out.

    Args:
        obstacles: the shapely polygons the footprint must keep off (un-inflated).
        workspace: (x_min, y_min, x_max, y_max) of the walls.
        params: all parameters (``robot`` is used).
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(self, obstacles, workspace, params: Params | None = None):
        super().__init__()
        self._params = params if params is not None else Params()
        obstacles = list(obstacles)
        self._obstacles = shapely.union_all(obstacles) if obstacles else None
        self._workspace = tuple(float(v) for v in workspace)
        self._q_port = self.DeclareVectorInputPort("configuration", 5)
        self._last_clearance: tuple[bytes, np.ndarray] | None = (
            None  # (q bytes, clearance) of the last calculation
        )
        self._clearance_port = self.DeclareVectorOutputPort(
            "footprint_clearance", 1, weak_callback(self._calc_clearance)
        )
        self._witness = self.MakeWitnessFunction(
            "footprint_touches_obstacle",
            WitnessFunctionDirection.kPositiveThenNonPositive,
            weak_callback(self._witness_value),
            PublishEvent(weak_callback(self._on_touch)),
        )

    def clearance(self, configurations) -> np.ndarray:
        """(n,) clearances (m) of configurations (n, 5) in this system's arena."""
        return footprint_clearances(configurations, self._obstacles, self._workspace, self._params)

    def _calc_clearance(self, context, output: BasicVector):
        q = np.asarray(self._q_port.Eval(context), dtype=float)
        # The witness asks at the end of every integrator step, and a robot held still (a
        # stiffness transition: most of a reshaping run) keeps exactly the same q over many
        # steps, while Drake's cache of this port is invalidated by every step. The clearance
        # is a function of q alone, so the last one is kept with its q (no run's memory: it
        # holds for any context).
        key = q.tobytes()
        last = self._last_clearance
        if last is None or last[0] != key:
            last = (key, self.clearance(q))
            self._last_clearance = last
        output.SetFromVector(last[1])

    def _witness_value(self, context) -> float:
        return float(self._clearance_port.Eval(context)[0])

    def DoGetWitnessFunctions(self, context):
        return [self._witness]

    def _on_touch(self, context, event):
        return EventStatus.ReachedTermination(self, COLLISION)
