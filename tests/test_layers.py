"""The package's layers point down: envs < models < agents < training < study, and no import
cycle anywhere (module-level and function-level imports alike)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "pavrl"

#: Modules of these layers must not import from the layers named after them.
LOWER_LAYERS = {
    "pavrl.envs": ("pavrl.models", "pavrl.agents", "pavrl.training", "pavrl.study"),
    "pavrl.models": ("pavrl.agents", "pavrl.training", "pavrl.study"),
    "pavrl.agents": ("pavrl.training", "pavrl.study"),
    "pavrl.config": ("pavrl.envs", "pavrl.models", "pavrl.agents", "pavrl.training", "pavrl.study"),
    "pavrl.training": ("pavrl.study",),
}


def import_graph() -> dict[str, set[str]]:
    """{module: the pavrl modules it imports} (``from pavrl import files`` -> pavrl.files)."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        modules[name.removesuffix(".__init__")] = path
    graph = {}
    for name, path in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("pavrl"):
                for alias in node.names:
                    child = f"{node.module}.{alias.name}"
                    targets.add(child if child in modules else node.module)
            elif isinstance(node, ast.Import):
                targets |= {a.name for a in node.names if a.name.startswith("pavrl")}
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def test_lower_layers_import_nothing_from_higher_ones():
    upward = [
        (module, target)
        for module, targets in import_graph().items()
        for layer, higher in LOWER_LAYERS.items()
        if module == layer or module.startswith(layer + ".")
        for target in targets
        if target.startswith(higher)
    ]
    assert upward == []


def test_no_import_cycle():
    graph = import_graph()
    # A package importing its own submodules (its __init__ re-exporting them) is not a cycle.
    edges = {m: {t for t in ts if not t.startswith(m + ".")} for m, ts in graph.items()}
    state: dict[str, int] = {}  # 1: on the path, 2: done
    cycle: list[str] = []

    def visit(node: str, path: list[str]) -> bool:
        state[node] = 1
        for target in sorted(edges[node]):
            if state.get(target) == 1:
                cycle.extend(path[path.index(target) :] + [target])
                return True
            if target not in state and visit(target, [*path, target]):
                return True
        state[node] = 2
        return False

    for module in sorted(edges):
        if module not in state and visit(module, [module]):
            break
    assert not cycle, " -> ".join(cycle)
