"""The one run loop (issue 18 item 2): a stop request ends a simulated run as it ends one on the
robot (tests/hardware_interface/test_emulator_bench.py sends the robot's SIGTERM), and the
report is still written. The robot's own runs go through the same run_and_report."""

from __future__ import annotations

import os
import signal

from twosr_drake.diagrams.run_loop import run_and_report
from twosr_drake.diagrams.simulation import STOPPED
from twosr_drake.run_plan import prepare_run
from twosr_drake.scenario import load_scenario

STOP_AT_S = 1.0
"""Simulated time at which the test interrupts itself."""


def test_sigint_stops_a_simulated_run_at_the_next_step_and_the_report_is_written(tmp_path):
    run = prepare_run(load_scenario("open_floor"), duration_s=30.0)
    before = signal.getsignal(signal.SIGINT)
    sent = []

    def interrupt(t_s: float, _end_s: float) -> None:
        if t_s >= STOP_AT_S and not sent:
            sent.append(t_s)
            os.kill(os.getpid(), signal.SIGINT)

    outcome = run_and_report(run, tmp_path, progress=interrupt, stop_on_signals=True)
    assert outcome.log.termination == STOPPED
    # The stop is asked after every step: the run ends one control period after the signal
    # at most (an integrator step is never longer), not at the next progress report.
    assert sent[0] <= outcome.log.time[-1] <= sent[0] + run.scenario.params.control.control_period_s
    summary = (tmp_path / "summary.md").read_text()
    assert "stopped on request" in summary
    assert {"log.npz", "summary.md"} <= {f.name for f in outcome.files}
    # The process's own handler is back once the run is over.
    assert signal.getsignal(signal.SIGINT) is before
