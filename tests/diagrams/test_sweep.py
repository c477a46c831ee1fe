"""Monte-Carlo sweeps (twosr_drake.diagrams.sweep): expansion, rows, determinism, Dask, resume."""

import math
import os
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from twosr_drake.cli import main
from twosr_drake.diagrams.simulation import simulate
from twosr_drake.diagrams.sweep import (
    RESULTS_FILE,
    RESULTS_JOURNAL,
    RUN_ID,
    SINGLE_THREAD_ENV,
    WALL_TIME_COLUMNS,
    expand,
    load_sweep,
    read_results,
    run_scenario,
    run_sweep,
    start_cluster,
)
from twosr_drake.diagrams.sweep_report import wilson_interval
from twosr_drake.errors import ConfigError
from twosr_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
OPEN_FLOOR = ROOT / "scenarios" / "open_floor.yaml"

# Short rigid moves on the open floor: each run reaches its goal in 1-3 simulated seconds.
SWEEP = f"""
base: {OPEN_FLOOR}
overrides: "duration_s: 15"
vary:
  goal.configuration: [[0.1, 0.0, 0.0, 0.0, 0.0], [0.0, 0.08, 0.5, 0.0, 0.0]]
  params.control.horizon_steps: [10, 0]
random:
  seed: 3
  samples: 2
  draws:
    initial_configuration[2]: {{uniform: [-0.3, 0.3]}}
"""


def write(tmp_path, text=SWEEP, name="sweep.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def comparable(table):
    """The rows without the columns that measure the machine."""
    return [
        {k: v for k, v in row.items() if k not in WALL_TIME_COLUMNS} for row in table.to_pylist()
    ]


def test_expansion_is_the_grid_product_with_reproducible_draws(tmp_path):
    spec = load_sweep(write(tmp_path))
    runs = expand(spec)
    assert len(runs) == 2 * 2 * 2
    # the last axis varies fastest, then the samples of each grid point
    assert [r["params.control.horizon_steps"] for r in runs] == [10, 10, 0, 0, 10, 10, 0, 0]
    assert all(-0.3 <= r["initial_configuration[2]"] <= 0.3 for r in runs)
    assert len({r["initial_configuration[2]"] for r in runs}) == len(runs)
    # run i's draw depends on (seed, i) only, not on the sweep's size
    fewer = write(tmp_path, SWEEP.replace("[10, 0]", "[10]"), "fewer.yaml")
    assert expand(load_sweep(fewer))[0] == runs[0]
    # the run's scenario has the inputs set, through the project's loader
    scenario = run_scenario(spec, runs[1])
    assert scenario.initial_configuration[2] == pytest.approx(runs[1]["initial_configuration[2]"])
    assert scenario.goal.configuration == [0.1, 0.0, 0.0, 0.0, 0.0]
    assert scenario.duration_s == 15


@pytest.mark.parametrize(
    "text,field",
    [
        ("base: {base}\nvray: {{random_seed: [0]}}\n", "vray"),
        ("base: {base}\nvary: {{'goal..configuration': [1]}}\n", "vary.goal..configuration"),
        ("base: {base}\nvary: {{random_seed: []}}\n", "vary.random_seed"),
        (
            "base: {base}\nrandom: {{draws: {{random_seed: {{gauss: [0, 1]}}}}}}\n",
            "random.draws.random_seed",
        ),
        (
            "base: {base}\nrandom: {{draws: {{duration_s: {{uniform: [2, 1]}}}}}}\n",
            "random.draws.duration_s.uniform",
        ),
        ("base: nowhere.yaml\n", "base"),
    ],
)
def test_bad_sweep_file_names_file_and_field(tmp_path, text, field):
    path = write(tmp_path, text.format(base=OPEN_FLOOR))
    with pytest.raises(ConfigError) as error:
        load_sweep(path)
    assert str(error.value).startswith(f"{path}: {field}: ")


def test_a_failing_run_is_a_row_and_the_sweep_goes_on(tmp_path):
    result = run_sweep(write(tmp_path), tmp_path / "out", workers=0, progress=False)
    rows = read_results(tmp_path / "out").to_pylist()
    assert result.total == result.ran == len(rows) == 8
    assert [r[RUN_ID] for r in rows] == list(range(8))
    for row in rows:
        if row["params.control.horizon_steps"] == 0:
            # the loader's own message, naming the field
            assert row["termination"] == "error" and not row["success"]
            assert "params.control.horizon_steps: must be in [1, 100]" in row["exception"]
        else:
            assert row["termination"] == "goal_reached" and row["exception"] == ""
            assert 0 < row["time_to_goal_s"] < 15 and row["transitions"] == 0
            assert row["min_clearance_m"] > 0.3  # the open floor's walls are far away
    assert result.failed == 4


# Planned runs on generated fields with the noisy twin: the plan (OMPL included), the noise
# and the closed loop must all be reproducible, in this process and in fresh workers.
def field_sweep(seeds, duration_s):
    """A sweep over generated real_field seeds x both start headings, on the noisy twin."""
    return f"""
base: {OPEN_FLOOR}
overrides: "duration_s: {duration_s}\\nnoise: {{preset: measured}}"
vary:
  field.options.start_heading_rad: [1.5707963267948966, 0.0]
field:
  generator: real_field
  seeds: {list(seeds)}
"""


PLANNED_SWEEP = field_sweep([0], 120)


@pytest.mark.slow
def test_same_sweep_twice_and_serial_vs_dask_give_the_same_rows(tmp_path):
    pytest.importorskip("twosr_drake.planning.fields")
    path = write(tmp_path, PLANNED_SWEEP)
    run_sweep(path, tmp_path / "a", workers=0, progress=False)
    run_sweep(path, tmp_path / "b", workers=0, progress=False)
    cluster, client = start_cluster(2)
    try:
        # one thread per worker process: OpenMP, OpenBLAS, MKL and Drake
        environments = client.run(lambda: {k: os.environ.get(k) for k in SINGLE_THREAD_ENV})
        assert len(environments) == 2
        assert all(env == SINGLE_THREAD_ENV for env in environments.values())
        run_sweep(path, tmp_path / "dask", progress=False, client=client)
    finally:
        client.close()
        cluster.close()
    a, b, dask = (comparable(read_results(tmp_path / d)) for d in ("a", "b", "dask"))
    assert len(a) == 2
    # planned and driven: the runs reached their goals past the field's obstacles
    assert all(row["termination"] == "goal_reached" and row["exception"] == "" for row in a)
    assert all(0 < row["min_clearance_m"] < 0.2 for row in a)
    assert a == b
    assert a == dask


# A serial sweep in a fresh process: the run's own BLAS and OpenMP libraries (scipy's OpenBLAS,
# libgomp) load during its first run, after the sweep limited the threads of those loaded then.
SERIAL_IN_A_FRESH_PROCESS = """
import json, sys
from threadpoolctl import threadpool_info
from twosr_drake.diagrams import sweep

real, seen = sweep.run_one, []


def run_one(*args):
    row = real(*args)
    seen.append({i["filepath"]: i["num_threads"] for i in threadpool_info()})
    return row


sweep.run_one = run_one
sweep.run_sweep(sys.argv[1], sys.argv[2], workers=0, progress=False)
print(json.dumps(seen))
"""


def test_a_serial_sweep_runs_every_library_of_a_run_on_one_thread_in_a_fresh_process(tmp_path):
    """As a Dask worker does (SINGLE_THREAD_ENV): otherwise the first serial run's sums are
    OpenBLAS's threaded ones, and its row differs from a worker's in the last bits."""
    import json
    import subprocess
    import sys

    path = write(tmp_path, SWEEP.replace("[10, 0]", "[10]").replace("samples: 2", "samples: 1"))
    # two threads by default whatever the machine, so that one thread is a limit that shows
    env = {**os.environ, **{k: "2" for k in SINGLE_THREAD_ENV}}
    out = subprocess.run(
        [sys.executable, "-c", SERIAL_IN_A_FRESH_PROCESS, str(path), str(tmp_path / "out")],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.splitlines()[-1])
    assert len(seen) == 2
    libraries = {Path(p).name.split("-")[0] for run in seen for p in run}
    assert {"libgomp", "libscipy_openblas"} <= libraries, libraries
    assert all(threads == 1 for run in seen for threads in run.values()), seen


def test_a_serial_sweep_holds_no_thread_limit_while_its_caller_has_a_row(monkeypatch):
    """A caller that stops between rows (an interrupted sweep) leaves this process's thread
    counts as they were, not at one thread until the generator is collected."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from twosr_drake.diagrams import sweep

    def threads() -> dict:
        return {i["filepath"]: i["num_threads"] for i in threadpool_info()}

    monkeypatch.setattr(sweep, "run_one", lambda *args: threads())
    with threadpool_limits(limits=2):
        before = threads()
        rows = sweep._execute([(0, {}), (1, {})], ("", "", ""), 0, None)
        inside = next(rows)
        between = threads()
        rows.close()
    assert set(inside.values()) == {1}
    assert between == before and set(before.values()) == {2}


def test_resume_after_an_interrupted_sweep_runs_only_the_missing_runs(tmp_path):
    path = write(tmp_path, SWEEP.replace("[10, 0]", "[10]"))
    out = tmp_path / "out"

    def interrupt_after_two(row):
        if len(read_results(out)) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(path, out, workers=0, progress=False, on_row=interrupt_after_two)
    # what finished is in a readable table
    assert len(read_results(out)) == 2
    result = run_sweep(path, out, workers=0, progress=False, resume=True)
    assert (result.total, result.ran) == (4, 2)
    run_sweep(path, tmp_path / "full", workers=0, progress=False)
    assert comparable(read_results(out)) == comparable(read_results(tmp_path / "full"))


def test_rows_are_appended_not_rewritten_and_a_killed_sweep_resumes_from_them(tmp_path):
    path = write(tmp_path, SWEEP.replace("[10, 0]", "[10]"))
    out, killed = tmp_path / "out", tmp_path / "killed"
    seen = []

    def look(row):
        seen.append(
            (
                sorted(p.name for p in (out / RESULTS_JOURNAL).iterdir()),
                (out / RESULTS_FILE).exists(),
            )
        )
        if len(seen) == 2:
            shutil.copytree(out, killed)  # what a sweep killed here leaves behind

    run_sweep(path, out, workers=0, progress=False, on_row=look)
    # each finished row adds one file and rewrites nothing; the table is written once, at the end
    assert [len(names) for names, _ in seen] == [1, 2, 3, 4]
    assert all(set(earlier) < set(later) for (earlier, _), (later, _) in zip(seen, seen[1:]))
    assert not any(table_written for _, table_written in seen)
    assert not (out / RESULTS_JOURNAL).exists()
    # the final table is one Parquet file, sorted by run id, as pyarrow and pandas read it
    assert pq.read_table(out / RESULTS_FILE).column(RUN_ID).to_pylist() == [0, 1, 2, 3]
    # the killed sweep's finished rows are readable and a resume runs only the others
    assert not (killed / RESULTS_FILE).exists()
    assert len(read_results(killed)) == 2
    result = run_sweep(path, killed, workers=0, progress=False, resume=True)
    assert (result.total, result.ran) == (4, 2)
    assert comparable(read_results(killed)) == comparable(read_results(out))


def test_wilson_interval_matches_the_textbook_values():
    # Newcombe (1998), Statistics in Medicine 17:857, table I: 81/263 -> 0.2553-0.3662;
    # and the 0-of-n case stays inside [0, 1].
    low, high = wilson_interval(81, 263)
    assert (low, high) == (pytest.approx(0.2553, abs=5e-4), pytest.approx(0.3662, abs=5e-4))
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_cli_sweep_writes_table_and_summary_and_a_replay_reproduces_a_run(tmp_path, capsys):
    path = write(tmp_path, SWEEP.replace("samples: 2", "samples: 1"))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "0"]) == 0
    summary = (out / "summary.md").read_text()
    assert "success (goal reached) 2/4 = 50.0 %" in summary
    assert "### `params.control.horizon_steps`" in summary and "| `0` | 2 | 0 | 0 % |" in summary
    assert (out / "time_to_goal.png").stat().st_size > 0
    rows = {r[RUN_ID]: r for r in read_results(out).to_pylist()}
    replays = sorted((out / "replay").glob("run_*.yaml"))
    assert replays  # the runs that can be built have a replay file
    replay = replays[0]
    row = rows[int(replay.stem.split("_")[1])]
    log = simulate(load_scenario(replay))
    assert log.termination == row["termination"]
    assert float(log.time[-1]) == pytest.approx(row["simulated_s"])
    assert main(["sweep", str(tmp_path / "missing.yaml"), "--out", str(out)]) == 2
    assert main(["sweep", str(path), "--out", str(out), "--workers", "-1"]) == 2


def test_generated_fields_are_a_variation(tmp_path):
    fields = pytest.importorskip("twosr_drake.planning.fields")
    spec = load_sweep(write(tmp_path, field_sweep([3, 4], 30)))
    runs = expand(spec)
    assert [(r["field.options.start_heading_rad"], r["field.seed"]) for r in runs] == [
        (1.5707963267948966, 3),
        (1.5707963267948966, 4),
        (0.0, 3),
        (0.0, 4),
    ]
    scenario = run_scenario(spec, runs[3])
    field = fields.real_field(4, start_heading_rad=0.0)
    # the field's geometry, start, goal and seed; the base's budget and noise
    assert scenario.obstacles == field.obstacles and scenario.manipulandum == field.manipulandum
    assert scenario.initial_configuration == field.initial_configuration
    assert scenario.goal == field.goal and scenario.random_seed == 4
    assert scenario.duration_s == 30 and scenario.noise.preset == "measured"
    with pytest.raises(
        ConfigError, match="vary.field.options.count: varies a field generator option"
    ):
        load_sweep(
            write(tmp_path, f"base: {OPEN_FLOOR}\nvary: {{field.options.count: [3]}}\n", "bad.yaml")
        )


def test_tight_fields_are_a_sweep_generator(tmp_path):
    fields = pytest.importorskip("twosr_drake.planning.fields")
    text = f"""
base: {OPEN_FLOOR}
vary:
  field.options.kind: [channel, bay]
field:
  generator: tight_field
  seeds: [5]
"""
    spec = load_sweep(write(tmp_path, text))
    runs = expand(spec)
    assert [(r["field.options.kind"], r["field.seed"]) for r in runs] == [
        ("channel", 5),
        ("bay", 5),
    ]
    scenario = run_scenario(spec, runs[0])
    field = fields.tight_field(5, "channel")
    assert scenario.name == "tight_channel_5" and scenario.obstacles == field.obstacles
    assert scenario.workspace == field.workspace and scenario.goal == field.goal
    assert scenario.initial_configuration == field.initial_configuration
    with pytest.raises(ConfigError, match="field.options: tight_field: kind must be one of"):
        run_scenario(spec, {**runs[0], "field.options.kind": "maze"})
