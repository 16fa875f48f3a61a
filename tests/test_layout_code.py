"""How the project's modules are written: every public function of synth and pipeline says
what it does (and gives a shape for the arrays it takes), and imports sit at the top of their
modules but for the three kinds docs/conventions.md ("Imports and commands") allows."""
import ast
import re
from pathlib import Path

import pytest

from tests.helpers.tracked import MODULE_DIRS, REPO, command_files


def test_public_functions_of_synth_and_pipeline_say_what_they_do():
    """Every top-level public function and class of synth and pipeline has a docstring (foot and
    reconstruct state shapes, frames and units in theirs)."""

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
    files = command_files()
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
