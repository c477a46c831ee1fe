"""The closed loop's wiring, in one place: the stiffness FSM on the station's heaters, and the
M&M controller feeding the mode-switched MPC (paper Fig. 2).

    fsm = add_stiffness_fsm(builder, station, params)
    estimator, mm, mpc = add_controllers(builder, fsm, params)
    builder.Connect(measured_configuration, estimator.GetInputPort("measured_configuration"))

``simulation.make_simulation_diagram`` (every run) and ``grasp_rollout.bend_diagram`` (the bend
into the grasp shape, rolled out while a run is prepared) build their loops with these; what
drives the wheels and what sets the goal are theirs. Both import this module, which imports
neither, so preparing a run still does not import the simulation.
"""

from __future__ import annotations

from typing import Any

from pydrake.systems.framework import DiagramBuilder

from twosr_drake.params import Params
from twosr_drake.systems.curvature_estimator import CurvatureEstimator
from twosr_drake.systems.mm_controller import MotionMorphologyController
from twosr_drake.systems.mpc import ModeSwitchedMPC
from twosr_drake.systems.stiffness_fsm import StiffnessFSM


def add_stiffness_fsm(builder: DiagramBuilder, station: Any, params: Params) -> Any:
    """The ``stiffness_fsm`` (StiffnessFSM) reading the station's sensor temperatures and
    driving its heaters; its ``stiffness_request`` input is the caller's to connect."""
    fsm = builder.AddNamedSystem("stiffness_fsm", StiffnessFSM(params.fsm, params.thermal))
    builder.Connect(
        station.GetOutputPort("sensor_temperature"), fsm.GetInputPort("sensor_temperature")
    )
    builder.Connect(fsm.GetOutputPort("heater_duty"), station.GetInputPort("heater_duty"))
    return fsm


def add_controllers(builder: DiagramBuilder, fsm: Any, params: Params) -> tuple[Any, Any, Any]:
    """The ``curvature_estimator`` (CurvatureEstimator), the ``mm_controller``
    (MotionMorphologyController) and the ``mpc`` (ModeSwitchedMPC), wired to each other and to
    ``fsm``: both controllers act on the estimator's one curvature estimate. The estimator's
    ``measured_configuration`` (the station's, or a mocap sensor added after them), the
    controller's goal and the MPC's velocity command are the caller's to connect."""
    estimator = builder.AddNamedSystem("curvature_estimator", CurvatureEstimator(params))
    mm = builder.AddNamedSystem("mm_controller", MotionMorphologyController(params))
    mpc = builder.AddNamedSystem("mpc", ModeSwitchedMPC(params))
    for target in (mm, mpc):
        builder.Connect(
            estimator.GetOutputPort("estimated_configuration"), target.GetInputPort("configuration")
        )
    builder.Connect(estimator.GetOutputPort("curvature_std"), mm.GetInputPort("curvature_std"))
    builder.Connect(
        mpc.GetOutputPort("velocity_command"), estimator.GetInputPort("velocity_command")
    )
    builder.Connect(mm.GetOutputPort("mode"), estimator.GetInputPort("mode"))
    for name in ("believed_stiffness", "transition_in_progress"):
        builder.Connect(fsm.GetOutputPort(name), mm.GetInputPort(name))
    builder.Connect(mm.GetOutputPort("stiffness_request"), fsm.GetInputPort("stiffness_request"))
    for name in ("reference_configuration", "mode", "hold"):
        builder.Connect(mm.GetOutputPort(name), mpc.GetInputPort(name))
    return estimator, mm, mpc
