"""The layout's import rule: ``foot`` imports no stage, each stage imports only ``foot`` (and
libraries), and the ``pipeline`` drivers run the stages as commands instead of importing them:
of a stage they import only its config module (the frozen dataclasses of its commands' keys
and defaults), from which they build the stages' command lines."""
import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("foot", "synth", "train", "reconstruct", "pipeline")
ALLOWED = {"foot": {"foot"}, "synth": {"foot", "synth"}, "train": {"foot", "train"},
           "reconstruct": {"foot", "reconstruct"}, "pipeline": {"foot", "pipeline"}}
#: the stages' config modules, which the pipeline drivers may import
CONFIG_MODULES = ("synth.config", "train.config", "reconstruct.config")


def _imported_modules(path: Path) -> set[str]:
    """Modules a file imports (absolute imports, anywhere in the file)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
    return found


def _imported_packages(path: Path, allow: tuple = ()) -> set[str]:
    """Top-level project packages a module imports, less the modules in ``allow``."""
    return {m.split(".")[0] for m in _imported_modules(path) if m not in allow} & set(PACKAGES)


@pytest.mark.parametrize("package", PACKAGES)
def test_packages_import_only_what_the_layout_allows(package):
    allow = CONFIG_MODULES if package == "pipeline" else ()
    bad = {str(p.relative_to(REPO)): sorted(_imported_packages(p, allow) - ALLOWED[package])
           for p in sorted((REPO / package).rglob("*.py"))}
    bad = {k: v for k, v in bad.items() if v}
    assert not bad, f"{package} may import only {sorted(ALLOWED[package])}: {bad}"


@pytest.mark.parametrize("module", CONFIG_MODULES)
def test_the_config_modules_the_drivers_import_are_dataclasses_only(module):
    """What a driver imports of a stage is its schema: no stage code, no heavy library."""
    path = REPO / (module.replace(".", "/") + ".py")
    assert _imported_modules(path) <= {"__future__", "dataclasses", "typing", "foot.config"}, module


def test_the_rule_sees_imports_inside_functions(tmp_path):
    p = tmp_path / "m.py"
    p.write_text("def f():\n    from train.loop import train\n    import reconstruct.run\n")
    assert _imported_packages(p) == {"train", "reconstruct"}


def test_every_rename_goes_through_foot_atomic():
    """Files and folders are put in place only by foot.atomic's helpers (temporary name, rename,
    clean-up on failure): no other os.replace / Path.replace in the packages."""
    import re
    offenders = [str(p.relative_to(REPO)) for pkg in PACKAGES + ("benchmarks",)
                 for p in sorted((REPO / pkg).rglob("*.py"))
                 if p.name != "atomic.py" and re.search(r"os\.replace\(|\.replace\((tmp|stage|new)\b", p.read_text())]
    assert not offenders, offenders


#: where the commands live: the packages and the benchmarks
COMMAND_DIRS = PACKAGES + ("benchmarks",)
#: the lines that may read ``sys.argv`` (stripped): a ``main(argv=None)`` taking its default
#: arguments, handing them straight to ``from_cli``, or a ``__main__`` shim calling ``main``
ARGV_LINES = (r"argv = (list\()?sys\.argv\[1:\] if argv is None else argv\)?",
              r".*\bfrom_cli\(\w+, (list\()?sys\.argv\[1:\] if argv is None else argv\)?, .*",
              r"(raise SystemExit\(|sys\.exit\()?main\(sys\.argv\[1:\]\)\)?")


def _command_files() -> list[Path]:
    """The python files of COMMAND_DIRS that git tracks (someone's untracked scratch files are
    not the project's); every file there when this is no git checkout."""
    import subprocess
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--", *(f"{d}/*.py" for d in COMMAND_DIRS)], cwd=REPO,
                             capture_output=True, text=True, check=True).stdout
        files = [REPO / f for f in out.split("\0") if f]
    except (OSError, subprocess.CalledProcessError):
        files = []
    return sorted(p for p in files if p.is_file()) or sorted(p for d in COMMAND_DIRS for p in (REPO / d).rglob("*.py"))


def _argv_offenders(path: Path) -> list[str]:
    """``LINE: text`` of each line of ``path`` that reads sys.argv other than as ARGV_LINES allow
    (foot/config.py's hydra_main hands the whole ``sys.argv[1:]`` to hydra's checks: its one
    exception)."""
    import re
    hydra_main = path == REPO / "foot" / "config.py"
    return [f"{i}: {line.strip()}" for i, line in enumerate(path.read_text().splitlines(), 1)
            if "sys.argv" in line and not any(re.fullmatch(a, line.strip()) for a in ARGV_LINES)
            and not (hydra_main and "sys.argv" not in line.replace("sys.argv[1:]", ""))]


def test_one_way_to_call_a_command():
    """Every command reads its arguments one way: the hydra stage commands through
    ``foot.config.hydra_main``, every other command and benchmark through
    ``foot.config.from_cli`` (``key=value`` over a frozen dataclass's defaults; ``--help``
    lists every key). Checked over the git-tracked python files of the packages and
    ``benchmarks/`` (tests/ holds no commands; its child scripts may read argv):

    - no ``import argparse`` / ``from argparse import``;
    - no ``@hydra.main`` but the one inside ``hydra_main`` (foot/config.py);
    - ``sys.argv`` only on a line of ARGV_LINES: ``argv = [list(]sys.argv[1:] if argv is None
      else argv[)]`` (a ``main(argv=None)``'s default), that same expression as the argument
      list of a ``from_cli(CLS, ..., USAGE)`` call, or ``main(sys.argv[1:])`` (optionally in
      ``raise SystemExit(...)`` / ``sys.exit(...)``); foot/config.py (hydra_main) may also
      hand on the whole ``sys.argv[1:]`` elsewhere. So never ``sys.argv[1]``, ``sys.argv[2:]``, a
      loop over the arguments or a scan of them before hydra sees them;
    - a module with an ``if __name__ == "__main__":`` block calls ``from_cli(`` or
      ``hydra_main(`` itself, or that block imports ``main`` from a project module that does
      (``foot/scene.py`` -> ``foot.scene_check``)."""
    import re
    files = _command_files()
    assert REPO / "benchmarks" / "soak.py" in files and REPO / "foot" / "config.py" in files
    argparse_users = [str(p.relative_to(REPO)) for p in files
                      if re.search(r"^\s*(import\s+argparse|from\s+argparse\s+import)\b", p.read_text(), re.M)]
    assert not argparse_users, f"argparse in {argparse_users}: use foot.config.from_cli"
    hydra_mains = {str(p.relative_to(REPO)): len(re.findall(r"@hydra\.main\b", p.read_text())) for p in files}
    assert {k: n for k, n in hydra_mains.items() if n} == {"foot/config.py": 1}, "use foot.config.hydra_main"
    argv = {str(p.relative_to(REPO)): bad for p in files if (bad := _argv_offenders(p))}
    assert not argv, f"sys.argv read outside the allowed lines (see this test's docstring): {argv}"

    def parses(path: Path) -> bool:
        return bool(re.search(r"\b(from_cli|hydra_main)\(", path.read_text()))

    unparsed = []
    for p in files:
        text = p.read_text()
        shim = re.search(r"^if __name__ == [\"']__main__[\"']:(.*)", text, re.M | re.S)
        if shim is None or parses(p):
            continue
        via = re.findall(r"from ([\w.]+) import main\b", shim.group(1))
        if not any(parses(REPO / (m.replace(".", "/") + ".py")) for m in via if (REPO / (m.replace(".", "/") + ".py")).is_file()):
            unparsed.append(str(p.relative_to(REPO)))
    assert not unparsed, f"commands that parse their arguments neither with from_cli nor hydra_main: {unparsed}"


@pytest.mark.parametrize("line, ok", [("args = from_cli(A, sys.argv[1:] if argv is None else argv, USAGE)", True),
                                      ("argv = list(sys.argv[1:] if argv is None else argv)", True),
                                      ("raise SystemExit(main(sys.argv[1:]))", True),
                                      ("out = sys.argv[1]", False),
                                      ("for a in sys.argv[1:] if argv is None else argv:", False),
                                      ("check_out_argument(sys.argv[1:])", False),
                                      ("argv = sys.argv[1:]", False)])
def test_the_argv_rule_sees_what_it_should(tmp_path, line, ok):
    p = tmp_path / "m.py"
    p.write_text(f"import sys\n\n\ndef main(argv=None):\n    {line}\n")
    assert (not _argv_offenders(p)) == ok
