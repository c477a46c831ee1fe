"""The package as installed, not as a checkout: what ships, and the README's commands from
another folder.

The built tree is made by setuptools' ``build_py`` (the step that lays out a wheel's files, from
pyproject.toml's packages and package data) in a copy of the sources, and run from an unrelated
folder with only that tree on ``PYTHONPATH``: nothing can come from the checkout.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from twosr_drake.diagrams.sweep import (
    check_first_run,
    expand,
    load_sweep,
    run_scenario,
    shipped_sweeps,
    sweep_path,
)
from twosr_drake.errors import ConfigError
from twosr_drake.scenario import load_scenario, scenario_path, shipped_scenarios

ROOT = Path(__file__).resolve().parents[1]
SOURCES = (
    "pyproject.toml",
    "README.md",
    "twosr_drake",
    "systems",
    "diagrams",
    "hardware_interface",
    "scenarios",
)
"""What pyproject.toml builds the package from."""


def _build(tmp_path: Path) -> Path:
    """The package's files as a wheel would hold them, built from a copy of the sources (the
    build leaves its egg-info beside the sources, never in the checkout)."""
    source = tmp_path / "source"
    for name in SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            source.mkdir(exist_ok=True)
            shutil.copy(src, source / name)
    built = tmp_path / "built"
    result = subprocess.run(
        [
            sys.executable,
            "-c",
            "from setuptools import setup; setup()",
            "-q",
            "build_py",
            "--build-lib",
            str(built),
        ],
        cwd=source,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    return built


INSTALLED_CHECKS = """
import sys
from pathlib import Path

import twosr_drake
from twosr_drake.cli import main
from twosr_drake.diagrams.sweep import expand, load_sweep, run_scenario, shipped_sweeps, sweep_path
from twosr_drake.scenario import load_scenario

assert Path(twosr_drake.__file__).is_relative_to(sys.argv[1]), twosr_drake.__file__
assert load_scenario("heart_1").name == "heart_1"
print("sweeps", *shipped_sweeps())
for name in shipped_sweeps():
    spec = load_sweep(sweep_path(name))
    run_scenario(spec, expand(spec)[0])
# A user's sweep file in this folder on a shipped base, by name.
Path("mine.yaml").write_text("base: heart_2\\nvary: {random_seed: [0, 1]}\\n")
assert run_scenario(load_sweep("mine.yaml"), {"random_seed": 1}).random_seed == 1
# The [hardware] extra missing, and the scenario path wrong too.
sys.modules["serial"] = None
status = main(["run", "nowhere.yaml", "--port", "/dev/null", "--mocap", "natnet://127.0.0.1",
               "--out", "run_out"])
print("run status", status)
"""


@pytest.mark.slow
def test_the_built_package_ships_its_scenarios_and_sweeps_and_runs_from_another_folder(tmp_path):
    built = _build(tmp_path)
    shipped = built / "twosr_drake" / "scenarios"
    assert sorted(p.name for p in shipped.glob("*.yaml")) == sorted(
        p.name for p in (ROOT / "scenarios").glob("*.yaml")
    )
    assert sorted(p.name for p in (shipped / "sweeps").glob("*.yaml")) == sorted(
        p.name for p in (ROOT / "scenarios" / "sweeps").glob("*.yaml")
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = dict(os.environ, PYTHONPATH=str(built))
    result = subprocess.run(
        [sys.executable, "-c", INSTALLED_CHECKS, str(built)],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    out = result.stdout.splitlines()
    assert out[0].split()[1:] == ["generated_fields", "noise_seeds"]
    assert out[-1] == "run status 2"
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("twosr: error: twosr run: pyserial: ") and "[hardware]" in line


def test_shipped_names_resolve_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert {"open_floor", "heart_1", "no_passage"} <= set(shipped_scenarios())
    assert load_scenario("heart_1").name == "heart_1"
    assert (
        load_scenario("no_passage.yaml").obstacles
        == load_scenario(ROOT / "scenarios" / "no_passage.yaml").obstacles
    )
    with pytest.raises(ConfigError, match="no shipped scenario of that name"):
        load_scenario("heart_9")
    # A file of that name in the current folder wins over the shipped one.
    (tmp_path / "no_passage").write_text((ROOT / "scenarios" / "open_floor.yaml").read_text())
    assert load_scenario("no_passage").obstacles == []


def test_a_sweep_base_names_a_shipped_scenario_or_a_path_beside_the_sweep_file(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "s.yaml"
    path.write_text("base: heart_3\nvary: {random_seed: [4]}\n")
    assert load_sweep(path).base == scenario_path("heart_3").resolve()
    (tmp_path / "sub" / "mine.yaml").write_text(
        (ROOT / "scenarios" / "open_floor.yaml").read_text()
    )
    path.write_text("base: mine.yaml\n")
    assert load_sweep(path).base == (tmp_path / "sub" / "mine.yaml").resolve()
    path.write_text("base: nowhere\n")
    with pytest.raises(
        ConfigError, match=rf"^{re.escape(str(path))}: base: no such file.*no shipped scenario"
    ):
        load_sweep(path)


def test_the_shipped_sweeps_vary_what_their_names_say(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert shipped_sweeps() == ["generated_fields", "noise_seeds"]
    noisy = load_sweep(sweep_path("noise_seeds"))
    runs = expand(noisy)
    scenarios = [run_scenario(noisy, run) for run in runs[:2]]
    assert len(runs) >= 10 and len({r["random_seed"] for r in runs}) == len(runs)
    assert all(s.noise.preset == "measured" for s in scenarios)
    fields = load_sweep(sweep_path("generated_fields.yaml"))
    runs = expand(fields)
    assert len(runs) >= 10 and len(
        {(r["field.seed"], r["field.options.start_heading_rad"]) for r in runs}
    ) == len(runs)
    first, second = (run_scenario(fields, run) for run in runs[:2])
    assert first.obstacles and first.obstacles != second.obstacles
    with pytest.raises(ConfigError, match="no shipped sweep of that name"):
        sweep_path("noise_seed")


def _readme_commands() -> list[list[str]]:
    """Every concrete ``twosr`` command of the README (code blocks and inline code), split."""
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    lines = [
        line.split("#")[0] for block in blocks for line in block.replace("\\\n", " ").splitlines()
    ]
    lines += re.findall(r"`(twosr [^`]*)`", text)
    return [line.split() for line in lines if line.strip().startswith("twosr ")]


def test_every_readme_command_names_what_an_installed_package_finds(tmp_path, monkeypatch):
    """The scenario or sweep argument of each README command resolves from an empty folder,
    where no checkout path exists; placeholders (SCENARIO, DIR/...) are the reader's."""
    monkeypatch.chdir(tmp_path)
    commands = _readme_commands()
    checked = 0
    for words in commands:
        words = [w for w in words if not w.startswith("[")]
        if len(words) < 3 or words[1] not in ("simulate", "plan", "run", "sweep"):
            continue
        argument = words[2]
        if argument.startswith("-") or re.search(r"[A-Z]{3}", argument):
            continue  # an option first, or a placeholder like SCENARIO or DIR/scenario.yaml
        resolve = sweep_path if words[1] == "sweep" else scenario_path
        assert resolve(argument).is_file(), (" ".join(words), "not found from another folder")
        checked += 1
    assert checked >= 4, commands


def test_the_readme_sweep_example_loads_with_its_shipped_base_and_its_first_run_is_valid(tmp_path):
    text = (ROOT / "README.md").read_text()
    (example,) = [b for b in re.findall(r"```yaml\n(.*?)```", text, flags=re.S) if "vary:" in b]
    path = tmp_path / "example.yaml"
    path.write_text(textwrap.dedent(example))
    spec = load_sweep(path)
    assert spec.base == scenario_path(spec.base.stem).resolve()
    check_first_run(spec, expand(spec))  # what twosr sweep checks before any run starts


def test_twosr_sweep_takes_a_shipped_sweeps_name(tmp_path, monkeypatch, capsys):
    from twosr_drake.cli import EXIT_BAD_INPUT, main

    monkeypatch.chdir(tmp_path)
    assert main(["sweep", "noise_seed", "--out", "out"]) == EXIT_BAD_INPUT
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("twosr: error: noise_seed: <file>: no such file, and no shipped sweep")
    assert "generated_fields, noise_seeds" in line
