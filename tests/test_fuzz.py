"""Fuzz test: mutated shipped scenarios through the ``twosr`` CLI, never a traceback.

hypothesis draws the mutations (twosr_drake.fuzz: hostile values, removed and invented keys,
thousands of obstacles, geometry scaled by 1e6, deep nesting, alias bombs, huge numbers,
broken files) and the command (plan, short simulations, a negative duration, the schedule
replay); each case runs ``python -m twosr_drake`` in a subprocess under an address-space limit
and a wall-time limit. A case passes when the run completed (exit 0, 3 or 4) or refused its
input with exit 2 and a last line ``twosr: error: FILE: FIELD: REASON``.

Seeded (derandomized) and bounded: FUZZ_EXAMPLES cases, about a minute on an idle machine.
``benchmarks/fuzz_campaign.py`` runs the same operators over >= 1000 cases.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from twosr_drake.fuzz import COMMANDS, mutate, run_cli, shipped_texts, write_case

FUZZ_EXAMPLES = int(os.environ.get("TWOSR_FUZZ_EXAMPLES", "12"))
TIMEOUT_S = 40.0
"""CPU-time limit of one case (twosr_drake.fuzz.run_cli; wall-time backstop 10x). A case takes
2-6 s on an idle machine; the issue's hangs ran past 40 s and never ended. CPU time, not wall
time, so a loaded CI machine does not make a slow case a hang."""
MEMORY_BYTES = 3 << 30
"""Address-space limit of one case: a heart scenario's plan and short run peak at ~250 MB
resident under a 2 GB address space; the issue's runaway cases grew to 24 GB."""

TEXTS = shipped_texts()


class _DrawChooser:
    def __init__(self, draw):
        self._draw = draw

    def choice(self, options):
        return self._draw(st.sampled_from(list(options)))

    def integer(self, low, high):
        return self._draw(st.integers(low, high))


@st.composite
def cases(draw):
    name = draw(st.sampled_from(sorted(TEXTS)))
    text, done = mutate(TEXTS[name], _DrawChooser(draw))
    command = draw(st.sampled_from(COMMANDS))
    return name, text, done, command


@pytest.mark.slow
@settings(max_examples=FUZZ_EXAMPLES, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(case=cases())
def test_mutated_scenarios_never_crash_the_cli(case, tmp_path_factory):
    name, text, done, command = case
    folder = tmp_path_factory.mktemp("fuzz")
    path = write_case(folder, text)
    argv = [command[0], str(path), *command[1:], "--out", str(folder / "out")]
    verdict = run_cli(argv, timeout_s=TIMEOUT_S, memory_bytes=MEMORY_BYTES, cwd=folder)
    assert verdict.kind in ("completed", "bad input"), (
        f"{name} mutated by {done}, twosr {' '.join(command)}: {verdict}")
