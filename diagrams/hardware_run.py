"""``twosr run``: the closed loop on the real robot (or its bench twin), in real time.

The same diagram as ``twosr simulate`` with the hardware station swapped in, run by the same
loop (``run_loop.run_and_report``, ``simulation.run_diagram``). This module holds what only the
robot has: ``Robot``, the serial link and the motion-capture stream opened and closed
together, checked and armed; and the report of a run on it. The run:

- refuses to move the robot unless armed (the CLI's ``--arm``): ``Robot.check_setup`` sends
  stop frames only; the checked framing's arm frame goes out only in ``Robot.arm``, right
  before the first command (the firmware watchdog counts from it);
- stops on the goal, the time budget, a latched hardware fault (the robot is already
  stopped by then; the run ends one second later so the log shows it), or a stop request
  (SIGINT/SIGTERM in the CLI); in every case the stop frame is sent last;
- writes its log incrementally: every ``simulation.LOG_FLUSH_S`` of wall time the new samples
  are appended to ``log.csv`` (JOURNAL_NAME; flushed to disk), so a crash loses at most that
  much.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from twosr_drake.diagrams.simulation import SimulationLog
from twosr_drake.errors import ConfigError
from twosr_drake.scenario import Scenario
from twosr_drake.scenario_view import ScenarioView

JOURNAL_NAME = "log.csv"
"""The log a run on the robot writes as it goes (diagrams/incremental_log.py), in its folder."""


class Robot:
    """The real robot for one run: its LUs' serial link and its motion-capture stream.

    Made by ``Robot.open``; the errors name ``twosr run``'s options (``--port``,
    ``--mocap``), which is where a user fixes them.
    """

    def __init__(self, scenario: Scenario, link, source, mocap_url: str):
        self.hardware = scenario.params.hardware
        self.link = link
        self.source = source
        self.mocap_url = mocap_url
        self.interface = None
        """The station's LUHardwareInterface once ``station`` built it."""

    @classmethod
    @contextlib.contextmanager
    def open(cls, scenario: Scenario, *, mocap_url: str) -> Iterator[Robot]:
        """Open the link (``params.hardware.serial_port``, ``framing``) and start the NatNet
        stream at ``mocap_url``; both are closed on exit."""
        from twosr_drake.hardware_interface.link import LinkError, LULink
        from twosr_drake.hardware_interface.natnet_source import NatNetMarkerSource

        hw = scenario.params.hardware
        try:
            source = NatNetMarkerSource.from_url(mocap_url, hw)
        except ValueError as e:
            raise ConfigError("--mocap", str(e)) from None
        try:
            link = LULink.open(scenario.params)
        except LinkError as e:
            source.close()
            raise ConfigError("--port", str(e)) from None
        try:
            try:
                source.start()
            except TimeoutError:
                raise ConfigError("--mocap", f"no NatNet server answers at {mocap_url}") from None
            yield cls(scenario, link, source, mocap_url)
        finally:
            source.close()
            link.close()

    def check_setup(self) -> str:
        """Stop frames only (the robot is left exactly as it is, stopped): the line saying
        whether temperatures arrive and what the motion capture streams."""
        from twosr_drake.hardware_interface.link import LULink

        self.link.send(LULink.stop_command(self.hardware.agent_id))
        link_ok = self.link.wait_for_telemetry(self.hardware.link_timeout_s)
        return (
            f"link {self.hardware.serial_port}: "
            f"{'temperatures arriving' if link_ok else 'NO temperatures'}; mocap "
            f"{self.mocap_url}: {self.source.frame_rate_hz:.0f} Hz, "
            f"{self.source.frames_received} frames, {self.source.frames_incomplete} incomplete"
        )

    def station(self, view: ScenarioView):
        """The hardware station on this link and stream (diagrams/station.py) of the run's view
        (RunPlan.view)."""
        from twosr_drake.diagrams.station import MakeRobotStation, hardware_interface

        station = MakeRobotStation(view, hardware=True, link=self.link, marker_source=self.source)
        self.interface = hardware_interface(station)
        return station

    def arm(self) -> None:
        """A stop frame first (it also tells a checked LU which framing to report in), the
        robot's first temperatures, then the arm frame: right before the first command."""
        from twosr_drake.hardware_interface.link import LULink

        hw = self.hardware
        self.link.send(LULink.stop_command(hw.agent_id))
        if not self.link.wait_for_telemetry(hw.link_timeout_s):
            raise ConfigError(
                "--port",
                f"no temperatures from both LUs on {hw.serial_port} within "
                f"{hw.link_timeout_s} s (robot off, wrong port or framing?)",
            )
        self.link.arm(hw.agent_id)

    def transport_lines(self) -> tuple[str, ...]:
        """The motion-capture and serial-link counters of the run, for its report."""
        stats, source, hw = self.link.stats, self.source, self.hardware
        return (
            f"motion capture {self.mocap_url}: {source.frame_rate_hz:.0f} Hz at the end, "
            f"{source.frames_received} frames, {source.frames_dropped} dropped, "
            f"{source.frames_incomplete} without the full marker layout",
            f"serial link {hw.serial_port} ({hw.framing}): {stats.messages} messages, "
            f"{stats.malformed} malformed, {stats.crc_errors} CRC errors, "
            f"{stats.sequence_gaps} sequence gaps, {stats.bytes_discarded} bytes discarded",
        )


def write_hardware_report(
    log: SimulationLog,
    diagram,
    scenario,
    out_dir: Path,
    *,
    fault: str = "",
    transport_lines: tuple[str, ...] = (),
    listed: tuple[Path, ...] = (),
    waypoints=None,
) -> list[Path]:
    """Report of a hardware run, as ``twosr simulate``'s (diagrams/report.write_report: the
    same summary.md with units, final error, clearance and every file listed) with the
    figures of what the robot measures (report.MEASURED_FIGURES). ``fault`` and
    ``transport_lines`` (motion-capture rate, serial decoder counts) are outcome lines;
    ``listed`` are files of the run already in out_dir (scenario.yaml, run.yaml), log.csv is
    listed too."""
    from twosr_drake.diagrams.report import MEASURED_FIGURES, write_report

    out_dir = Path(out_dir)
    notes = [
        "hardware run (twosr run): configuration from motion capture, temperatures from the LUs"
    ]
    notes += [f"hardware fault: {fault}"] if fault else []
    notes += list(transport_lines)
    if not len(log.time):
        summary = out_dir / "summary.md"
        summary.write_text(
            "\n".join(
                [f"# {scenario.name}: {log.termination} before the first logged sample", ""]
                + [f"- {n}" for n in notes]
            )
            + "\n"
        )
        from twosr_drake.diagrams.mcap_log import write_run_mcap

        # The MCAP of a run without samples still holds its fault, if any.
        return [*write_run_mcap(log, scenario, out_dir, waypoints=waypoints, fault=fault), summary]
    return write_report(
        log,
        diagram,
        scenario,
        out_dir,
        plan_files=[out_dir / JOURNAL_NAME, *listed],
        figures=MEASURED_FIGURES,
        notes=notes,
        waypoints=waypoints,
        fault=fault,
    )
