"""The import graph: no cycle among modules, and no service imports another part (only tapa_shared).

Lazy imports inside functions count: they are dependencies all the same. The tools may use each
other (the dataset builder runs the judge: tapa_train imports tapa_eval), services may not.
"""

from __future__ import annotations

import ast
from pathlib import Path

from tapatest import ROOT

PARTS = {
    "tapa_shared": "shared",
    "tapa_sim": "services/sim",
    "tapa_detector": "services/detector",
    "tapa_explorer": "services/explorer",
    "tapa_planner": "services/planner",
    "tapa_gateway": "services/gateway",
    "tapa_eval": "eval",
    "tapa_train": "train",
}


def _module(path: Path, base: Path) -> str:
    parts = path.relative_to(base).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, module: str) -> set[str]:
    """Every module it imports, at module level or inside a function (a lazy import is still a dependency)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            anchor = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
            target = ".".join([*anchor, node.module] if node.module else anchor)
            found |= {target} | {f"{target}.{a.name}" for a in node.names}
    return found


def _graph() -> dict[str, set[str]]:
    modules: dict[str, Path] = {}
    for package, folder in PARTS.items():
        base = ROOT / folder
        for path in (base / package).rglob("*.py"):
            modules[_module(path, base)] = path
    return {m: {d for d in _imports(p, m) if d in modules and d != m} for m, p in modules.items()}


SERVICES = {"tapa_sim", "tapa_detector", "tapa_explorer", "tapa_planner", "tapa_gateway"}


def test_services_import_only_tapa_shared():
    crossing = [(m, d) for m, deps in _graph().items() for d in deps
                if m.split(".")[0] in SERVICES and d.split(".")[0] not in (m.split(".")[0], "tapa_shared")]  # fmt: skip
    assert not crossing
    shared = [(m, d) for m, deps in _graph().items() if m.startswith("tapa_shared") for d in deps
              if not d.startswith("tapa_shared")]  # fmt: skip
    assert not shared, "tapa_shared is the ground floor: it imports no other part"


def test_no_import_cycle():
    graph, state, cycles = _graph(), {}, []

    def visit(module: str, path: list[str]) -> None:
        state[module] = "open"
        for dep in sorted(graph[module]):
            if state.get(dep) == "open":
                cycles.append([*path[path.index(dep) :], dep] if dep in path else [module, dep])
            elif dep not in state:
                visit(dep, [*path, dep])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert not cycles
