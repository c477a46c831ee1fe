"""The summary of a sweep: success rate per variation, histograms, the worst runs and how to
replay each (``twosr simulate DIR/replay/run_<id>.yaml``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from twosr_drake.diagrams.sweep import (
    FAILURE_CLASSES,
    RESULT_COLUMNS,
    RUN_ID,
    expand,
    failure_class,
    load_sweep,
    read_results,
    run_scenario,
)

WORST_RUNS = 5
"""Runs listed (and written as replayable scenarios) in the summary."""

MM_PER_M = 1e3

CONFIDENCE_Z = 1.96
"""Normal quantile of the success-rate intervals (95 %)."""


def wilson_interval(successes: int, n: int, z: float = CONFIDENCE_Z) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927); (nan, nan) for n = 0.

    Unlike the normal approximation it stays inside [0, 1] and is sensible at 0 or n successes,
    which a sweep where every run succeeds produces.
    """
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def _label(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return json.dumps(value) if isinstance(value, (list, dict)) else str(value)


def success_by_variation(rows: list[dict], inputs: list[str]) -> dict[str, list[tuple]]:
    """Input name -> [(value label, runs, successes, rate, ci_low, ci_high)] per distinct value.

    A drawn (continuous) input has as many values as runs: it is binned in quartiles.
    """
    table = {}
    for name in inputs:
        values = [r.get(name) for r in rows]
        distinct = {_label(v) for v in values}
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        if numeric and len(distinct) > 8:
            edges = np.quantile(np.asarray(values, float), [0, 0.25, 0.5, 0.75, 1.0])
            bins = np.clip(
                np.searchsorted(edges, np.asarray(values, float), side="right") - 1, 0, 3
            )
            labels = [f"[{edges[b]:.4g}, {edges[b + 1]:.4g}]" for b in bins]
        else:
            labels = [_label(v) for v in values]
        groups: dict[str, list[bool]] = {}
        for label, row in zip(labels, rows):
            groups.setdefault(label, []).append(bool(row["success"]))
        table[name] = [
            (label, len(ok), sum(ok), sum(ok) / len(ok), *wilson_interval(sum(ok), len(ok)))
            for label, ok in groups.items()
        ]
    return table


def worst_runs(rows: list[dict], count: int = WORST_RUNS) -> list[dict]:
    """Failed runs first (errors, then collisions, then time budget: FAILURE_CLASSES), then
    the slowest to the goal, then the closest to an obstacle."""

    def key(row):
        time_to_goal = row.get("time_to_goal_s")
        clearance = row.get("min_clearance_m")
        rank = {name: i for i, name in enumerate(FAILURE_CLASSES)}
        return (
            rank.get(failure_class(row), len(FAILURE_CLASSES)),
            -(time_to_goal if time_to_goal is not None and math.isfinite(time_to_goal) else 0.0),
            clearance if clearance is not None and math.isfinite(clearance) else math.inf,
        )

    return sorted(rows, key=key)[:count]


def _histogram(values, path: Path, xlabel: str, title: str) -> Path:
    """Histogram of the finite values; its count axis has whole runs only."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    finite = [v for v in values if v is not None and math.isfinite(v)]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    if finite:
        ax.hist(finite, bins=min(30, max(5, len(finite) // 4)), color="#3a6ea5")
    else:
        ax.text(0.5, 0.5, "no finite values", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel(xlabel)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("runs")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_sweep_report(sweep_file: str | Path, out_dir: str | Path) -> list[Path]:
    """Write summary.md, the two histograms and the worst runs' scenarios into ``out_dir``."""
    from twosr_drake.yaml_io import dump_typed

    out_dir = Path(out_dir)
    rows = read_results(out_dir).to_pylist()
    spec = load_sweep(sweep_file)
    runs = expand(spec)
    inputs = [c for c in rows[0] if c != RUN_ID and c not in RESULT_COLUMNS] if rows else []
    n = len(rows)
    successes = sum(bool(r["success"]) for r in rows)
    low, high = wilson_interval(successes, n)
    files = [
        _histogram(
            [r["time_to_goal_s"] for r in rows],
            out_dir / "time_to_goal.png",
            "time to goal (s)",
            "Runs that reached the goal",
        ),
        _histogram(
            [MM_PER_M * r["min_clearance_m"] for r in rows],
            out_dir / "min_clearance.png",
            "smallest clearance to an obstacle or wall (mm)",
            "All finished runs",
        ),
    ]
    terminations: dict[str, int] = {}
    for r in rows:
        terminations[r["termination"]] = terminations.get(r["termination"], 0) + 1
    failures = {name: sum(failure_class(r) == name for r in rows) for name in FAILURE_CLASSES}
    clearances = np.array([r["min_clearance_m"] for r in rows], dtype=float)
    clearances = MM_PER_M * clearances[np.isfinite(clearances)]
    lines = [
        f"# Sweep {Path(sweep_file).name}",
        "",
        f"- base scenario: `{spec.base}`",
        f"- runs: {n} of {len(runs)}; success (goal reached) {successes}/{n} = "
        f"{100 * successes / max(n, 1):.1f} % (95 % Wilson interval "
        f"{100 * low:.1f}-{100 * high:.1f} %)",
        "- terminations: " + ", ".join(f"{k} {v}" for k, v in sorted(terminations.items())),
        "- failures (success = goal reached without touching): "
        + ", ".join(f"{k} {v}" for k, v in failures.items()),
        "- smallest clearance per run (wheel-inclusive footprint, mm): "
        + (
            f"min {clearances.min():.1f}, 1st percentile {np.percentile(clearances, 1):.1f}, "
            f"median {np.median(clearances):.1f}"
            if len(clearances)
            else "none measured"
        ),
        "",
        "## Success rate per variation",
        "",
    ]
    for name, groups in success_by_variation(rows, inputs).items():
        lines += [
            f"### `{name}`",
            "",
            "| value | runs | success | rate | 95 % interval |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| `{label}` | {count} | {ok} | {100 * rate:.0f} % | {100 * lo:.0f}-{100 * hi:.0f} % |"
            for label, count, ok, rate, lo, hi in groups
        ]
        lines.append("")
    lines += [
        "## Histograms",
        "",
        "![time to goal](time_to_goal.png)",
        "",
        "![clearance](min_clearance.png)",
        "",
        "## Worst runs",
        "",
        "| run | termination | time to goal (s) | min clearance (mm) | replay |",
        "|---|---|---|---|---|",
    ]
    replay_dir = out_dir / "replay"
    for row in worst_runs(rows):
        run_id = row[RUN_ID]
        try:
            scenario = run_scenario(spec, runs[run_id])
            replay_dir.mkdir(exist_ok=True)
            path = replay_dir / f"run_{run_id:05d}.yaml"
            path.write_text(dump_typed(scenario))
            files.append(path)
            replay = f"`twosr simulate {path}`"
        except Exception as error:  # noqa: BLE001 - a run that cannot be built has no replay.
            replay = f"cannot be built: {error}"
        lines.append(
            f"| {run_id} | {row['termination']} | {row['time_to_goal_s']:.1f} | "
            f"{MM_PER_M * row['min_clearance_m']:.1f} | {replay} |"
        )
        if row.get("exception"):
            # The first line: an exception's type and verdict (a PlanningError's details follow it).
            lines.append(f"|  | `{row['exception'].splitlines()[0][:160]}` | | | |")
    summary = out_dir / "summary.md"
    summary.write_text("\n".join(lines) + "\n")
    return [summary] + files
