"""House rule: the algorithm cores never import the shells."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"cosim", "fmpy", "pythonfmu", "can", "time", "dask"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


@pytest.mark.parametrize("package", ["controllers", "human_models"])
def test_cores_import_no_shell(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"{package}/ has no Python files"
    bad = {str(f.relative_to(ROOT)): sorted(_imports(f) & FORBIDDEN) for f in files}
    bad = {k: v for k, v in bad.items() if v}
    assert bad == {}


def test_checker_catches_forbidden_import(tmp_path):
    f = tmp_path / "x.py"
    f.write_text("import time\nfrom cosim.master import Master\nimport numpy\n")
    assert _imports(f) & FORBIDDEN == {"time", "cosim"}
