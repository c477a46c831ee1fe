"""The ``twosr`` command line: simulate scenarios and write their reports.

Like Drake's ``hardware_sim`` example, a run names a scenario file, optionally a scenario
within it, and inline YAML overrides applied on top.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from twosr_drake.errors import ConfigError

DEFAULT_SCENARIO = "scenarios/open_floor.yaml"
PROGRESS_BAR_ABOVE_S = 20.0
"""Runs longer than this (simulated seconds) show a progress bar."""


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                        help=f"scenario YAML file (default: {DEFAULT_SCENARIO})")
    parser.add_argument("--scenario-name", default=None,
                        help="name of the scenario inside a file that holds several")
    parser.add_argument("--overrides", default=None,
                        help="inline YAML applied on top, e.g. \"duration_s: 30\"")
    parser.add_argument("--out", type=Path, default=Path("out"),
                        help="directory for the report (default: ./out)")


def _load(args):
    from twosr_drake.scenario import load_scenario

    return load_scenario(args.scenario, scenario_name=args.scenario_name, overrides=args.overrides)


def _simulate(args) -> int:
    from tqdm import tqdm

    from twosr_drake.diagrams.report import write_report
    from twosr_drake.diagrams.simulation import make_simulation_diagram, simulate

    scenario = _load(args)
    end_s = args.duration if args.duration is not None else scenario.schedule_duration_s()
    bar = None
    if end_s > PROGRESS_BAR_ABOVE_S and sys.stderr.isatty():
        bar = tqdm(total=end_s, unit="sim s", desc=scenario.name)

    def progress(t_s, _end_s):
        if bar is not None:
            bar.update(t_s - bar.n)

    log = simulate(scenario, args.duration, controller=args.controller, progress=progress)
    if bar is not None:
        bar.close()
    diagram, _ = make_simulation_diagram(scenario, controller=args.controller)
    files = write_report(log, diagram, scenario, args.out)
    print(f"{scenario.name}: {log.termination} at t = {log.time[-1]:.1f} s "
          f"({log.wall_time_s:.2f} s wall); report in {args.out}")
    for f in files:
        print(f"  {f}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twosr", description="Simulate, plan for and report on the 2SR robot.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sim = commands.add_parser(
        "simulate", help="simulate a scenario headlessly and write its report",
        description="Simulate a scenario and write diagram.svg (or .dot), log.npz, plots and "
                    "summary.md into --out.")
    _add_scenario_arguments(sim)
    sim.add_argument("--duration", type=float, default=None,
                     help="simulated seconds (default: the scenario's own budget)")
    sim.add_argument("--controller", default="schedule", choices=["schedule"],
                     help="schedule: replay the scenario's open-loop schedule")
    sim.set_defaults(run=_simulate)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except ConfigError as e:
        print(f"twosr: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
