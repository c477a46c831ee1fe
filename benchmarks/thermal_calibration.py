"""Print the thermal calibration table: model and simulated durations beside the targets.

    python benchmarks/thermal_calibration.py [--params robot.yaml] [--write docs/thermal_calibration.md]

"closed form" is ``twosr_drake.thermal.transition_duration_s``; "simulated" is the Drake
diagram StiffnessFSM -> ThermalBridge (witness-located phase flips, FSM sampling at its
control period), measured from the request to the FSM's flip.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twosr_drake import thermal
from twosr_drake.diagrams.thermal_report import simulate_transition_s
from twosr_drake.params import Params, load_params


def calibration_markdown(params: Params) -> str:
    """The calibration section of docs/thermal_calibration.md for a parameter set."""
    lines = [
        "| transition | segment | start (°C) | target (s) | closed form (s) | simulated (s) | inside |",
        "|---|---|---|---|---|---|---|",
    ]
    simulated = {}
    for row in thermal.calibration_table(params):
        t = row.target
        key = (t.start_degC, t.to_flexible)
        if key not in simulated:
            simulated[key] = simulate_transition_s(params, t.start_degC, t.to_flexible)
        sim_s = simulated[key][t.segment - 1]
        inside = t.target_min_s <= sim_s <= t.target_max_s and row.inside
        lines.append(
            f"| {t.label} | {t.segment} | {t.start_degC:g} | {t.target_min_s:g}-{t.target_max_s:g} "
            f"| {row.model_s:.1f} | {sim_s:.1f} | {'yes' if inside else 'NO'} |"
        )

    room = params.thermal.ambient_degC
    hot = params.fsm.hold_setpoint_degC
    lines += [
        "",
        "Paper bench averages (section 2; start conditions not stated) and the overheating figures (not fitted):",
        "",
        "| figure | observed (s) | model, segment 1 (s) | model, segment 2 (s) |",
        "|---|---|---|---|",
    ]
    melt = [thermal.transition_duration_s(s, room, True, params) for s in (1, 2)]
    warm = [
        thermal.start_temperature_for_duration_degC(
            s, thermal.PAPER_BENCH_RIGID_TO_FLEXIBLE_S, params
        )
        for s in (1, 2)
    ]
    cool = [thermal.transition_duration_s(s, hot, False, params) for s in (1, 2)]
    lines += [
        f"| rigid->flexible from {room:g} °C | {thermal.PAPER_BENCH_RIGID_TO_FLEXIBLE_S} "
        f"| {melt[0]:.1f} | {melt[1]:.1f} |",
        f"| start temperature giving {thermal.PAPER_BENCH_RIGID_TO_FLEXIBLE_S} s | - "
        f"| {warm[0]:.1f} °C | {warm[1]:.1f} °C |",
        f"| flexible->rigid from {hot:g} °C | {thermal.PAPER_BENCH_FLEXIBLE_TO_RIGID_S} "
        f"| {cool[0]:.1f} | {cool[1]:.1f} |",
    ]
    # in-robot, as the authors measured: 65-146 s to rigid after overheating to 68-80 degC (not fitted).
    for overheated in (68.0, 80.0):
        cool = [thermal.transition_duration_s(s, overheated, False, params) for s in (1, 2)]
        lines.append(
            f"| in robot: flexible->rigid from {overheated:g} °C (overheated) | 65-146 "
            f"| {cool[0]:.1f} | {cool[1]:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", help="YAML parameter file (default: the built-in defaults)")
    parser.add_argument("--write", type=Path, help="also write the table to this markdown file")
    args = parser.parse_args(argv)
    params = load_params(args.params) if args.params else Params()
    table = calibration_markdown(params)
    print(table, end="")
    if args.write:
        text = args.write.read_text()
        start, end = text.index(_BEGIN) + len(_BEGIN), text.index(_END)
        args.write.write_text(text[:start] + "\n" + table + text[end:])


# The table in the markdown file sits between these markers, so the prose around it stays.
_BEGIN = "<!-- calibration table: benchmarks/thermal_calibration.py --write -->"
_END = "<!-- end of calibration table -->"

if __name__ == "__main__":
    main()
