"""The house's layering, read from the source: imports point down the data flow, and the CLI has no cycle.

Every import counts, those inside functions too (a lazy import is still an arrow).
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(path: Path) -> set[str]:
    """The dotted names a file imports: ``import a.b`` gives ``a.b``; ``from a import b`` gives ``a`` and ``a.b``
    (``b`` may be a module or a name in ``a``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert not node.level, f"{path}: a relative import; the project imports by absolute names"
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def upward_imports(folder: Path, forbidden: tuple[str, ...]) -> list[str]:
    """``file: module`` for every import in ``folder`` of a module under one of ``forbidden``."""
    return sorted(
        f"{path.relative_to(ROOT)}: {name}"
        for path in folder.rglob("*.py")
        for name in imported_modules(path)
        if any(name == f or name.startswith(f + ".") for f in forbidden)
    )


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` (node → nodes it points to) as its nodes, the first repeated at the end; or None."""
    state: dict[str, str] = {}  # "open" while on the current path, "done" once every path from it is explored

    def visit(node: str, path: list[str]) -> list[str] | None:
        path = [*path, node]
        state[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (cycle := visit(nxt, path)):
                return cycle
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node, [])):
            return cycle
    return None


def cli_import_graph() -> dict[str, set[str]]:
    """Module of avos_cli → the modules of avos_cli it imports."""
    modules = {f"avos_cli.{p.stem}": p for p in (ROOT / "avos_cli").glob("*.py") if p.stem != "__init__"}
    return {name: imported_modules(path) & set(modules) - {name} for name, path in modules.items()}


def test_find_cycle_finds_a_cycle_and_only_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"b"}}) == ["b", "c", "b"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_cli_modules_import_each_other_without_a_cycle():
    graph = cli_import_graph()
    assert "avos_cli.demo" in graph["avos_cli.main"]  # the graph sees `from avos_cli import (..., demo, ...)`
    assert find_cycle(graph) is None


def test_the_env_imports_nothing_of_the_stages_above_it():
    assert upward_imports(ROOT / "plugins" / "avos" / "env", ("avos.report", "avos.evaluation")) == []


def test_drawing_sits_below_every_stage():
    above = ("avos.env", "avos.evaluation", "avos.report", "avos.training", "avos.dataset", "avos.baselines")
    assert upward_imports(ROOT / "plugins" / "avos" / "drawing", above) == []
