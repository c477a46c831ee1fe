"""The A -> B -> C task of paper 5: traverse, full-body grasp, transport (pure logic, no system).

    plan = grasp_plan(scenario)             # GraspPlan of the scenario's object and transport
    traverse = traverse_scenario(scenario)  # the same scenario with the approach as its goal

Phases (the ``task_phase`` signal): 0 traverse (VMMP to the approach configuration),
1 pre-grasp (soften, conform, solidify, rigid to the pre-grasp pose), 2 final contact (rigid,
in to the final-contact pose until the bridge touches the object), 3 transport (the
object-frame MPC pushes the object along the path), 4 done.
"""

from __future__ import annotations

import copy
import enum
import math

import numpy as np

from twosr_drake.control.transport import ReferencePath, bezier_path
from twosr_drake.grasping import GraspPlan, plan_grasp


class TaskPhase(enum.IntEnum):
    """The task's phase; the value is the ``task_phase`` signal."""

    TRAVERSE = 0
    PREGRASP = 1
    FINAL_CONTACT = 2
    TRANSPORT = 3
    DONE = 4


def transport_heading_rad(scenario) -> float:
    """psi_0: heading of the transport path at its start (first toward second control point)."""
    p = np.asarray(scenario.transport.control_points, dtype=float)
    return math.atan2(*(p[1] - p[0])[::-1])


def reference_path(scenario) -> ReferencePath:
    """The sampled Bezier reference path of the scenario's transport block."""
    return ReferencePath.from_points(bezier_path(scenario.transport.control_points,
                                                 scenario.params.transport.path_samples))


def grasp_plan(scenario) -> GraspPlan:
    """The grasp of the scenario's manipulandum for its transport path (raises GraspError)."""
    m = scenario.manipulandum
    return plan_grasp(m.outline, m.pose, transport_heading_rad(scenario),
                      robot=scenario.params.robot, grasp=scenario.params.grasp,
                      obstacles=scenario.obstacle_polygons())


def traverse_scenario(scenario, plan: GraspPlan | None = None):
    """A copy of a grasp scenario whose goal is the approach configuration (task A's target).

    A scenario without a grasp goal is returned unchanged.
    """
    if not scenario.goal.grasp:
        return scenario
    plan = plan if plan is not None else grasp_plan(scenario)
    out = copy.deepcopy(scenario)
    out.goal.grasp = False
    out.goal.configuration = plan.approach.tolist()
    out.transport = None
    return out
