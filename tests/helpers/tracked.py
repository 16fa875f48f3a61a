"""The project's own python files, as the layout tests read them: the packages, the commands'
folders and the files git tracks there (someone's untracked scratch files are not the
project's)."""
from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("foot", "synth", "train", "reconstruct", "pipeline")
#: where the commands live: the packages and the benchmarks
COMMAND_DIRS = PACKAGES + ("benchmarks",)
#: every folder whose modules take part in the import rules (cycles, resolution, late imports)
MODULE_DIRS = PACKAGES + ("benchmarks", "tests")


def tracked_files(dirs) -> list[Path]:
    """The python files under the folders ``dirs`` (relative to the repo) that git tracks,
    sorted; every file there when this is no git checkout."""
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--", *(f"{d}/*.py" for d in dirs)], cwd=REPO,
                             capture_output=True, text=True, check=True).stdout
        files = [REPO / f for f in out.split("\0") if f]
    except (OSError, subprocess.CalledProcessError):
        files = []
    return sorted(p for p in files if p.is_file()) or sorted(p for d in dirs for p in (REPO / d).rglob("*.py"))


def command_files() -> list[Path]:
    """The tracked python files of :data:`COMMAND_DIRS`."""
    return tracked_files(COMMAND_DIRS)
