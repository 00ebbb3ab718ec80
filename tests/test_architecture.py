"""The tree's layers (docs/architecture.md): imports point one way, no import cycle, no module over 450 lines."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "brdffit"
# lowest first: a module may import from its own layer and those before it, never after
LAYERS = ("_files", "_version", "_pytrees", "_programs", "_terms", "_models", "_data", "_fit", "_judge", "_analysis", "_report",
          "_demo", "_cli")
MAX_LINES = 450


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = ("brdffit",) + path.relative_to(PACKAGE).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _imports(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Every brdffit module each module imports, at the top or inside a function (relative imports)."""
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                for t in (target, *(f"{target}.{a.name}" for a in node.names)):
                    if t in modules and t != name:
                        found.add(t)
        graph[name] = found
    return graph


def _layer(name: str) -> int | None:
    parts = name.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def test_imports_point_down_the_layers():
    graph = _imports(_modules())
    upward = sorted(f"{a} -> {b}" for a, targets in graph.items() for b in targets
                    if _layer(a) is not None and _layer(b) is not None and _layer(b) > _layer(a))
    assert upward == []


def test_no_import_cycle():
    graph = _imports(_modules())
    graph = {a: {b for b in targets if b != "brdffit"} for a, targets in graph.items() if a != "brdffit"}
    state: dict[str, int] = {}
    cycles = []

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert cycles == []


def test_no_module_over_450_lines():
    long = {name: n for name, path in _modules().items() if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert long == {}


def test_the_graph_holds_the_imports_the_source_makes():
    """The checks above would pass on an empty graph: it holds what the source imports."""
    graph = _imports(_modules())
    assert "brdffit._fit._sandwich" in graph["brdffit._fit._assemble"]
    assert "brdffit._judge._adequacy" in graph["brdffit._judge._lsq"]
    assert _layer("brdffit._judge._lsq") > _layer("brdffit._fit._assemble")
