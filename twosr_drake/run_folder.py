"""The output folder of one ``twosr`` run: checked before the run, locked during it, clean.

    with RunFolder(Path("out/heart_1"), command="twosr simulate heart_1") as folder:
        folder.save_scenario(scenario)          # scenario.yaml: the resolved scenario
        ...write files into folder.path, list them in folder.files, set folder.outcome...
        folder.write_manifest(exit_status=0)
    # run.yaml: package versions, command, times, outcome, exit status and every file written

``twosr`` opens the folder of every subcommand that has ``--out`` before the subcommand runs
(``twosr_drake.cli.main``) and points ``args.out`` at ``RunFolder.path``.

Before anything runs, the folder is created (or found) and must be writable: a file of that
name, a folder that cannot be created or written is a ``ConfigError`` on ``--out``. A lock
file (``.twosr.lock``, held with ``flock`` for the whole run, so a crashed run leaves no stale
lock) refuses a second run into the same folder while the first is going. Each run writes into
a clean folder: an empty one as it is; one that holds only an earlier run's report (its
``run.yaml`` lists its files, those in subfolders such as a sweep's ``replay/`` by their path
in the folder) has those files, and the subfolders they emptied, removed first; one that holds anything else gets
a fresh subfolder named by the UTC start time, so nothing of the user's is ever deleted.
"""

from __future__ import annotations

import fcntl
import platform
import sys
import time
from pathlib import Path
from typing import TextIO

import yaml

from twosr_drake.errors import ConfigError

LOCK_NAME = ".twosr.lock"
MANIFEST_NAME = "run.yaml"
SCENARIO_NAME = "scenario.yaml"


def package_versions() -> dict[str, str]:
    """Versions of this package, Python and the libraries a result depends on."""
    from importlib.metadata import PackageNotFoundError, version

    from twosr_drake import __version__

    versions = {"twosr_drake": __version__, "python": platform.python_version()}
    for dist in ("drake", "numpy", "scipy", "shapely", "pyvoronoi"):
        try:
            versions[dist] = version(dist)
        except PackageNotFoundError:
            versions[dist] = "not installed"
    return versions


def _utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _is_ours(entry: Path, root: Path, previous: set[str]) -> bool:
    """A file the earlier run listed (by its path under ``root``), or a folder (a sweep's
    ``replay/``) holding such files and nothing else."""
    if entry.is_symlink() or not (entry.is_file() or entry.is_dir()):
        return False
    if entry.is_file():
        return entry.relative_to(root).as_posix() in previous
    children = list(entry.iterdir())
    # An empty folder was not written by a run (runs list files): it is the user's.
    return bool(children) and all(_is_ours(c, root, previous) for c in children)


def _remove(entry: Path) -> None:
    """Remove a file, or a folder of the earlier run's files (``_is_ours``) with them."""
    if entry.is_dir():
        for child in entry.iterdir():
            _remove(child)
        entry.rmdir()
    else:
        entry.unlink()


class RunFolder:
    """Context manager for the output folder of one run (see the module docstring).

    Args:
        requested: the folder named on the command line (an empty string is refused).
        command: the command line, for run.yaml.
        clean: False keeps what the folder holds (a resumed sweep adds to its own rows).
        field: the option named in errors.

    Attributes:
        path: where this run writes (``requested``, or a fresh subfolder of it).
        files: what the run wrote, listed in run.yaml (and removed by the next clean run).
        outcome: how the run ended, for run.yaml.
    """

    def __init__(
        self, requested: str | Path, *, command: str, clean: bool = True, field: str = "--out"
    ):
        # An empty --out is refused (Path("") would be the current folder).
        self._empty = isinstance(requested, str) and not requested
        self.requested = Path(requested)
        self._clean = clean
        self.path = self.requested
        self._command = command
        self._field = field
        self._lock: TextIO | None = None
        self._started = _utc_now()
        self.files: list[Path] = []
        self.outcome = "not finished"

    def _fail(self, reason: str) -> ConfigError:
        return ConfigError(self._field, f"{self.requested}: {reason}")

    def __enter__(self) -> RunFolder:
        if self._empty:
            raise ConfigError(
                self._field, "'': is empty: name the folder to write into (. for this one)"
            )
        out = self.requested
        try:
            # Inside the try: a name too long for the file system fails already here.
            if out.exists() and not out.is_dir():
                raise self._fail("is a file, not a folder")
            out.mkdir(parents=True, exist_ok=True)
            lock = open(out / LOCK_NAME, "a")
        except OSError as e:
            raise self._fail(f"cannot create or write the folder ({e.strerror})") from None
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            raise self._fail(
                "another twosr run is writing into this folder; wait for it or choose another --out"
            ) from None
        self._lock = lock
        try:
            if self._clean:
                self._make_clean()
        except OSError as e:
            self.__exit__(None, None, None)
            raise self._fail(f"cannot clean the folder ({e.strerror})") from None
        return self

    def __exit__(self, *exc) -> None:
        if self._lock is not None:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def _make_clean(self) -> None:
        out = self.requested
        manifest = out / MANIFEST_NAME
        previous: set[str] = set()
        if manifest.is_file():
            try:
                listed = yaml.safe_load(manifest.read_text()) or {}
                previous = {str(f) for f in listed.get("files", [])} | {MANIFEST_NAME}
            except (yaml.YAMLError, AttributeError, UnicodeDecodeError):
                previous = set()
        entries = [e for e in out.iterdir() if e.name != LOCK_NAME]
        if all(_is_ours(e, out, previous) for e in entries):
            for entry in entries:
                _remove(entry)
            return
        stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
        candidate, n = out / f"run-{stamp}", 1
        while candidate.exists():
            n += 1
            candidate = out / f"run-{stamp}-{n}"
        candidate.mkdir()
        self.path = candidate

    def save_scenario(self, scenario) -> Path:
        """Write the resolved scenario (file, name and overrides applied) as scenario.yaml;
        ``load_scenario`` reads it back to the same scenario."""
        from twosr_drake.yaml_io import dump_typed

        path = self.path / SCENARIO_NAME
        path.write_text(dump_typed(scenario))
        self.files.append(path)
        return path

    def write_manifest(self, exit_status: int) -> Path:
        """Write run.yaml: versions, command, times, outcome, exit status and ``files``."""
        root = self.path.resolve()
        names = []
        for f in self.files:
            resolved = Path(f).resolve()
            if resolved.is_relative_to(root) and resolved.is_file():
                names.append(str(resolved.relative_to(root)))
        names = list(dict.fromkeys(names))  # a file listed twice is written once
        manifest = {
            "versions": package_versions(),
            "command": self._command,
            "started_utc": self._started,
            "finished_utc": _utc_now(),
            "outcome": self.outcome,
            "exit_status": exit_status,
            "files": names,
        }
        path = self.path / MANIFEST_NAME
        path.write_text(yaml.safe_dump(manifest, sort_keys=False))
        return path


def command_line() -> str:
    """The command as typed (program name without its folder)."""
    return " ".join(
        [Path(sys.argv[0]).name]
        + [a if a.strip() and " " not in a else repr(a) for a in sys.argv[1:]]
    )
