"""foot/ is the pure-Python core: it never imports Blender's bpy."""
import pathlib
import re
import subprocess
import sys

import foot

FOOT_DIR = pathlib.Path(foot.__file__).parent

_IMPORT_ALL = """
import importlib, pkgutil, sys
import foot
names = [m.name for m in pkgutil.walk_packages(foot.__path__, "foot.")]
for name in names:
    importlib.import_module(name)
print(len(names))
print("bpy" in sys.modules)
"""


def test_importing_every_foot_module_leaves_bpy_out():
    proc = subprocess.run([sys.executable, "-c", _IMPORT_ALL], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    n_modules, has_bpy = proc.stdout.split()[-2:]
    expected = len([p for p in FOOT_DIR.rglob("*.py") if p.name != "__init__.py"])
    assert int(n_modules) >= expected > 0
    assert has_bpy == "False"


def test_no_source_file_in_foot_mentions_bpy_imports():
    pattern = re.compile(r"^\s*(import\s+bpy\b|from\s+bpy\b)|__import__\(\s*['\"]bpy|"
                         r"import_module\(\s*['\"]bpy", re.MULTILINE)
    offenders = [str(p) for p in FOOT_DIR.rglob("*.py") if pattern.search(p.read_text())]
    assert not offenders, f"bpy imported in {offenders}"
    assert len(list(FOOT_DIR.rglob("*.py"))) > 3
