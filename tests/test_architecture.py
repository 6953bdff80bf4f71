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
    (pkg / "harness" / "loop.py").write_text("from trackers.catalog import get_tracker\n")
    (pkg / "scene.py").write_text("from trackers.hand.model import QuadricHand\n")
    assert forbidden_imports(pkg, ("trackers",), ("harness",)) == ["sim/scene.py imports trackers.hand.model"]


def module_graph(roots):
    """{module: modules of ``roots`` it imports}, relative and function-level imports included
    (``from . import x`` counts as importing ``pkg.x``)."""
    mods = {}
    for root in roots:
        for p in sorted(root.rglob("*.py")):
            parts = p.relative_to(root.parent).with_suffix("").parts
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    graph = {m: set() for m in mods}
    for m, p in mods.items():
        pkg = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(pkg[:len(pkg) - node.level + 1] + ([node.module] if node.module else []))
                names = [base] + [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            graph[m] |= {n for n in names if n in mods and n != m}
    return graph


def import_cycles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_itself_in_a_circle():
    graph = module_graph([REPO / "models", REPO / "sim", REPO / "trackers"])
    assert "sim.render.pyrender_backend" in graph and graph["sim.scene"]
    assert import_cycles(graph) == []


def test_the_cycle_check_finds_a_lazy_circle(tmp_path):
    pkg = tmp_path / "sim"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import f\n")
    (pkg / "b.py").write_text("def f():\n    from . import a\n    return a\n")
    (pkg / "c.py").write_text("import sim.a\n")
    assert import_cycles(module_graph([pkg])) == [["sim.a", "sim.b"]]
