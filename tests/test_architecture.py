"""Design rules that keep scores honest (docs/ARCHITECTURE.md): who may import whom.

- ``models`` (the shared layer) imports neither ``sim`` nor ``trackers``;
- ``trackers`` never imports ``sim`` (a tracker sees frames, calibration and a declared init);
- the simulator imports no ``trackers``, except its harness (``sim/harness/``), the only code
  that holds both the ground truth and the trackers.
"""

import ast

import pytest
from conftest import REPO

#: package folder -> (packages it must not import, its subfolders exempt from the rule)
RULES = {
    "models": (("sim", "trackers"), ()),
    "trackers": (("sim",), ()),
    "sim": (("trackers",), ("harness",)),
}


def imported_modules(path):
    """Absolute module names imported anywhere in ``path`` (inside functions too)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module


def forbidden_imports(root, forbidden, exempt=()):
    """``"FILE imports MODULE"`` for every import of a ``forbidden`` package under ``root``
    (files under ``root/<exempt>`` are skipped)."""
    bad = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root)
        if rel.parts and rel.parts[0] in exempt:
            continue
        for mod in imported_modules(path):
            if mod.split(".")[0] in forbidden:
                bad.append(f"{path.relative_to(root.parent)} imports {mod}")
    return bad


@pytest.mark.parametrize("package", sorted(RULES))
def test_import_rules(package):
    forbidden, exempt = RULES[package]
    assert (REPO / package / "__init__.py").is_file()
    assert forbidden_imports(REPO / package, forbidden, exempt) == []


def test_the_harness_exists_where_the_exemption_says():
    assert (REPO / "sim" / "harness" / "__init__.py").is_file()


def test_the_import_check_catches_a_leak(tmp_path):
    pkg = tmp_path / "trackers"
    pkg.mkdir()
    (pkg / "leaky.py").write_text("import numpy\nfrom sim.groundtruth import geometric_truth\n")
    (pkg / "lazy.py").write_text("def f():\n    import sim.dataset as d\n    return d\n")
    assert forbidden_imports(pkg, ("sim",)) == ["trackers/lazy.py imports sim.dataset",
                                                "trackers/leaky.py imports sim.groundtruth"]


def test_the_exemption_covers_only_the_harness(tmp_path):
    pkg = tmp_path / "sim"
    (pkg / "harness").mkdir(parents=True)
    (pkg / "harness" / "loop.py").write_text("from trackers.protocol import get_tracker\n")
    (pkg / "scene.py").write_text("from trackers.hand.model import QuadricHand\n")
    assert forbidden_imports(pkg, ("trackers",), ("harness",)) == ["sim/scene.py imports trackers.hand.model"]
