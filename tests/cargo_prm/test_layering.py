"""The core knows no robot: no module under cargo_prm/ imports indoor, urban or sitl (at any
level, lazily inside a function included), and the core's modules import no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / "cargo_prm"
ROBOTS = {"indoor", "urban", "sitl"}


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


def test_core_imports_no_robot_package():
    modules = sorted(CORE.rglob("*.py"))
    assert len(modules) > 10  # the scan sees the package
    bad = [f"{p.relative_to(CORE.parent)}:{line} imports {name}"
           for p in modules for line, name in _imports(p) if name.split(".")[0] in ROBOTS]
    assert not bad, "\n".join(bad)


def test_scanner_sees_lazy_imports(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    from urban.world import UrbanWorld\n    import sitl.cli\n")
    assert [name for _, name in _imports(probe)] == ["urban.world", "sitl.cli"]


def test_core_has_no_import_cycle():
    graph: dict[str, set[str]] = {}
    for path in CORE.rglob("*.py"):
        rel = path.relative_to(CORE.parent).with_suffix("")
        name = ".".join(p for p in rel.parts if p != "__init__")
        graph[name] = {n for _, n in _imports(path) if n.startswith("cargo_prm.")}
    for name in graph:  # importing a package imports its __init__: edges to it are not cycles
        graph[name] = {d for d in graph[name] if d in graph and d != "cargo_prm"}

    def reaches(start: str, target: str) -> bool:
        seen, todo = set(), [start]
        while todo:
            node = todo.pop()
            for nxt in graph.get(node, ()):
                if nxt == target:
                    return True
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return False

    cycles = [name for name in graph if reaches(name, name)]
    assert not cycles, f"import cycles through {sorted(cycles)}"
