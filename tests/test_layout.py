"""The layout's import rule: ``foot`` imports no stage, each stage imports only ``foot`` (and
libraries), and the ``pipeline`` drivers run the stages as commands instead of importing them:
of a stage they import only its config module (the frozen dataclasses of its commands' keys
and defaults), from which they build the stages' command lines."""
import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("foot", "synth", "train", "reconstruct", "pipeline")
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
    return _command_files_in(COMMAND_DIRS)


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
    files = _command_files()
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

#: every folder whose modules take part in the cycle and resolution rules
MODULE_DIRS = PACKAGES + ("benchmarks", "tests")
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
    return {_module_name(p): p for p in _command_files_in(MODULE_DIRS)}


def _command_files_in(dirs) -> list[Path]:
    import subprocess
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--", *(f"{d}/*.py" for d in dirs)], cwd=REPO,
                             capture_output=True, text=True, check=True).stdout
        files = [REPO / f for f in out.split("\0") if f]
    except (OSError, subprocess.CalledProcessError):
        files = []
    return sorted(p for p in files if p.is_file()) or sorted(p for d in dirs for p in (REPO / d).rglob("*.py"))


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
    assert "reconstruct.config" in edges and "reconstruct.poses.sheet_outline" in edges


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
    for p in _command_files_in(("tests", "benchmarks")):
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


def test_public_functions_of_synth_and_pipeline_say_what_they_do():
    """Every top-level public function and class of synth and pipeline has a docstring (foot and
    reconstruct state shapes, frames and units in theirs)."""
    import ast
    bare = [f"{p.relative_to(REPO)}:{n.name}" for d in ("synth", "pipeline") for p in sorted((REPO / d).rglob("*.py"))
            for n in ast.parse(p.read_text()).body
            if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and not n.name.startswith("_") and not ast.get_docstring(n)]
    assert not bare, bare


#: parameter names that hold arrays (points, vertices, faces, matrices, per-pixel maps)
ARRAY_PARAMS = frozenset({"verts", "vertices", "faces", "points", "joints", "weights", "pose_map", "K", "R",
                          "matrix", "placement", "posed", "world_verts", "rest_verts", "gt_verts", "gt_faces",
                          "xy", "radii", "toc", "normal", "mask", "errors_mm", "colors", "rgb_linear", "z_p",
                          "uv", "face_uv", "eye", "centre", "bbox"})
#: a shape as the docstrings write one: ``(V, 3)``, ``(3,)``, ``(H, W)``, ``(5, B, 3)`` (not ``(min, max)``)
SHAPE = r"\(\s*(?:[A-Z]\w*|\d+)\s*(?:,\s*(?:[A-Z]\w*|\d+)\s*)*,\s*(?:[A-Z]\w*|\d+)?\s*\)"


def _public_functions(tree: ast.Module):
    """The top-level public functions of a module and the public methods of its public classes."""
    for n in tree.body:
        if isinstance(n, ast.FunctionDef) and not n.name.startswith("_"):
            yield n
        elif isinstance(n, ast.ClassDef) and not n.name.startswith("_"):
            yield from (m for m in n.body if isinstance(m, ast.FunctionDef) and not m.name.startswith("_"))


def _shapeless(path: Path) -> list[str]:
    """``FUNCTION [params]`` of each public function of ``path`` that takes an ARRAY_PARAMS
    parameter and names no shape in its docstring."""
    import re
    out = []
    for f in _public_functions(ast.parse(path.read_text(), str(path))):
        names = {a.arg for a in f.args.posonlyargs + f.args.args + f.args.kwonlyargs} & ARRAY_PARAMS
        if names and not re.search(SHAPE, ast.get_docstring(f) or ""):
            out.append(f"{f.name} {sorted(names)}")
    return out


def test_array_parameters_of_synth_and_pipeline_have_shapes():
    """A public function or method of synth and pipeline that takes a parameter named like an
    array (ARRAY_PARAMS: verts, faces, K, R, mask, ...) gives a shape in its docstring, such as
    ``(V, 3)`` or ``(H, W)`` (a check that one is there, not that each parameter has its own)."""
    bad = {str(p.relative_to(REPO)): s for d in ("synth", "pipeline") for p in sorted((REPO / d).rglob("*.py"))
           if (s := _shapeless(p))}
    assert not bad, f"say the shapes of these arrays in the docstring: {bad}"


def test_the_shape_rule_sees_what_it_should(tmp_path):
    p = tmp_path / "m.py"
    p.write_text('def a(verts):\n    """Vertices (V, 3), metres."""\n\n\n'
                 'def b(mask):\n    """A (3,) vector."""\n\n\n'
                 'def c(verts, faces):\n    """A mesh (min, max)."""\n\n\n'
                 'class D:\n    def e(self, K):\n        """Intrinsics."""\n\n    def _f(self, R):\n        pass\n\n\n'
                 'def _g(verts):\n    pass\n\n\n'
                 'def h(path):\n    """No arrays."""\n')
    assert _shapeless(p) == ["c ['faces', 'verts']", "e ['K']"]


# ---- imports at the top of modules ------------------------------------------------------------

#: modules that exist only inside Blender: bpy (imported by synth/blender.py's guarded
#: require_bpy alone) and what ships with it (mathutils), imported where Blender-only code needs it
BLENDER_ONLY = {"bpy": ("synth/blender.py",), "mathutils": ("synth/",)}
#: libraries that must load after bpy in a rendering process (both bundle Embree): imported
#: where they are used, in the packages a rendering process imports (foot and synth)
AFTER_BPY = {"pymeshlab": ("foot/", "synth/")}
#: the calls that parse a command's arguments (``main`` may dispatch only after one)
PARSERS = ("from_cli", "hydra_main")


def _calls(node, names) -> list[ast.Call]:
    return [n for n in ast.walk(node) if isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) in names]


def _late_import_offenders(path: Path, rel: str) -> list[str]:
    """``LINE: text`` of each function-level import of ``path`` (``rel``: its path from the
    repository root) but the three kinds the project allows (each with its ``# noqa: PLC0415``
    and a reason on its line):

    1. the dispatch of a command: an import of a project module in a function of a
       ``__main__.py`` shim, or in a command entry function of its module (``main``, after
       the call that parses the arguments, or a task handed to ``hydra_main``), so that
       ``--help`` and the checks of the keys need only the config;
    2. a module that exists only inside Blender (BLENDER_ONLY) where its code needs it;
    3. a library that must load after bpy in a rendering process (AFTER_BPY)."""
    text = path.read_text()
    lines, tree = text.splitlines(), ast.parse(text, str(path))
    tasks = {a.id for c in _calls(tree, ("hydra_main",)) for a in [*c.args[2:3], *(k.value for k in c.keywords
             if k.arg == "task")] if isinstance(a, ast.Name)}
    top = {n.name: n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
    bad = []

    def allowed(node, func) -> bool:
        line = lines[node.lineno - 1]
        if not re.search(r"#\s*noqa: PLC0415\W+\w", line):
            return False
        if isinstance(node, ast.ImportFrom) and node.level:
            heads = {"."}  # relative: a module of the project
        else:
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            heads = {n.split(".")[0] for n in names}
        for rules in (BLENDER_ONLY, AFTER_BPY):
            if len(heads) == 1 and (h := next(iter(heads))) in rules:
                return any(rel == w or (w.endswith("/") and rel.startswith(w)) for w in rules[h])
        if not heads <= {*MODULE_DIRS, "."}:
            return False
        if path.name == "__main__.py" or (func.name in tasks and func is top.get(func.name)):
            return True
        if func is top.get("main"):
            parsed = [c.lineno for c in _calls(func, PARSERS)]
            return bool(parsed) and node.lineno > min(parsed)
        return False

    def visit(node, func=None):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)) and func is not None and not allowed(child, func):
                bad.append(f"{rel}:{child.lineno}: {lines[child.lineno - 1].strip()}")
            is_function = isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            visit(child, child if func is None and is_function else func)  # the outermost function

    visit(tree)
    return bad


def test_imports_are_at_the_top_of_modules():
    """Every import of the packages and the benchmarks is at the top of its module (issue 23),
    but the kinds :func:`_late_import_offenders` allows: a command's dispatch to the module
    that does its work once its arguments are parsed, Blender's own modules in Blender-only
    code, pymeshlab where a rendering process must load bpy first. A module whose function
    wants a heavy import for speed is split instead (the command's keys in a light module,
    the work in another), or the function moves to the module it belongs to."""
    files = _command_files()
    bad = [b for p in files for b in _late_import_offenders(p, str(p.relative_to(REPO)))]
    assert not bad, "imports inside functions (move them to the top, see this test's docstring):\n" + "\n".join(bad)


@pytest.mark.parametrize("rel, source, ok", [
    ("foot/x.py", "def f():\n    import numpy as np  # noqa: PLC0415  (numpy: +0.1 s on --help)\n", False),
    ("foot/x.py", "def f():\n    from foot.io import exr  # noqa: PLC0415  (lazy)\n", False),
    ("foot/__main__.py", "def f():\n    from foot.io import exr  # noqa: PLC0415  (dispatch)\n", True),
    ("foot/__main__.py", "def f():\n    from foot.io import exr\n", False),
    ("foot/__main__.py", "def f():\n    import numpy  # noqa: PLC0415  (dispatch)\n", False),
    ("train/x.py", "def main(argv=None):\n    a = from_cli(A, argv, U)\n"
                   "    from train.loop import train  # noqa: PLC0415  (dispatch)\n", True),
    ("train/x.py", "def main(argv=None):\n    from train.loop import train  # noqa: PLC0415  (dispatch)\n"
                   "    a = from_cli(A, argv, U)\n", False),
    ("train/x.py", "def helper():\n    a = from_cli(A, argv, U)\n"
                   "    from train.loop import train  # noqa: PLC0415  (dispatch)\n", False),
    ("train/x.py", "def task(c):\n    from .loop import train  # noqa: PLC0415  (dispatch)\n\n\n"
                   "def main():\n    hydra_main('train', C, task)\n", True),
    ("synth/blender.py", "def require_bpy():\n    import bpy  # noqa: PLC0415 - lazy on purpose\n", True),
    ("synth/render.py", "def f():\n    import bpy  # noqa: PLC0415 - lazy\n", False),
    ("synth/shaders/world.py", "class W:\n    def f(self):\n        from mathutils import Vector  # noqa: PLC0415 - ships with bpy\n", True),
    ("foot/standins/x.py", "def f():\n    import pymeshlab  # noqa: PLC0415  (after bpy: Embree)\n", True),
    ("reconstruct/x.py", "def f():\n    import pymeshlab  # noqa: PLC0415  (after bpy: Embree)\n", False),
    ("foot/x.py", "import numpy\n\n\nclass A:\n    x = 1\n\n\nif __name__ == '__main__':\n    from foot.x import main\n", True),
])
def test_the_late_import_rule_sees_what_it_should(tmp_path, rel, source, ok):
    p = tmp_path / Path(rel).name
    p.write_text(source)
    assert (not _late_import_offenders(p, rel)) == ok, _late_import_offenders(p, rel)
