"""Fuzz test: mutated shipped scenarios through the ``twosr`` CLI, never a traceback.

hypothesis draws the mutations (tests/scenario_fuzz.py: hostile values, removed and invented keys,
thousands of obstacles, geometry scaled by 1e6, deep nesting, alias bombs, huge numbers,
broken files) and the command (plan, short simulations, a negative duration, the schedule
replay); each case runs the CLI's ``main`` in a child forked from the test's process
(``scenario_fuzz.run_forked``: the run of ``python -m twosr_drake`` without Python's and
Drake's start-up, ~2.7 s CPU a case) under an address-space limit and a CPU-time limit. A
case passes when the run completed (exit 0, 3 or 4) or refused its input with exit 2 and a
last line ``twosr: error: FILE: FIELD: REASON``.

Seeded (derandomized) and bounded: FUZZ_EXAMPLES cases, about a minute on an idle machine.
``benchmarks/fuzz_campaign.py`` runs the same operators over >= 1000 cases.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from scenario_fuzz import (
    COMMANDS,
    SWEEP_COMMAND,
    mutate,
    mutate_grasp,
    mutate_sweep,
    run_forked,
    shipped_texts,
    sweep_texts,
    write_case,
    write_sweep_case,
)

FUZZ_EXAMPLES = int(os.environ.get("TWOSR_FUZZ_EXAMPLES", "12"))
TIMEOUT_S = 40.0
"""CPU-time limit of one case (scenario_fuzz.run_forked; wall-time backstop 10x). A case takes
2-6 s on an idle machine; the issue's hangs ran past 40 s and never ended. CPU time, not wall
time, so a loaded CI machine does not make a slow case a hang."""
MEMORY_BYTES = 3 << 30
"""Address-space limit of one case: a heart scenario's plan and short run peak at ~250 MB
resident under a 2 GB address space; the issue's runaway cases grew to 24 GB."""

TEXTS = shipped_texts()
SWEEP_TEXTS = sweep_texts()
GRASP_TEXTS = {name: text for name, text in TEXTS.items() if "grasp: true" in text}
FUZZ_SWEEP_EXAMPLES = int(os.environ.get("TWOSR_FUZZ_SWEEP_EXAMPLES", "6"))
FUZZ_GRASP_EXAMPLES = int(os.environ.get("TWOSR_FUZZ_GRASP_EXAMPLES", "3"))


class _DrawChooser:
    def __init__(self, draw):
        self._draw = draw

    def choice(self, options):
        return self._draw(st.sampled_from(list(options)))

    def integer(self, low, high):
        return self._draw(st.integers(low, high))


HEALTH_CHECKS_OFF = [
    HealthCheck.too_slow,
    HealthCheck.data_too_large,
    HealthCheck.function_scoped_fixture,
]
"""Health checks a fuzz test turns off: a case is a CLI run of seconds on a large text, in a
fresh tmp folder of tmp_path_factory."""


def _forked_settings(max_examples: int):
    """The settings of a fuzz test whose case is one forked CLI run: seeded, no deadline, no
    database and no shrinking (a failure's own case is what to read)."""
    return settings(
        max_examples=max_examples,
        derandomize=True,
        deadline=None,
        database=None,
        phases=(Phase.generate,),
        suppress_health_check=HEALTH_CHECKS_OFF,
    )


def _mutated(texts: dict[str, str], mutator):
    """Cases (name, mutated text, what was done) of ``mutator`` over the named ``texts``."""

    @st.composite
    def strategy(draw):
        name = draw(st.sampled_from(sorted(texts)))
        text, done = mutator(texts[name], _DrawChooser(draw))
        return name, text, done

    return strategy()


@st.composite
def cases(draw):
    name = draw(st.sampled_from(sorted(TEXTS)))
    text, done = mutate(TEXTS[name], _DrawChooser(draw))
    command = draw(st.sampled_from(COMMANDS))
    return name, text, done, command


@pytest.mark.slow
@settings(
    max_examples=FUZZ_EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=HEALTH_CHECKS_OFF,
)
@given(case=cases())
def test_mutated_scenarios_never_crash_the_cli(case, tmp_path_factory):
    name, text, done, command = case
    folder = tmp_path_factory.mktemp("fuzz")
    path = write_case(folder, text)
    argv = [command[0], str(path), *command[1:], "--out", str(folder / "out")]
    verdict = run_forked(argv, timeout_s=TIMEOUT_S, memory_bytes=MEMORY_BYTES, cwd=folder)
    assert verdict.kind in ("completed", "bad input"), (
        f"{name} mutated by {done}, twosr {' '.join(command)}: {verdict}"
    )


@pytest.mark.slow
@_forked_settings(FUZZ_SWEEP_EXAMPLES)
@given(case=_mutated(SWEEP_TEXTS, mutate_sweep))
def test_mutated_sweep_files_never_crash_the_cli(case, tmp_path_factory):
    """A mutated shipped sweep (sizes, seeds, generator options, dotted names, base, overrides,
    draws) through ``twosr sweep`` in a child forked from this process (it has imported the
    package already), under the same limits."""
    name, text, done = case
    folder = tmp_path_factory.mktemp("fuzz_sweep")
    path = write_sweep_case(folder, text)
    argv = [SWEEP_COMMAND[0], str(path), *SWEEP_COMMAND[1:], "--out", str(folder / "out")]
    verdict = run_forked(argv, timeout_s=TIMEOUT_S, memory_bytes=MEMORY_BYTES, cwd=folder)
    assert verdict.kind in ("completed", "bad input"), f"sweep {name} mutated by {done}: {verdict}"


@pytest.mark.slow
@_forked_settings(FUZZ_GRASP_EXAMPLES)
@given(case=_mutated(GRASP_TEXTS, mutate_grasp))
def test_mutated_grasp_parameters_never_crash_the_cli(case, tmp_path_factory):
    """Hostile grasp parameters on a grasp task through ``twosr plan`` (the grasp is planned
    when the scenario is validated), in a forked child."""
    name, text, done = case
    folder = tmp_path_factory.mktemp("fuzz_grasp")
    path = write_case(folder, text)
    verdict = run_forked(
        ["plan", str(path), "--out", str(folder / "out")],
        timeout_s=TIMEOUT_S,
        memory_bytes=MEMORY_BYTES,
        cwd=folder,
    )
    assert verdict.kind in ("completed", "bad input"), f"{name} mutated by {done}: {verdict}"
