"""The layout's import rule: ``foot`` imports no stage, each stage imports only ``foot`` (and
libraries), and the ``pipeline`` drivers run the stages as commands instead of importing them."""
import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("foot", "synth", "train", "reconstruct", "pipeline")
ALLOWED = {"foot": {"foot"}, "synth": {"foot", "synth"}, "train": {"foot", "train"},
           "reconstruct": {"foot", "reconstruct"}, "pipeline": {"foot", "pipeline"}}


def _imported_packages(path: Path) -> set[str]:
    """Top-level project packages a module imports (absolute imports, anywhere in the file)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found & set(PACKAGES)


@pytest.mark.parametrize("package", PACKAGES)
def test_packages_import_only_what_the_layout_allows(package):
    bad = {str(p.relative_to(REPO)): sorted(_imported_packages(p) - ALLOWED[package])
           for p in sorted((REPO / package).rglob("*.py"))}
    bad = {k: v for k, v in bad.items() if v}
    assert not bad, f"{package} may import only {sorted(ALLOWED[package])}: {bad}"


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
