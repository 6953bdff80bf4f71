"""Design rules that keep scores honest (ARCHITECTURE.md)."""

import ast

from conftest import REPO


def imported_modules(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module


def sim_imports(root):
    bad = []
    for path in sorted(root.rglob("*.py")):
        for mod in imported_modules(path):
            if mod == "sim" or mod.startswith("sim."):
                bad.append(f"{path.relative_to(root.parent)} imports {mod}")
    return bad


def test_trackers_never_import_sim():
    assert (REPO / "trackers" / "__init__.py").is_file()
    assert sim_imports(REPO / "trackers") == []


def test_the_import_check_catches_a_leak(tmp_path):
    pkg = tmp_path / "trackers"
    pkg.mkdir()
    (pkg / "leaky.py").write_text("import numpy\nfrom sim.groundtruth import geometric_truth\n")
    assert sim_imports(pkg) == ["trackers/leaky.py imports sim.groundtruth"]
