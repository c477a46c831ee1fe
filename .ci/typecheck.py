"""mypy over the package as it installs: pyproject's package-dir maps systems/, diagrams/, ...
into twosr_drake, which mypy cannot read off the checkout (the editable install's import hook
is invisible to it), so the installed layout is rebuilt as a tree of symlinks and checked there.

Usage: .venv/bin/python .ci/typecheck.py   (exit status: mypy's)
"""

import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    config = ROOT / "pyproject.toml"
    package_dir = tomllib.loads(config.read_text())["tool"]["setuptools"]["package-dir"]
    with tempfile.TemporaryDirectory() as tree:
        top = Path(tree, "twosr_drake")
        top.mkdir()
        for entry in (ROOT / package_dir["twosr_drake"]).iterdir():
            if entry.name != "__pycache__":
                (top / entry.name).symlink_to(entry)
        for package, folder in package_dir.items():
            if package != "twosr_drake":
                top.joinpath(*package.split(".")[1:]).symlink_to(ROOT / folder)
        command = [
            sys.executable,
            "-m",
            "mypy",
            "--config-file",
            str(config),
            "--cache-dir",
            str(ROOT / ".mypy_cache"),
            "-p",
            "twosr_drake",
        ]
        return subprocess.run(command, cwd=tree).returncode


if __name__ == "__main__":
    sys.exit(main())
