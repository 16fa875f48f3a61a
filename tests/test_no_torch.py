"""foot/ and reconstruct/ never import torch: FIND and both fits are numpy (torch's import
alone cost the reconstruct command about 1 s); only train/ and its tests and benchmarks use it."""
import ast
import subprocess
import sys

from tests.helpers.tracked import REPO, tracked_files

_IMPORT_ALL = """
import importlib, pkgutil, sys
import foot, reconstruct
import reconstruct.__main__
names = [m.name for p in (foot, reconstruct) for m in pkgutil.walk_packages(p.__path__, p.__name__ + ".")]
for name in names:
    importlib.import_module(name)
print(len(names))
print(sorted(m for m in sys.modules if m == "torch" or m.startswith("torch.")))
"""


def test_importing_every_foot_and_reconstruct_module_leaves_torch_out():
    proc = subprocess.run([sys.executable, "-c", _IMPORT_ALL], capture_output=True, text=True,
                          timeout=180, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    n_modules, torch_modules = proc.stdout.strip().splitlines()[-2:]
    assert int(n_modules) > 50        # the walk reached the packages' modules
    assert torch_modules == "[]"


def _imports_torch(path) -> bool:
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                 [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
        if any(n == "torch" or n.startswith("torch.") for n in names):
            return True
    return False


def test_no_foot_or_reconstruct_source_imports_torch(tmp_path):
    files = tracked_files(("foot", "reconstruct"))
    offenders = [str(p.relative_to(REPO)) for p in files if _imports_torch(p)]
    assert len(files) > 50 and not offenders, f"torch imported in {offenders}"
    probe = tmp_path / "probe.py"   # the rule sees function-level imports
    probe.write_text("def f():\n    from torch.nn import functional\n")
    assert _imports_torch(probe)
