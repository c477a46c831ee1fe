"""``twosr run``: the closed loop on the real robot (or its bench twin), in real time.

The same diagram as ``twosr simulate`` with the hardware station swapped in. The run:

- refuses to move the robot unless armed (``arm=True``, the CLI's ``--arm``); the checked
  framing's arm frame goes out only then;
- stops on the goal, the time budget, a latched hardware fault (the robot is already
  stopped by then; the run ends one second later so the log shows it), or a stop request
  (SIGINT/SIGTERM in the CLI); in every case the stop frame is sent last;
- writes its log incrementally: every LOG_FLUSH_S of wall time the new samples are appended
  to ``log.csv`` (and flushed to disk), so a crash loses at most that much; the report is then
  produced from that file.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from pydrake.systems.analysis import Simulator, SimulatorStatus
from pydrake.systems.framework import EventStatus

from twosr_drake.diagrams.incremental_log import IncrementalLog, read_incremental_log
from twosr_drake.diagrams.simulation import GOAL_REACHED_PORT, SimulationLog, diagram_loggers

CHUNK_S = 0.1
"""Simulated (= wall) time between checks of the stop request."""

LOG_FLUSH_S = 1.0
"""The incremental log is appended this often: a crash loses at most this much."""

FAULT_LINGER_S = 1.0
"""After a hardware fault the run goes on this long (robot stopped) so the log shows it."""


def run_on_hardware(diagram, scenario, end_s: float, out_dir: Path, *,
                    stop_requested: Callable[[], bool] = lambda: False) -> tuple[SimulationLog, str]:
    """Run a closed-loop diagram whose station is the hardware station, in real time.

    Returns the log read back from ``out_dir/log.csv`` (its termination is "goal_reached",
    "time_budget", "hardware_fault" or "stopped") and the latched fault ("NAME: reason", or
    "" if none).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    log_path = out_dir / "log.csv"
    if log_path.exists():
        log_path.unlink()
    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(1.0)
    context = simulator.get_mutable_context()
    interface = diagram.GetSubsystemByName("station").GetSubsystemByName("hardware_interface")
    goal = diagram.GetOutputPort(GOAL_REACHED_PORT)
    simulator.set_monitor(lambda root: EventStatus.ReachedTermination(diagram, "goal reached")
                          if goal.Eval(root)[0] > 0.5 else EventStatus.DidNothing())
    log = IncrementalLog(log_path, diagram_loggers(diagram))
    termination, fault_at = "time_budget", None
    wall_start = time.perf_counter()
    next_flush = wall_start + LOG_FLUSH_S
    try:
        simulator.Initialize()
        t = context.get_time()
        while t < end_s:
            status = simulator.AdvanceTo(min(end_s, t + CHUNK_S))
            t = context.get_time()
            if time.perf_counter() >= next_flush:
                log.append(context)
                next_flush += LOG_FLUSH_S
            if status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition:
                termination = "goal_reached"
                break
            if stop_requested():
                termination = "stopped"
                break
            if fault_at is None and interface.GetFault(interface.GetMyContextFromRoot(context)):
                fault_at = t
            if fault_at is not None and t >= fault_at + FAULT_LINGER_S:
                termination = "hardware_fault"
                break
    finally:
        # The legacy firmware keeps executing its last frame: always leave the robot stopped.
        interface.SendStop()
        # The periodic log sample of the last instant was taken before that instant's
        # measurement (a publish precedes the updates of its time): one more, forced, so the
        # log ends on the measurement the run ended on.
        diagram.ForcedPublish(context)
        log.append(context)
    result = read_incremental_log(log_path, termination=termination,
                                  wall_time_s=time.perf_counter() - wall_start,
                                  scenario_name=scenario.name)
    interface_context = interface.GetMyContextFromRoot(context)
    fault = interface.GetFault(interface_context)
    return result, (f"{fault.name}: {interface.GetFaultReason(interface_context)}" if fault else "")


def write_hardware_report(log: SimulationLog, diagram, scenario, out_dir: Path, *,
                          fault: str = "", transport_lines: tuple[str, ...] = (),
                          listed: tuple[Path, ...] = (), waypoints=None) -> list[Path]:
    """Report of a hardware run, as ``twosr simulate``'s (diagrams/report.write_report: the
    same summary.md with units, final error, clearance and every file listed) with the
    figures of what the robot measures (report.MEASURED_FIGURES). ``fault`` and
    ``transport_lines`` (motion-capture rate, serial decoder counts) are outcome lines;
    ``listed`` are files of the run already in out_dir (scenario.yaml, run.yaml), log.csv is
    listed too."""
    from twosr_drake.diagrams.report import MEASURED_FIGURES, write_report

    out_dir = Path(out_dir)
    notes = ["hardware run (twosr run): configuration from motion capture, temperatures from the LUs"]
    notes += [f"hardware fault: {fault}"] if fault else []
    notes += list(transport_lines)
    if not len(log.time):
        summary = out_dir / "summary.md"
        summary.write_text("\n".join([f"# {scenario.name}: {log.termination} before the first "
                                       "logged sample", ""] + [f"- {n}" for n in notes]) + "\n")
        from twosr_drake.diagrams.mcap_log import write_run_mcap

        # The MCAP of a run without samples still holds its fault, if any.
        return [*write_run_mcap(log, scenario, out_dir, waypoints=waypoints, fault=fault), summary]
    return write_report(log, diagram, scenario, out_dir, plan_files=[out_dir / "log.csv", *listed],
                        figures=MEASURED_FIGURES, notes=notes, waypoints=waypoints, fault=fault)
