"""Time to target of each shape strategy (ControlParams.shape_strategy), closed loop.

Plant, thermal bridge, stiffness FSM, Motion & Morphology controller and mode-switched MPC,
wired here directly (the project's scenario diagram lives in twosr_drake.diagrams). The
targets need both segments shaped: some lie on mode 11's reachable curve (similar
curvatures), some do not (opposite signs). The robot starts straight and cold.

    .venv/bin/python benchmarks/soften_strategy.py [--budget 600]
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import ConstantVectorSource

from twosr_drake.params import Params
from twosr_drake.systems.mm_controller import MotionMorphologyController
from twosr_drake.systems.mpc import ModeSwitchedMPC
from twosr_drake.systems.plant import HybridKinematicPlant
from twosr_drake.systems.stiffness_fsm import StiffnessFSM
from twosr_drake.systems.thermal_bridge import ThermalBridge

TARGETS = {
    "on-curve (8, 8)": [0.10, 0.05, 0.3, 8.0, 8.0],
    "on-curve (-12, -10)": [-0.05, 0.10, -0.5, -12.0, -10.0],
    "off-curve (10, -10)": [0.10, -0.05, 0.2, 10.0, -10.0],
    "off-curve (-6, 14)": [0.0, 0.15, 1.0, -6.0, 14.0],
}
STRATEGIES = ("sequential", "pipelined", "simultaneous", "auto")


def build_loop(params: Params, goal, q0=None):
    """The closed loop; returns (diagram, systems by name)."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", HybridKinematicPlant(params.robot, initial_configuration=q0))
    thermal = builder.AddNamedSystem("thermal", ThermalBridge(params.thermal))
    fsm = builder.AddNamedSystem("fsm", StiffnessFSM(params.fsm))
    controller = builder.AddNamedSystem("controller", MotionMorphologyController(params))
    mpc = builder.AddNamedSystem("mpc", ModeSwitchedMPC(params))
    goal_source = builder.AddNamedSystem("goal", ConstantVectorSource(np.asarray(goal, float)))
    connect = builder.Connect
    connect(fsm.GetOutputPort("heater_duty"), thermal.GetInputPort("heater_duty"))
    connect(thermal.GetOutputPort("sensor_temperature"), fsm.GetInputPort("sensor_temperature"))
    connect(thermal.GetOutputPort("stiffness"), plant.GetInputPort("stiffness"))
    connect(controller.GetOutputPort("stiffness_request"), fsm.GetInputPort("stiffness_request"))
    connect(plant.GetOutputPort("configuration"), controller.GetInputPort("configuration"))
    connect(goal_source.get_output_port(), controller.GetInputPort("goal_configuration"))
    connect(fsm.GetOutputPort("believed_stiffness"), controller.GetInputPort("believed_stiffness"))
    connect(fsm.GetOutputPort("transition_in_progress"),
            controller.GetInputPort("transition_in_progress"))
    connect(plant.GetOutputPort("configuration"), mpc.GetInputPort("configuration"))
    for name in ("reference_configuration", "mode", "hold"):
        connect(controller.GetOutputPort(name), mpc.GetInputPort(name))
    connect(mpc.GetOutputPort("velocity_command"), plant.GetInputPort("velocity_command"))
    diagram = builder.Build()
    return diagram, dict(plant=plant, thermal=thermal, fsm=fsm, controller=controller, mpc=mpc)


@dc.dataclass
class Run:
    reached: bool
    time_s: float
    transitions: int
    wall_s: float
    max_wheel: float


def run(params: Params, goal, budget_s: float, q0=None) -> Run:
    """Simulate until target_reached or the budget; count FSM state changes per segment."""
    diagram, systems = build_loop(params, goal, q0)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    context.SetAccuracy(1e-4)
    controller, plant, fsm = systems["controller"], systems["plant"], systems["fsm"]
    tally = {"changes": 0, "last": None, "max_wheel": 0.0}

    def monitor(root):
        believed = tuple(fsm.GetOutputPort("believed_stiffness").Eval(
            fsm.GetMyContextFromRoot(root)))
        if tally["last"] is not None:
            tally["changes"] += sum(a != b for a, b in zip(believed, tally["last"]))
        tally["last"] = believed
        wheels = plant.GetOutputPort("wheel_velocities").Eval(plant.GetMyContextFromRoot(root))
        tally["max_wheel"] = max(tally["max_wheel"], float(np.max(np.abs(wheels))))
        reached = controller.GetOutputPort("target_reached").Eval(
            controller.GetMyContextFromRoot(root))[0]
        if reached > 0.5:
            return EventStatus.ReachedTermination(diagram, "target reached")
        return EventStatus.DidNothing()

    simulator.set_monitor(monitor)
    start = time.perf_counter()
    simulator.AdvanceTo(budget_s)
    t = context.get_time()
    reached = controller.GetOutputPort("target_reached").Eval(
        controller.GetMyContextFromRoot(context))[0] > 0.5
    return Run(bool(reached), t, tally["changes"], time.perf_counter() - start, tally["max_wheel"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=float, default=600.0, help="simulated time budget (s)")
    parser.add_argument("--strategies", nargs="*", default=list(STRATEGIES))
    args = parser.parse_args()
    print(f"{'target':22s} {'strategy':13s} {'reached':>7s} {'t (s)':>7s} {'changes':>7s} "
          f"{'max |w|':>7s} {'wall (s)':>8s}")
    totals = {s: 0.0 for s in args.strategies}
    for name, goal in TARGETS.items():
        for strategy in args.strategies:
            params = Params()
            params.control.shape_strategy = strategy
            r = run(params, goal, args.budget)
            totals[strategy] += r.time_s
            print(f"{name:22s} {strategy:13s} {str(r.reached):>7s} {r.time_s:7.1f} "
                  f"{r.transitions:7d} {r.max_wheel:7.2f} {r.wall_s:8.2f}", flush=True)
    print("total time to target over the targets:",
          ", ".join(f"{s} {t:.0f} s" for s, t in totals.items()))


if __name__ == "__main__":
    main()
