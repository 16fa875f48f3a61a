"""The layout's import rule: ``foot`` imports no stage, each stage imports only ``foot`` (and
libraries), and the ``pipeline`` drivers run the stages as commands instead of importing them:
of a stage they import only its config module (the frozen dataclasses of its commands' keys
and defaults), from which they build the stages' command lines."""
import ast
import re
from pathlib import Path

import pytest

from tests.helpers.tracked import MODULE_DIRS, PACKAGES, REPO, command_files, tracked_files

ALLOWED = {"foot": {"foot"}, "synth": {"foot", "synth"}, "train": {"foot", "train"},
           "reconstruct": {"foot", "reconstruct"}, "pipeline": {"foot", "pipeline"}}
#: the stages' config modules, which the pipeline drivers may import
CONFIG_MODULES = ("synth.config", "synth.command_config", "train.config", "reconstruct.config")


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
    """What a driver imports of a stage is its schema: no stage code, no heavy library (a config
    module may build on another)."""
    path = REPO / (module.replace(".", "/") + ".py")
    assert _imported_modules(path) <= {"__future__", "dataclasses", "typing", "foot.config", *CONFIG_MODULES}, module


def test_the_rule_sees_imports_inside_functions(tmp_path):
    p = tmp_path / "m.py"
    p.write_text("def f():\n    from train.loop import train\n    import reconstruct.run\n")
    assert _imported_packages(p) == {"train", "reconstruct"}


def test_every_rename_goes_through_foot_atomic():
    """Files and folders are put in place only by foot.io.atomic's helpers (temporary name, rename,
    clean-up on failure): no other os.replace / Path.replace in the packages."""
    import re
    offenders = [str(p.relative_to(REPO)) for pkg in PACKAGES + ("benchmarks",)
                 for p in sorted((REPO / pkg).rglob("*.py"))
                 if p.name != "atomic.py" and re.search(r"os\.replace\(|\.replace\((tmp|stage|new)\b", p.read_text())]
    assert not offenders, offenders


#: the lines that may read ``sys.argv`` (stripped): a ``main(argv=None)`` taking its default
#: arguments, handing them straight to ``from_cli``, or a ``__main__`` shim calling ``main``
ARGV_LINES = (r"argv = (list\()?sys\.argv\[1:\] if argv is None else argv\)?",
              r".*\bfrom_cli\(\w+, (list\()?sys\.argv\[1:\] if argv is None else argv\)?, .*",
              r"(raise SystemExit\(|sys\.exit\()?main\(sys\.argv\[1:\]\)\)?")


def _argv_offenders(path: Path) -> list[str]:
    """``LINE: text`` of each line of ``path`` that reads sys.argv other than as ARGV_LINES allow
    (foot/config_hydra.py's hydra_main hands the whole ``sys.argv[1:]`` to hydra's checks: its one
    exception)."""
    import re
    hydra_main = path == REPO / "foot" / "config_hydra.py"
    return [f"{i}: {line.strip()}" for i, line in enumerate(path.read_text().splitlines(), 1)
            if "sys.argv" in line and not any(re.fullmatch(a, line.strip()) for a in ARGV_LINES)
            and not (hydra_main and "sys.argv" not in line.replace("sys.argv[1:]", ""))]


def test_one_way_to_call_a_command():
    """Every command reads its arguments one way: the hydra stage commands through
    ``foot.config_hydra.hydra_main``, every other command and benchmark through
    ``foot.config.from_cli`` (``key=value`` over a frozen dataclass's defaults; ``--help``
    lists every key). Checked over the git-tracked python files of the packages and
    ``benchmarks/`` (tests/ holds no commands; its child scripts may read argv):

    - no ``import argparse`` / ``from argparse import``;
    - no ``@hydra.main`` but the one inside ``hydra_main`` (foot/config_hydra.py);
    - ``sys.argv`` only on a line of ARGV_LINES: ``argv = [list(]sys.argv[1:] if argv is None
      else argv[)]`` (a ``main(argv=None)``'s default), that same expression as the argument
      list of a ``from_cli(CLS, ..., USAGE)`` call, or ``main(sys.argv[1:])`` (optionally in
      ``raise SystemExit(...)`` / ``sys.exit(...)``); foot/config_hydra.py (hydra_main) may also
      hand on the whole ``sys.argv[1:]`` elsewhere. So never ``sys.argv[1]``, ``sys.argv[2:]``, a
      loop over the arguments or a scan of them before hydra sees them;
    - a module with an ``if __name__ == "__main__":`` block calls ``from_cli(`` or
      ``hydra_main(`` itself, or that block imports ``main`` from a project module that does
      (``foot/scene/__main__.py`` -> ``foot.scene.check``)."""
    import re
    files = command_files()
    assert REPO / "benchmarks" / "soak.py" in files and REPO / "foot" / "config_hydra.py" in files
    argparse_users = [str(p.relative_to(REPO)) for p in files
                      if re.search(r"^\s*(import\s+argparse|from\s+argparse\s+import)\b", p.read_text(), re.M)]
    assert not argparse_users, f"argparse in {argparse_users}: use foot.config.from_cli"
    hydra_mains = {str(p.relative_to(REPO)): len(re.findall(r"@hydra\.main\b", p.read_text())) for p in files}
    assert {k: n for k, n in hydra_mains.items() if n} == {"foot/config_hydra.py": 1}, "use foot.config_hydra.hydra_main"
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


# ---- rooms: import cycles, sizes, one home for the test helpers -------------------------------

#: the most lines a room of foot (a subpackage, or foot's own top-level modules) may hold
ROOM_LINES = 1600
#: the most lines one module of the packages or the benchmarks may hold
MODULE_LINES = 350


def _module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _project_modules() -> dict[str, Path]:
    """{dotted name: file} of the project's tracked python files (untracked scratch files are
    nobody's dependency)."""
    return {_module_name(p): p for p in tracked_files(MODULE_DIRS)}


def _import_edges(path: Path, modules) -> set[str]:
    """The project modules a file imports, anywhere in it (function-level imports included):
    ``from a.b import c`` is ``a.b.c`` when that is a module, else ``a.b``; relative imports are
    resolved against the file's package."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            for a in node.names:
                found.add(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base)
    return {m for m in found if m in modules and m != name}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    import sys
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, 10000))
    try:
        for v in sorted(graph):
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(old)
    return out


def test_no_import_cycles():
    """No two modules of the project import each other, directly or around a circle (imports
    inside functions count: a circle is a knot in the design even when it happens to load)."""
    modules = _project_modules()
    graph = {m: _import_edges(p, modules) for m, p in modules.items()}
    assert not _cycles(graph), f"import cycles: {_cycles(graph)}"


def test_the_cycle_rule_sees_function_level_and_relative_imports(tmp_path):
    graph = {"a.x": {"a.y"}, "a.y": {"a.z"}, "a.z": {"a.x"}, "a.w": {"a.x"}}
    assert _cycles(graph) == [["a.x", "a.y", "a.z"]]
    assert _cycles({"a.x": {"a.y"}, "a.y": set()}) == []
    modules = _project_modules()
    edges = _import_edges(REPO / "reconstruct" / "poses" / "sheet.py", modules)
    assert "reconstruct.poses.config" in edges and "reconstruct.poses.sheet_outline" in edges


def test_every_project_import_resolves():
    """Every import of a project module, in the packages, benchmarks and tests, names a module
    that exists (the layout moved: no import may still name an old path)."""
    modules = _project_modules()
    tops = set(MODULE_DIRS)
    bad = []
    for m, p in modules.items():
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            bad += [f"{m}: {n}" for n in names if n.split(".")[0] in tops and n not in modules]
    assert not bad, bad


def test_test_helpers_have_one_home():
    """Shared test code lives in ``tests/helpers/`` and is imported as ``tests.helpers.X``, by
    tests and benchmarks alike: no bare ``import helper_module``, no test module importing
    another test module or conftest (fixtures reach the tests through pytest); benchmarks may
    import each other relatively."""
    local = {p.stem for p in (REPO / "tests").glob("*.py")} | {"helpers"}
    bad = []
    for p in tracked_files(("tests", "benchmarks")):
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = ["." * node.level + (node.module or "")]
            for n in names:
                head = n.split(".")[0]
                if (n.startswith(".") and p.parent.name == "tests") or head in local or head == "conftest" or \
                        (head == "tests" and not (n == "tests.helpers" or n.startswith("tests.helpers."))):
                    bad.append(f"{p.relative_to(REPO)}: {n}")
    assert not bad, f"import shared test code as tests.helpers.X: {bad}"
    helpers = {p.name for p in (REPO / "tests").glob("*.py")} - {"conftest.py", "__init__.py"}
    assert all(n.startswith("test_") for n in helpers), f"helper modules outside tests/helpers: {helpers}"


def _lines(path: Path) -> int:
    return len(path.read_text().splitlines())


def test_foot_rooms_stay_small():
    """Each subpackage of foot (and foot's own top-level modules) stays under ROOM_LINES lines,
    so a newcomer can read a room; each subpackage says what it is for in its ``__init__``
    docstring and re-exports nothing (import from the module path)."""
    foot = REPO / "foot"
    rooms = {d.name: sum(_lines(p) for p in d.rglob("*.py")) for d in foot.iterdir()
             if d.is_dir() and (d / "__init__.py").is_file()}
    rooms["(top)"] = sum(_lines(p) for p in foot.glob("*.py"))
    assert len(rooms) >= 4, rooms
    big = {k: n for k, n in rooms.items() if n >= ROOM_LINES}
    assert not big, f"foot rooms over {ROOM_LINES} lines: {big}"
    for init in [*foot.glob("*/__init__.py"), *(REPO / "reconstruct").glob("*/__init__.py")]:
        tree = ast.parse(init.read_text())
        assert ast.get_docstring(tree), f"{init.relative_to(REPO)}: say what the room is for"
        assert all(isinstance(n, ast.Expr) for n in tree.body), f"{init.relative_to(REPO)} re-exports: import from the module"


def test_modules_stay_small():
    big = {str(p.relative_to(REPO)): _lines(p) for d in ("foot", "reconstruct", "train", "pipeline", "synth", "benchmarks")
           for p in (REPO / d).rglob("*.py")
           if _lines(p) > MODULE_LINES}
    assert not big, f"modules over {MODULE_LINES} lines (split them at a seam): {big}"
