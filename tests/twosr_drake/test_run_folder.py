"""RunFolder's cleaning of an earlier run's output, subfolders (a sweep's replay/) included."""

from __future__ import annotations

import yaml

from twosr_drake.run_folder import LOCK_NAME, MANIFEST_NAME, RunFolder


def _earlier_sweep(out, extra=()):
    """A folder as ``twosr sweep`` leaves it: its table, summary, histograms and replay
    scenarios, every file listed in run.yaml by its path in the folder."""
    files = [
        "results.parquet",
        "summary.md",
        "time_to_goal.png",
        "replay/run_00001.yaml",
        "replay/run_00003.yaml",
    ]
    for name in [*files, *extra]:
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text("x")
    (out / MANIFEST_NAME).write_text(yaml.safe_dump({"files": files}))


def test_a_rerun_removes_the_earlier_sweep_with_its_replay_folder(tmp_path):
    out = tmp_path / "sweep"
    out.mkdir()
    _earlier_sweep(out)
    with RunFolder(out, command="twosr sweep again") as folder:
        assert folder.path == out
        assert {p.name for p in out.iterdir()} == {LOCK_NAME}


def test_a_replay_folder_holding_a_file_of_the_users_is_kept(tmp_path):
    out = tmp_path / "sweep"
    out.mkdir()
    _earlier_sweep(out, extra=["replay/my_notes.txt"])
    with RunFolder(out, command="twosr sweep again") as folder:
        assert folder.path.parent == out and folder.path.name.startswith("run-")
    assert (out / "replay" / "my_notes.txt").read_text() == "x"
    assert (out / "replay" / "run_00001.yaml").exists()


def test_an_empty_folder_of_the_users_is_not_taken_for_the_runs(tmp_path):
    out = tmp_path / "sweep"
    out.mkdir()
    _earlier_sweep(out, extra=[])
    (out / "drafts").mkdir()
    with RunFolder(out, command="twosr sweep again") as folder:
        assert folder.path != out
    assert (out / "drafts").is_dir()
