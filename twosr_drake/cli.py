"""The ``twosr`` command line: simulate scenarios and write their reports.

Like Drake's ``hardware_sim`` example, a run names a scenario file (or a scenario shipped with
the package, by name), optionally a scenario within it, and inline YAML overrides applied on
top.

Every subcommand with ``--out`` gets its folder checked, locked and cleaned before it runs
(``twosr_drake.run_folder.RunFolder``; ``args.out`` then points at the folder to write, which
may be a fresh timestamped subfolder) and ends by writing ``run.yaml`` there. A subcommand
lists the files it wrote in ``args.folder.files``, sets ``args.folder.outcome`` and returns
one of the exit statuses below. Messages go through the ``twosr`` logger (``-q``/``-v``).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twosr_drake import __version__
from twosr_drake.errors import ConfigError
from twosr_drake.planning.errors import PlanningError

if TYPE_CHECKING:
    from twosr_drake.diagrams.simulation import SimulationLog
    from twosr_drake.scenario import Scenario
    from twosr_drake.scenario_view import ScenarioView

EXIT_OK = 0
"""The goal (or the task, or the schedule) was reached; a plan or a report was made."""
EXIT_BAD_INPUT = 2
"""Bad input (scenario, parameters, options, output folder): one FILE: FIELD: REASON line."""
EXIT_PLANNING_FAILED = 3
"""The planner found no plan; the line names the failing stage."""
GOAL_NOT_REACHED_EXIT = 4
"""Exit status of ``twosr simulate`` when a closed loop ends its time budget short of the
goal."""
COLLISION_EXIT = 5
"""Exit status of ``twosr simulate`` when the robot's footprint (wheels included) met an
obstacle or a wall: the run ended at that instant (termination "collision")."""

EXIT_STATUS_HELP = (
    f"exit status: {EXIT_OK} goal or task reached (or plan/report written), "
    f"{EXIT_BAD_INPUT} bad input, {EXIT_PLANNING_FAILED} planning failed, "
    f"{GOAL_NOT_REACHED_EXIT} time budget ran out, {COLLISION_EXIT} the robot's "
    f"footprint met an obstacle or a wall (the run ended there)"
)

DEFAULT_SCENARIO = "open_floor"
PROGRESS_BAR_ABOVE_S = 20.0
"""Runs longer than this (simulated seconds) show a progress bar."""

logger = logging.getLogger("twosr")


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help="scenario YAML file, or the name of a shipped scenario ("
        + ", ".join(_shipped())
        + f"; default: {DEFAULT_SCENARIO})",
    )
    parser.add_argument(
        "--scenario-name",
        default=None,
        help="name of the scenario inside a file that holds several",
    )
    parser.add_argument(
        "--overrides", default=None, help='inline YAML applied on top, e.g. "duration_s: 30"'
    )
    parser.add_argument("--out", default="out", help="directory for the report (default: ./out)")


def _shipped() -> list[str]:
    from twosr_drake.scenario import shipped_scenarios

    return shipped_scenarios()


def _shipped_sweeps() -> list[str]:
    from twosr_drake.diagrams.sweep import shipped_sweeps

    return shipped_sweeps()


def _load(args: argparse.Namespace) -> Scenario:
    from twosr_drake.scenario import load_scenario

    scenario = load_scenario(
        args.scenario, scenario_name=args.scenario_name, overrides=args.overrides
    )
    args.folder.save_scenario(scenario)
    return scenario


def _live_meshcat(args: argparse.Namespace) -> Any:
    """The Meshcat of ``--meshcat`` (serving on 127.0.0.1 only, its URL printed), else None."""
    if not args.meshcat:
        return None
    from pydrake.geometry import Meshcat, MeshcatParams

    params = MeshcatParams()
    params.host = "127.0.0.1"
    meshcat = Meshcat(params)
    log_line(f"live view: open {meshcat.web_url()} in a browser")
    return meshcat


def _hold_live_view(meshcat: Any) -> None:
    """Keep the live view's server up after the run until Enter, when someone is at the
    terminal to press it (a script's run ends at once)."""
    if meshcat is not None and sys.stdin.isatty():
        input(f"live view at {meshcat.web_url()}: press Enter to close it ")


def _realtime_rate(args: argparse.Namespace) -> float | None:
    """The pace of ``--realtime``; with ``--meshcat`` real time (1) unless it says otherwise."""
    import math

    if args.realtime is None:
        return 1.0 if args.meshcat else None
    if not (math.isfinite(args.realtime) and args.realtime >= 0):
        raise ConfigError(
            "--realtime",
            f"must be a finite number >= 0 (0: as fast as it runs), got {args.realtime}",
        )
    return float(args.realtime)


def _simulate(args: argparse.Namespace) -> int:
    from twosr_drake.diagrams.report import TERMINATIONS
    from twosr_drake.diagrams.run_loop import run_and_report
    from twosr_drake.progress import SimulationProgress
    from twosr_drake.run_plan import prepare_run

    scenario = _load(args)
    if args.animate_speed is not None and not args.animate_speed > 0:
        raise ConfigError("--animate-speed", f"must be > 0, got {args.animate_speed}")
    realtime = _realtime_rate(args)
    if args.controller == "schedule" and not scenario.schedule:
        raise ConfigError(
            "--controller",
            f"schedule replays the scenario's schedule, and {scenario.name} has none",
            args.scenario,
        )
    # One call into the pipeline per step: prepare, draw the plan, run (the run's figures and
    # report read the RunPlan; this command only prints what they return).
    with _naming_source(args.scenario):
        run = prepare_run(
            scenario,
            controller=args.controller,
            duration_s=args.duration,
            duration_field="--duration",
            on_planning_error=_failure_figures(args, scenario.goal.grasp),
        )
    if run.vmmp_plan is not None:
        from twosr_drake.planning.plotting import write_plan_figures

        args.folder.files.extend(
            write_plan_figures(
                run.vmmp_plan,
                run.traverse_view,
                args.out,
                goal_name=_planned_goal_name(scenario.goal.grasp),
            )
        )
    bar = None
    if run.time_budget_s > PROGRESS_BAR_ABOVE_S and sys.stderr.isatty():
        bar = SimulationProgress(
            run.time_budget_s, scenario.name, expected_s=run.expected_duration_s
        )
    meshcat = _live_meshcat(args)
    outcome = run_and_report(
        run,
        args.out,
        meshcat=meshcat,
        realtime_rate=realtime,
        progress=bar,
        stop_on_signals=True,
        listed=_listed(args),
        animation=args.animate,
        animation_speed=args.animate_speed,
    )
    log = outcome.log
    if bar is not None:
        bar.finish(log.time[-1], TERMINATIONS.get(log.termination, log.termination))
    args.folder.files.extend(outcome.files)
    args.folder.outcome = log.termination
    log_line(
        f"{scenario.name}: {log.termination} at t = {log.time[-1]:.1f} s "
        f"({log.wall_time_s:.2f} s wall); report in {args.out}"
    )
    for f in outcome.files:
        log_line(f"  {f}")
    _hold_live_view(meshcat)
    return _exit_status(log, run.controller, run.time_budget_s, "simulation")


def _listed(args: argparse.Namespace) -> list[Path]:
    """The files summary.md lists besides the report's own: those written already
    (scenario.yaml, the plan's figures) and run.yaml, which is written last."""
    from twosr_drake.run_folder import MANIFEST_NAME

    return [*args.folder.files, args.folder.path / MANIFEST_NAME]


def _exit_status(log: SimulationLog, controller: str, time_budget_s: float, command: str) -> int:
    """COLLISION_EXIT when the footprint met an obstacle or a wall, GOAL_NOT_REACHED_EXIT when
    a closed loop (``controller``, run_plan.CONTROLLERS) ended short of its goal within
    ``time_budget_s`` (or any run was stopped), else EXIT_OK."""
    from twosr_drake.diagrams.simulation import GOAL_TERMINATIONS, STOPPED
    from twosr_drake.systems.footprint_clearance import COLLISION

    if log.termination == COLLISION:
        logger.warning(
            f"{command}: the robot's footprint met an obstacle or a wall at "
            f"t = {log.time[-1]:.2f} s; the run ended there"
        )
        return COLLISION_EXIT
    if log.termination == STOPPED:
        logger.warning(f"{command}: stopped (SIGINT or SIGTERM) before the goal")
        return GOAL_NOT_REACHED_EXIT
    if controller == "closed_loop" and log.termination not in GOAL_TERMINATIONS:
        logger.warning(
            f"{command}: the goal was not reached within the budget of "
            f"{time_budget_s:.1f} s ({log.termination})"
        )
        return GOAL_NOT_REACHED_EXIT
    return EXIT_OK


def _thermal(args: argparse.Namespace) -> int:
    from twosr_drake.bounds import MAX_DURATION_S
    from twosr_drake.diagrams.thermal_report import HOLD_S, run_thermal_cycle
    from twosr_drake.params import Params, load_params

    params = load_params(args.params) if args.params else Params()
    fsm = params.fsm
    # The same range a scenario's initial_temperatures_degC must lie in: outside it the FSM
    # faults at once and the cycle measures nothing.
    if args.start_temperature is not None and not (
        fsm.sensor_min_degC <= args.start_temperature <= fsm.max_temperature_degC
    ):
        raise ConfigError(
            "--start-temperature",
            f"must lie in [{fsm.sensor_min_degC}, "
            f"{fsm.max_temperature_degC}] degC, got {args.start_temperature}",
        )
    hold_s = HOLD_S if args.hold is None else args.hold
    if not 0 <= hold_s <= MAX_DURATION_S:
        raise ConfigError("--hold", f"must be in [0, {MAX_DURATION_S:g}] s, got {hold_s}")
    result = run_thermal_cycle(params, args.out, start_degC=args.start_temperature, hold_s=hold_s)
    args.folder.files.extend(result.files)
    args.folder.outcome = "cycle complete"
    for j in (0, 1):
        log_line(
            f"segment {j + 1}: rigid->flexible {result.melt_duration_s[j]:.1f} s, "
            f"flexible->rigid {result.solidify_duration_s[j]:.1f} s, "
            f"max sensor {result.max_sensor_degC[j]:.1f} degC"
        )
    for f in result.files:
        log_line(f"plot: {f}")
    return EXIT_OK


def _planned_goal_name(grasp: bool) -> str:
    """What the plan's figures call the configuration planned to (``grasp``: a grasp task's)."""
    return "grasp approach (grasp and transport follow)" if grasp else "goal"


@contextlib.contextmanager
def _naming_source(source: str) -> Iterator[None]:
    """A ConfigError raised inside names ``source`` (the scenario's file, as the user gave it)."""
    try:
        yield
    except ConfigError as e:
        raise e.with_source(source) from None


def _failure_figures(
    args: argparse.Namespace, grasp: bool
) -> Callable[[PlanningError, ScenarioView], list[str]]:
    """What ``planning.plan_vmmp`` calls on a PlanningError: the figures of the stages that
    ran (of a grasp task's (``grasp``) traverse), listed in the run folder; returns the
    error's detail line naming them."""
    from twosr_drake.planning.plotting import write_failure_figures

    def draw(error: PlanningError, traverse: ScenarioView) -> list[str]:
        files = write_failure_figures(
            error, traverse, args.out, goal_name=_planned_goal_name(grasp)
        )
        args.folder.files.extend(files)
        return ["figures of the stages that ran: " + ", ".join(str(f) for f in files)]

    return draw


def _plan(args: argparse.Namespace) -> int:
    from twosr_drake.diagrams.grasp_rollout import rollout_grasp_bend
    from twosr_drake.planning import plan_vmmp
    from twosr_drake.planning.plotting import write_plan_figures
    from twosr_drake.scenario_view import view_of
    from twosr_drake.task import traverse_scenario

    scenario = _load(args)
    # Planned whether or not a run would follow a plan (an open floor too), so not prepare_run;
    # read once, and planned by the same stages, as prepare_run reads and plans it.
    view = view_of(scenario)
    with _naming_source(args.scenario):
        grasp = rollout_grasp_bend(view) if view.grasp else None
    traverse = traverse_scenario(view, grasp)
    plan = plan_vmmp(traverse, on_planning_error=_failure_figures(args, view.grasp))
    files = write_plan_figures(
        plan,
        traverse,
        args.out,
        goal_name=_planned_goal_name(view.grasp),
    )
    args.folder.files.extend(files)
    args.folder.outcome = "planned"
    log_line(
        f"{scenario.name}: {len(plan.key_configurations)} key configurations, "
        f"{len(plan.waypoints)} waypoints, {plan.execution.reshape_count} reshapes, expected "
        f"{plan.expected_duration_s:.1f} s to execute; front LU {plan.front}, planned in "
        f"{1e3 * plan.total_time_s:.0f} ms; figures in {args.out}"
    )
    for stage, seconds in plan.timings_s.items():
        log_line(f"  {stage:<24} {1e3 * seconds:8.1f} ms")
    for f in files:
        log_line(f"  {f}")
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from twosr_drake.diagrams.sweep import load_sweep, run_sweep, sweep_path
    from twosr_drake.diagrams.sweep_report import write_sweep_report

    if args.workers < 0:
        raise ConfigError("--workers", f"must be >= 0, got {args.workers}")
    args.sweep = sweep_path(args.sweep)  # a shipped sweep's name resolves to its file
    load_sweep(args.sweep)  # a bad sweep file fails here, before any cluster starts
    result = run_sweep(
        args.sweep,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        progress=sys.stderr.isatty(),
    )
    files = write_sweep_report(args.sweep, args.out)
    args.folder.files.extend([result.table, *files])
    args.folder.outcome = f"{result.total} runs, {result.failed} failed with an error"
    log_line(
        f"{args.sweep}: {result.ran} runs now, {result.total} in all, {result.failed} failed "
        f"with an error, {result.wall_time_s:.1f} s wall; table {result.table}"
    )
    for f in files:
        log_line(f"  {f}")
    return EXIT_OK


def _export(args: argparse.Namespace) -> int:
    from twosr_drake.diagrams.mcap_log import LAYOUT_PATH, export_run_folder

    if not args.mcap:
        raise ConfigError("--mcap", "name the format to write: --mcap (run.mcap for Foxglove)")
    path = export_run_folder(args.run_dir)
    log_line(f"{path}")
    log_line(f"Foxglove layout: {LAYOUT_PATH}")
    return EXIT_OK


def _command(
    commands: Any, name: str, run: Callable[[argparse.Namespace], int], help: str, description: str
) -> argparse.ArgumentParser:
    """The parser of subcommand ``name``: its one-line ``help``, its ``description`` and
    the exit statuses below them; ``main`` calls ``run`` with the parsed arguments."""
    parser: argparse.ArgumentParser = commands.add_parser(
        name, help=help, epilog=EXIT_STATUS_HELP, description=description
    )
    parser.set_defaults(run=run)
    return parser


def _add_export_command(commands: Any) -> None:
    export = _command(
        commands,
        "export",
        _export,
        help="convert an existing run folder's log into another format (run.mcap)",
        description="Write RUN_DIR/run.mcap (Foxglove schemas) from the run folder of `twosr "
        "simulate` (log.npz) or `twosr run` (log.csv) and its scenario.yaml, and print "
        "the path of the Foxglove layout the package ships.",
    )
    export.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="the folder of a run")
    export.add_argument(
        "--mcap", action="store_true", help="write run.mcap (MCAP with Foxglove schemas)"
    )


def _calibrate(args: argparse.Namespace) -> int:
    from twosr_drake.calibration import calibrate, plot_residuals, write_overlay

    overlay = Path(args.overlay)
    if overlay.is_dir() or not overlay.parent.is_dir():
        raise ConfigError("--out", f"{overlay}: needs a file in an existing folder")
    calibration = calibrate(args.runs)
    for line in calibration.summary_lines() + calibration.residual_lines():
        log_line(line)
    written = [
        write_overlay(calibration, overlay),
        plot_residuals(calibration, overlay.with_name(overlay.stem + "_residuals.png")),
    ]
    for f in written:
        log_line(f"wrote {f}")
    return EXIT_OK


def _add_calibrate_command(commands: Any) -> None:
    calibrate = _command(
        commands,
        "calibrate",
        _calibrate,
        help="fit one robot's parameters to its `twosr run` folders",
        description="Fit the thermal model of each segment, the actuation gains and the "
        "motion-capture noise to the logs of `twosr run` folders of one robot; write "
        "a scenario overlay (params: ...) for --overrides or a scenario's params:, "
        "and plot the fit residual of every run next to it (<out>_residuals.png).",
    )
    calibrate.add_argument(
        "runs",
        nargs="+",
        metavar="RUN_DIR",
        type=Path,
        help="`twosr run` output folders (log.csv, scenario.yaml, run.yaml)",
    )
    # Not ``--out``: that names a run folder for every other subcommand (twosr_drake.run_folder).
    calibrate.add_argument(
        "--out",
        dest="overlay",
        type=Path,
        required=True,
        metavar="ROBOT_YAML",
        help="the overlay file to write, e.g. robot.yaml",
    )


def _emulate(args: argparse.Namespace) -> int:
    from twosr_drake.hardware_interface import emulator

    return emulator.run(args)


def _add_emulate_command(commands: Any) -> None:
    from twosr_drake.hardware_interface import emulator

    emulate = commands.add_parser(
        "emulate",
        help="run the virtual robot: a pty speaking the LU protocol and a NatNet stream",
        description="The bench twin of the 2SR robot: prints 'pty=<path> natnet=127.0.0.1:<port>' "
        "and serves until SIGINT/SIGTERM (SIGUSR1 closes the pty, like a pulled cable).",
    )
    emulator.add_arguments(emulate)
    emulate.set_defaults(run=_emulate)


HARDWARE_EXTRA_MODULES = (("serial", "pyserial"), ("natnet", "natnet"))
"""The [hardware] extra's modules (import name, distribution) that `twosr run` needs."""


def _require_hardware_extra() -> None:
    """One clear line, before the scenario is read, when the [hardware] extra is missing."""
    import importlib

    for module, distribution in HARDWARE_EXTRA_MODULES:
        try:
            importlib.import_module(module)
        except ImportError:
            raise ConfigError(
                distribution,
                "not installed: twosr run needs the [hardware] extra "
                "(pip install 'twosr-drake[hardware]')",
                "twosr run",
            ) from None


def _run_hardware(args: argparse.Namespace) -> int:
    _require_hardware_extra()
    from twosr_drake.diagrams.hardware_run import Robot
    from twosr_drake.diagrams.run_loop import run_and_report
    from twosr_drake.run_plan import prepare_run

    scenario = _load(args)
    hw = scenario.params.hardware
    hw.serial_port = args.port
    if args.framing is not None:
        hw.framing = args.framing
    with Robot.open(scenario, mocap_url=args.mocap) as robot:
        if not args.arm:
            log_line(robot.check_setup())
            logger.error(
                "twosr run: not armed: the robot will not move; check the setup, then pass --arm"
            )
            args.folder.outcome = "not armed: stop frames only"
            return EXIT_BAD_INPUT
        with _naming_source(args.scenario):
            run = prepare_run(
                scenario,
                duration_s=args.duration,
                on_planning_error=_failure_figures(args, scenario.goal.grasp),
            )
        meshcat = _live_meshcat(args)
        outcome = run_and_report(
            run, args.out, robot=robot, meshcat=meshcat, stop_on_signals=True, listed=_listed(args)
        )
    log, fault = outcome.log, outcome.fault
    args.folder.files.extend(outcome.files)
    args.folder.outcome = log.termination + (f" ({fault})" if fault else "")
    log_line(
        f"{scenario.name}: {log.termination} after {log.wall_time_s:.1f} s"
        + (f" ({fault})" if fault else "")
        + f"; report in {args.out}"
    )
    for f in outcome.files:
        log_line(f"  {f}")
    _hold_live_view(meshcat)
    return _exit_status(log, run.controller, run.time_budget_s, "twosr run")


def _add_run_command(commands: Any) -> None:
    run = commands.add_parser(
        "run",
        help="run the closed loop on the robot (or `twosr emulate`) in real time",
        description="The closed loop of `twosr simulate` on the hardware station: LU serial link "
        "and NatNet motion capture. Without --arm it checks the link and the stream, "
        "sends a stop frame and exits 2. Ctrl-C or SIGTERM stops the robot and writes "
        "the report; log.csv is appended every second. Exit 0 when the goal is reached.",
    )
    _add_scenario_arguments(run)
    run.add_argument(
        "--port", required=True, help="serial port of the LU radio (or the emulator's pty)"
    )
    run.add_argument(
        "--mocap",
        required=True,
        metavar="natnet://SERVER[:PORT]",
        help="NatNet server; add ?multicast=GROUP for a multicast stream",
    )
    run.add_argument(
        "--framing",
        choices=["legacy", "checked"],
        default=None,
        help="wire format (default: the scenario's hardware.framing). Only 'checked' "
        "carries the firmware watchdog: with 'legacy' a dead host leaves the "
        "robot driving its last command (docs/firmware_watchdog.md)",
    )
    run.add_argument("--arm", action="store_true", help="allow the robot to move")
    run.add_argument(
        "--meshcat",
        action="store_true",
        help="show the run live in Drake's Meshcat (the URL is printed; 127.0.0.1 only)",
    )
    run.add_argument(
        "--duration",
        type=float,
        default=None,
        help="wall-clock budget in s (default: the scenario's duration_s)",
    )
    run.set_defaults(run=_run_hardware)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twosr",
        description="Simulate, plan for and report on the 2SR robot.",
        epilog=EXIT_STATUS_HELP,
    )
    parser.add_argument(
        "--version",
        action="version",
        version=f"twosr {__version__} (Python {sys.version.split()[0]})",
    )
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument(
        "-q",
        "--quiet",
        action="store_const",
        dest="verbosity",
        const=-1,
        default=0,
        help="print only warnings and errors",
    )
    verbosity.add_argument(
        "-v",
        "--verbose",
        action="store_const",
        dest="verbosity",
        const=1,
        help="also print debug messages and Drake's (e.g. Meshcat's) INFO lines",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sim = commands.add_parser(
        "simulate",
        help="simulate a scenario headlessly and write its report",
        epilog=EXIT_STATUS_HELP,
        description="Simulate a scenario and write diagram.svg (or .dot), log.npz, plots and "
        "summary.md into --out.",
    )
    _add_scenario_arguments(sim)
    sim.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated seconds (default: the scenario's own budget)",
    )
    sim.add_argument(
        "--controller",
        default="closed_loop",
        choices=["closed_loop", "schedule"],
        help="closed_loop (default): M&M controller, mode-switched MPC and stiffness "
        "FSM, following a VMMP plan when the scenario has obstacles; schedule: "
        "replay the scenario's open-loop schedule",
    )
    sim.add_argument(
        "--animate",
        action="store_true",
        help="also write animation.html: the run as a Meshcat animation that plays "
        "offline in a browser, with the simulated time shown",
    )
    sim.add_argument(
        "--animate-speed",
        type=float,
        default=None,
        metavar="SPEED",
        help="play the animation at SPEED simulated seconds per second throughout "
        "(default: motion in real time, thermal waits fast-forwarded; "
        "animation.motion_speed and animation.wait_speed)",
    )
    sim.add_argument(
        "--meshcat",
        action="store_true",
        help="show the run live in Drake's Meshcat while it simulates: robot (bridge "
        "coloured by physical stiffness, wheels), obstacles, goal, planned path, "
        "object (the URL is printed; 127.0.0.1 only); paced to real time unless "
        "--realtime says otherwise",
    )
    sim.add_argument(
        "--realtime",
        type=float,
        default=None,
        metavar="RATE",
        help="pace the simulation at RATE simulated seconds per wall second (default: "
        "1 with --meshcat, else as fast as it runs; 0: as fast as it runs)",
    )
    sim.set_defaults(run=_simulate)

    thermal = commands.add_parser(
        "thermal",
        help="run a melt -> hold -> solidify cycle of both segments and plot it",
        epilog=EXIT_STATUS_HELP,
        description="Simulate the stiffness FSM and the thermal bridge through one cycle and plot "
        "temperatures, thresholds, phase and FSM state (like the paper's transition "
        "analysis figure).",
    )
    thermal.add_argument("--params", type=Path, default=None, help="parameter YAML overrides")
    thermal.add_argument(
        "--start-temperature",
        type=float,
        default=None,
        help="start temperature of both segments (degC; default ambient)",
    )
    thermal.add_argument(
        "--hold",
        type=float,
        default=None,
        help="seconds held flexible (default: thermal_report.HOLD_S)",
    )
    thermal.add_argument("--out", default="out", help="output directory")
    thermal.set_defaults(run=_thermal)

    plan = commands.add_parser(
        "plan",
        help="plan a scenario with VMMP and draw the planner's figures",
        epilog=EXIT_STATUS_HELP,
        description="Run VMMP (Voronoi analysis, traversable passages, control-point paths, "
        "smoothing, configuration fit, key configurations) and write plots like the "
        "paper's Fig. 3-6 into --out.",
    )
    _add_scenario_arguments(plan)
    plan.set_defaults(run=_plan)

    sweep = commands.add_parser(
        "sweep",
        help="run a Monte-Carlo sweep of a scenario on Dask and summarize it",
        epilog=EXIT_STATUS_HELP,
        description="Run every variation of a sweep file (see twosr_drake.diagrams.sweep) as one "
        "Dask task each, stream one row per run into DIR/results.parquet and write "
        "DIR/summary.md with success rates, histograms and the worst runs.",
    )
    sweep.add_argument(
        "sweep",
        type=Path,
        help="sweep YAML file, or the name of a shipped sweep ("
        + ", ".join(_shipped_sweeps())
        + ")",
    )
    sweep.add_argument("--out", required=True, help="output directory")
    sweep.add_argument(
        "--workers",
        type=int,
        default=2,
        help="worker processes of the local Dask cluster on 127.0.0.1 (default 2); "
        "0 runs serially in this process",
    )
    sweep.add_argument(
        "--scheduler",
        default=None,
        help="address of an existing Dask scheduler (e.g. tcp://host:8786) instead "
        "of a local cluster",
    )
    sweep.add_argument(
        "--resume",
        action="store_true",
        help="keep the rows already in DIR/results.parquet and run only the rest",
    )
    sweep.set_defaults(run=_sweep)

    _add_emulate_command(commands)
    _add_run_command(commands)
    _add_export_command(commands)
    _add_calibrate_command(commands)
    return parser


class _ConsoleHandler(logging.Handler):
    """Messages below WARNING to stdout (the results), the rest to stderr; the streams are
    looked up at each message, so a redirected or captured sys.stdout is honoured."""

    def emit(self, record: logging.LogRecord) -> None:
        stream = sys.stdout if record.levelno < logging.WARNING else sys.stderr
        print(self.format(record), file=stream)


def log_line(message: str) -> None:
    """One line of a command's result (shown unless -q)."""
    logger.info(message)


def _configure_logging(verbosity: int) -> None:
    level = {-1: logging.WARNING, 0: logging.INFO, 1: logging.DEBUG}[verbosity]
    for handler in list(logger.handlers):
        logger.removeHandler(handler)
    handler = _ConsoleHandler()
    handler.setFormatter(logging.Formatter("%(message)s"))
    logger.addHandler(handler)
    logger.setLevel(level)
    logger.propagate = False
    # Drake's spdlog lines (e.g. "Meshcat listening for connections at ...") arrive on the
    # "drake" Python logger: shown only with -v.
    logging.getLogger("drake").setLevel(logging.INFO if verbosity > 0 else logging.WARNING)


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns its exit status."""
    from twosr_drake.run_folder import RunFolder, command_line

    args = build_parser().parse_args(argv)
    _configure_logging(args.verbosity)
    command = command_line() if argv is None else " ".join(["twosr", *argv])
    with contextlib.ExitStack() as stack:
        args.folder = None
        outcome = None
        try:
            if getattr(args, "out", None) is not None:
                # A resumed sweep keeps the rows already in its folder.
                args.folder = stack.enter_context(
                    RunFolder(args.out, command=command, clean=not getattr(args, "resume", False))
                )
                args.out = args.folder.path
            status = int(args.run(args))
        except ConfigError as e:
            logger.error(f"twosr: error: {e}")
            status, outcome = EXIT_BAD_INPUT, f"bad input: {e}"
        except PlanningError as e:
            logger.error(f"twosr: planning failed: {e}")
            status, outcome = EXIT_PLANNING_FAILED, f"planning failed: {e.summary}"
        if args.folder is not None:
            if outcome is not None:
                args.folder.outcome = outcome
            args.folder.write_manifest(status)
    return status


if __name__ == "__main__":
    sys.exit(main())
