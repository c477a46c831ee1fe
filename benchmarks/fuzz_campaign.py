"""Fuzz campaign: mutated shipped scenarios through ``twosr plan`` and ``twosr simulate``.

Each case mutates one shipped scenario (tests/scenario_fuzz.py, the operators of tests/test_fuzz.py,
drawn from a seeded random.Random) and runs it through every command of
``scenario_fuzz.COMMANDS`` under an address-space limit and a wall-time limit: by default
in a child forked from a worker that imported the package once (``run_forked``: the CLI's
``main`` without the 2-4 s of Python and Drake start-up per run), with ``--subprocess`` as
``python -m twosr_drake`` like the fuzz test. Prints the counts per verdict (completed, bad input, traceback, unclear error, hang,
memory), the wall-time median / p95 / max, and every failure with the mutation that caused it.

    nice -n 10 .venv/bin/python benchmarks/fuzz_campaign.py --cases 300 --workers 2 --seed 0
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

# The mutation operators are the fuzz test's (test tooling, kept out of the package).
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from scenario_fuzz import (  # noqa: E402
    COMMANDS,
    RandomChooser,
    mutate,
    run_cli,
    run_forked,
    shipped_texts,
    write_case,
)


def _preload() -> None:
    """Import once per worker what every run needs, so each forked run starts warm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401

    import twosr_drake.cli  # noqa: F401
    import twosr_drake.diagrams.report  # noqa: F401
    import twosr_drake.diagrams.simulation  # noqa: F401
    import twosr_drake.planning  # noqa: F401


def _case(index: int, seed: int, timeout_s: float, memory_bytes: int, subprocess: bool):
    rng = random.Random(f"{seed}:{index}")
    texts = shipped_texts()
    name = rng.choice(sorted(texts))
    text, done = mutate(texts[name], RandomChooser(rng))
    results = []
    with tempfile.TemporaryDirectory(prefix="twosr_fuzz_") as tmp:
        folder = Path(tmp)
        path = write_case(folder, text)
        for command in COMMANDS:
            argv = [command[0], str(path), *command[1:], "--out", str(folder / "out")]
            run = run_cli if subprocess else run_forked
            verdict = run(argv, timeout_s=timeout_s, memory_bytes=memory_bytes, cwd=folder)
            results.append((" ".join(command), verdict))
    return index, name, done, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=250, help="mutated scenarios")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--timeout",
        type=float,
        default=40.0,
        help="hang limit per run (CPU s; wall-time backstop 10x)",
    )
    parser.add_argument("--memory-gib", type=float, default=3.0, help="address-space limit per run")
    parser.add_argument(
        "--subprocess",
        action="store_true",
        help="run each command as python -m twosr_drake (slower)",
    )
    args = parser.parse_args()

    memory = int(args.memory_gib * (1 << 30))
    counts = collections.Counter()
    statuses = collections.Counter()
    walls, cpus, failures = [], [], []
    clock = time.perf_counter()
    print(
        f"load average at start {os.getloadavg()[0]:.2f}; {args.cases} cases x {len(COMMANDS)} "
        f"commands, seed {args.seed}, {args.workers} workers, hang limit {args.timeout:g} s, "
        f"memory limit {args.memory_gib:g} GiB, "
        f"{'subprocesses' if args.subprocess else 'forked runs'}",
        flush=True,
    )
    with concurrent.futures.ProcessPoolExecutor(args.workers, initializer=_preload) as pool:
        futures = [
            pool.submit(_case, i, args.seed, args.timeout, memory, args.subprocess)
            for i in range(args.cases)
        ]
        for n, future in enumerate(concurrent.futures.as_completed(futures), 1):
            index, name, done, results = future.result()
            for command, verdict in results:
                counts[verdict.kind] += 1
                statuses[verdict.status] += 1
                walls.append(verdict.wall_s)
                cpus.append(verdict.cpu_s)
                if verdict.kind not in ("completed", "bad input"):
                    failures.append((index, name, done, command, verdict))
                    print(
                        f"FAIL case {index} ({name}: {done}) twosr {command}: {verdict.kind} "
                        f"exit {verdict.status}: {verdict.last_line[:200]}",
                        flush=True,
                    )
            if n % 25 == 0:
                print(f"  {n} cases, {sum(counts.values())} runs: {dict(counts)}", flush=True)
    walls.sort()
    cpus.sort()
    runs = sum(counts.values())
    print(
        f"\n{args.cases} mutated scenarios, {runs} runs in {time.perf_counter() - clock:.0f} s; "
        f"load average at end {os.getloadavg()[0]:.2f}"
    )
    for kind in ("completed", "bad input", "traceback", "unclear error", "hang", "memory"):
        print(f"  {kind:<14} {counts[kind]}")
    print("  exit statuses " + ", ".join(f"{s}: {c}" for s, c in sorted(statuses.items(), key=str)))
    print(
        f"  wall per run: median {statistics.median(walls):.1f} s, "
        f"p95 {walls[int(0.95 * (len(walls) - 1))]:.1f} s, max {walls[-1]:.1f} s"
    )
    if not args.subprocess:
        print(
            f"  CPU per run: median {statistics.median(cpus):.1f} s, "
            f"p95 {cpus[int(0.95 * (len(cpus) - 1))]:.1f} s, max {cpus[-1]:.1f} s"
        )
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
