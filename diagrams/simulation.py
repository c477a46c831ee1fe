"""The full simulation diagram of a scenario, and a headless run that returns its log."""

from __future__ import annotations

import dataclasses as dc
import time
from pathlib import Path
from typing import Callable

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from twosr_drake.diagrams.station import MakeRobotStation
from twosr_drake.scenario import Scenario

LOG_PERIOD_S = 0.05
"""Sampling period of the simulation log (s): 20 Hz resolves the 10 Hz control commands."""


def _schedule_sources(builder: DiagramBuilder, scenario: Scenario):
    """ZOH trajectory sources replaying the scenario's velocity and stiffness schedule."""
    steps = scenario.schedule
    breaks = np.concatenate([[0.0], np.cumsum([s.duration_s for s in steps])])
    # ZeroOrderHold takes one sample per break; the last one only closes the final step.
    velocity = np.array([s.velocity_command for s in steps] + [steps[-1].velocity_command]).T
    stiffness = np.array([s.stiffness for s in steps] + [steps[-1].stiffness]).T
    velocity_source = builder.AddNamedSystem(
        "velocity_schedule", TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks, velocity)))
    stiffness_source = builder.AddNamedSystem(
        "stiffness_schedule", TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks, stiffness)))
    return velocity_source.get_output_port(), stiffness_source.get_output_port()


def make_simulation_diagram(scenario: Scenario, *, controller: str = "schedule"):
    """Build the named simulation diagram of a scenario.

    Args:
        scenario: the run to simulate.
        controller: "schedule" replays ``scenario.schedule`` open loop.

    Returns:
        (diagram, loggers): the Diagram named after the scenario, and a dict from log field
        name to the VectorLogSink that records it.
    """
    if controller != "schedule":
        raise ValueError(f"unknown controller {controller!r}; choose 'schedule'")
    if not scenario.schedule:
        raise ValueError(f"scenario {scenario.name!r} has no schedule to replay")
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeRobotStation(scenario))
    velocity, stiffness = _schedule_sources(builder, scenario)
    builder.Connect(velocity, station.GetInputPort("velocity_command"))
    builder.Connect(stiffness, station.GetInputPort("stiffness"))
    logged = {
        "configuration": station.GetOutputPort("configuration"),
        "wheel_velocities": station.GetOutputPort("wheel_velocities"),
        "velocity_command": velocity,
        "stiffness": stiffness,
    }
    loggers = {}
    for name, port in logged.items():
        logger = LogVectorOutput(port, builder, LOG_PERIOD_S)
        logger.set_name(f"log_{name}")
        loggers[name] = logger
    diagram = builder.Build()
    diagram.set_name(f"twosr_{scenario.name}")
    return diagram, loggers


@dc.dataclass
class SimulationLog:
    """Time-aligned arrays of one run; every array's first axis matches ``time``.

    Fields:
        time: sample times (s).
        signals: name -> array (n_samples, width), e.g. ``configuration`` (n, 5).
        termination: why the run ended ("schedule_complete", "goal_reached", "time_budget").
        wall_time_s: wall-clock time of the simulation.
        scenario_name: the scenario's name.
    """

    time: np.ndarray
    signals: dict[str, np.ndarray]
    termination: str
    wall_time_s: float
    scenario_name: str

    def __getattr__(self, name):
        signals = self.__dict__.get("signals", {})
        if name in signals:
            return signals[name]
        raise AttributeError(name)

    @property
    def realtime_factor(self) -> float:
        simulated = float(self.time[-1] - self.time[0]) if len(self.time) else 0.0
        return simulated / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, time=self.time, termination=self.termination,
                            wall_time_s=self.wall_time_s, scenario_name=self.scenario_name,
                            **self.signals)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "SimulationLog":
        data = np.load(path, allow_pickle=False)
        meta = {"time", "termination", "wall_time_s", "scenario_name"}
        return cls(time=data["time"], signals={k: data[k] for k in data.files if k not in meta},
                   termination=str(data["termination"]), wall_time_s=float(data["wall_time_s"]),
                   scenario_name=str(data["scenario_name"]))


def _collect(loggers, root_context) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    logs = {name: logger.FindLog(root_context) for name, logger in loggers.items()}
    times = next(iter(logs.values())).sample_times()
    signals = {}
    for name, log in logs.items():
        data = log.data().T
        # Every sink shares the same periodic publish, so the samples line up.
        signals[name] = data[: len(times)]
    return times, signals


def simulate(scenario: Scenario, duration_s: float | None = None, *, controller: str = "schedule",
             progress: Callable[[float, float], None] | None = None) -> SimulationLog:
    """Simulate a scenario headlessly and return its log.

    Args:
        scenario: the run.
        duration_s: simulated time budget; default the schedule's length for a replay.
        controller: see make_simulation_diagram.
        progress: called as progress(t_s, end_s) about once per simulated second.
    """
    diagram, loggers = make_simulation_diagram(scenario, controller=controller)
    end_s = duration_s if duration_s is not None else scenario.schedule_duration_s()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    context = simulator.get_mutable_context()
    # Witness functions (the chain stop) need an accuracy in the context to be isolated in time.
    context.SetAccuracy(scenario.simulator_config.accuracy)
    simulator.Initialize()
    wall_start = time.perf_counter()
    t = context.get_time()
    while t < end_s:
        t = min(end_s, t + 1.0)
        simulator.AdvanceTo(t)
        if progress is not None:
            progress(t, end_s)
    wall = time.perf_counter() - wall_start
    times, signals = _collect(loggers, context)
    return SimulationLog(time=times, signals=signals, termination="schedule_complete",
                         wall_time_s=wall, scenario_name=scenario.name)
