"""Docstrings and comments cite the paper's sections (or the authors' code, logs and lab
set-up), never files outside the repository that a reader of the package does not have."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Spelled in pieces so this file does not match itself.
OUTSIDE = ("../" + "shared", "shared/" + "spec", "shared/" + "paper", "reference" + "_facts")
FOLDERS = (
    "twosr_drake",
    "systems",
    "diagrams",
    "hardware_interface",
    "tests",
    "benchmarks",
    "docs",
    "scenarios",
)


def test_no_citation_points_outside_the_repository():
    files = [
        ROOT / "README.md",
        *(
            p
            for folder in FOLDERS
            for p in (ROOT / folder).rglob("*")
            if p.suffix in (".py", ".md", ".yaml") and ".venv" not in p.parts
        ),
    ]
    hits = [
        f"{p.relative_to(ROOT)}:{n}: {line.strip()}"
        for p in files
        for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
        if any(word in line for word in OUTSIDE)
    ]
    assert hits == []
