"""One run of a prepared scenario, simulated or on the robot: diagram, loop, report.

``twosr simulate`` and ``twosr run`` both call ``run_and_report``::

    run = prepare_run(load_scenario("heart_1"))         # twosr_drake/run_plan.py: plans, budget
    outcome = run_and_report(run, "out")                # simulated
    with Robot.open(scenario, mocap_url=url) as robot:  # diagrams/hardware_run.py
        outcome = run_and_report(run, "out", robot=robot, stop_on_signals=True)

It builds the run's diagram (the robot's station swapped in on the robot), arms the robot
right before the loop, runs the one loop of both (``simulation.run_diagram``: pacing, stop
requests, the stop frame, the log and the robot's log.csv journal) and writes the report
(``report.write_report``; on the robot ``hardware_run.write_hardware_report``). The loop lives
in diagrams/simulation.py beside ``simulate()``, which calls it too; this module sits above
both.
"""

from __future__ import annotations

import contextlib
import dataclasses as dc
import signal
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from pydrake.systems.framework import Diagram

from twosr_drake.diagrams.simulation import SimulationLog, make_simulation_diagram, run_diagram
from twosr_drake.run_plan import RunPlan

if TYPE_CHECKING:
    from twosr_drake.diagrams.hardware_run import Robot


class StopOnSignals:
    """While entered, SIGINT and SIGTERM request a stop instead of ending the process: the run
    loop then ends the run ("stopped"), stops the robot, and the report is still written.
    Calling it answers whether a stop was requested; the previous handlers come back on exit.
    Python runs signal handlers in the main thread only, so the CLI enters it, never a
    sweep's worker."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.requested = False
        self._previous: dict = {}

    def _request(self, _signum, _frame) -> None:
        self.requested = True

    def __call__(self) -> bool:
        return self.requested

    def __enter__(self) -> StopOnSignals:
        self._previous = {s: signal.signal(s, self._request) for s in self.SIGNALS}
        return self

    def __exit__(self, *_exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)


@dc.dataclass(frozen=True)
class RunOutcome:
    """What a run left: its log, its diagram, the files of its report, its latched hardware
    fault ("NAME: reason"; "" when none or simulated)."""

    log: SimulationLog
    diagram: Diagram
    files: list[Path]
    fault: str = ""


def run_and_report(
    run: RunPlan,
    out_dir: str | Path,
    *,
    robot: Robot | None = None,
    meshcat=None,
    realtime_rate: float | None = None,
    progress: Callable[[float, float], None] | None = None,
    stop_on_signals: bool = False,
    listed: Sequence[Path] = (),
    animation: bool = False,
    animation_speed: float | None = None,
) -> RunOutcome:
    """Build the run's diagram, run it for ``run.time_budget_s`` and write its report.

    Args:
        run: from ``run_plan.prepare_run``.
        out_dir: the report's folder (created if needed).
        robot: the real robot (``hardware_run.Robot.open``); None simulates.
        meshcat: a live view (make_simulation_diagram's ``meshcat``).
        realtime_rate, progress: see ``simulation.run_diagram`` (the robot runs at 1).
        stop_on_signals: SIGINT and SIGTERM end the run, and the report is written
            (StopOnSignals: from the main thread only).
        listed: files of the run already in out_dir for summary.md to list (scenario.yaml,
            the plan's figures, run.yaml).
        animation, animation_speed: a simulated run's animation.html (report.write_report).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    station = None if robot is None else robot.station(run.view)
    diagram = make_simulation_diagram(run, station=station, meshcat=meshcat)
    journal = None
    if robot is not None:
        from twosr_drake.diagrams.hardware_run import JOURNAL_NAME
        from twosr_drake.diagrams.incremental_log import IncrementalLog
        from twosr_drake.diagrams.simulation import diagram_loggers

        (out_dir / JOURNAL_NAME).unlink(missing_ok=True)
        journal = IncrementalLog(out_dir / JOURNAL_NAME, diagram_loggers(diagram))
    # Entered before the arm frame: a Ctrl-C from then on stops the robot through the loop.
    with StopOnSignals() if stop_on_signals else contextlib.nullcontext() as stop:
        if robot is not None:
            robot.arm()
        result = run_diagram(
            diagram,
            run.view,
            run.time_budget_s,
            progress=progress,
            realtime_rate=realtime_rate,
            stop_requested=stop,
            journal=journal,
        )
    log, fault = result.log, result.fault
    waypoints = None if run.vmmp_plan is None else run.vmmp_plan.waypoints
    if robot is None:
        from twosr_drake.diagrams.report import write_report

        files = write_report(
            log,
            diagram,
            run.scenario,
            out_dir,
            plan_files=listed,
            animation=animation,
            animation_speed=animation_speed,
            waypoints=waypoints,
        )
    else:
        from twosr_drake.diagrams.hardware_run import write_hardware_report

        files = write_hardware_report(
            log,
            diagram,
            run.scenario,
            out_dir,
            fault=fault,
            waypoints=waypoints,
            transport_lines=robot.transport_lines(),
            listed=tuple(listed),
        )
    return RunOutcome(log=log, diagram=diagram, files=files, fault=fault)
