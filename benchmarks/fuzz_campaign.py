"""Fuzz campaign: mutated shipped scenarios through ``twosr plan`` and ``twosr simulate``.

Each case mutates one shipped scenario (twosr_drake.fuzz, the operators of tests/test_fuzz.py,
drawn from a seeded random.Random) and runs it through every command of
``twosr_drake.fuzz.COMMANDS`` in a subprocess under an address-space limit and a wall-time
limit. Prints the counts per verdict (completed, bad input, traceback, unclear error, hang,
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

from twosr_drake.fuzz import COMMANDS, RandomChooser, mutate, run_cli, shipped_texts, write_case


def _case(index: int, seed: int, timeout_s: float, memory_bytes: int):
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
            verdict = run_cli(argv, timeout_s=timeout_s, memory_bytes=memory_bytes, cwd=folder)
            results.append((" ".join(command), verdict))
    return index, name, done, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=250, help="mutated scenarios")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--timeout", type=float, default=40.0, help="hang limit per run (s)")
    parser.add_argument("--memory-gib", type=float, default=3.0, help="address-space limit per run")
    args = parser.parse_args()

    memory = int(args.memory_gib * (1 << 30))
    counts = collections.Counter()
    statuses = collections.Counter()
    walls, failures = [], []
    clock = time.perf_counter()
    print(f"load average at start {os.getloadavg()[0]:.2f}; {args.cases} cases x {len(COMMANDS)} "
          f"commands, seed {args.seed}, {args.workers} workers, hang limit {args.timeout:g} s, "
          f"memory limit {args.memory_gib:g} GiB", flush=True)
    with concurrent.futures.ProcessPoolExecutor(args.workers) as pool:
        futures = [pool.submit(_case, i, args.seed, args.timeout, memory) for i in range(args.cases)]
        for n, future in enumerate(concurrent.futures.as_completed(futures), 1):
            index, name, done, results = future.result()
            for command, verdict in results:
                counts[verdict.kind] += 1
                statuses[verdict.status] += 1
                walls.append(verdict.wall_s)
                if verdict.kind not in ("completed", "bad input"):
                    failures.append((index, name, done, command, verdict))
                    print(f"FAIL case {index} ({name}: {done}) twosr {command}: {verdict.kind} "
                          f"exit {verdict.status}: {verdict.last_line[:200]}", flush=True)
            if n % 25 == 0:
                print(f"  {n} cases, {sum(counts.values())} runs: {dict(counts)}", flush=True)
    walls.sort()
    runs = sum(counts.values())
    print(f"\n{args.cases} mutated scenarios, {runs} runs in {time.perf_counter() - clock:.0f} s; "
          f"load average at end {os.getloadavg()[0]:.2f}")
    for kind in ("completed", "bad input", "traceback", "unclear error", "hang", "memory"):
        print(f"  {kind:<14} {counts[kind]}")
    print("  exit statuses " + ", ".join(f"{s}: {c}" for s, c in sorted(statuses.items(), key=str)))
    print(f"  wall per run: median {statistics.median(walls):.1f} s, "
          f"p95 {walls[int(0.95 * (len(walls) - 1))]:.1f} s, max {walls[-1]:.1f} s")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
