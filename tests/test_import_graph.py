"""The import graph of ``testbed/`` and ``controllers/`` has no circle (issue 29).

Every ``import`` and ``from ... import`` of a project module counts, at module level or inside a
function (a lazy import is still a dependency), except those under ``if TYPE_CHECKING:``. A
module's implicit import of its parent package is not an edge (it is how packages work).
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("controllers", "testbed")


def module_names() -> dict[str, Path]:
    """Dotted module name → file, for every module of the packages."""
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _type_checking_only(tree) -> set[int]:
    """ids of the import nodes inside ``if TYPE_CHECKING:`` blocks."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return skip


@functools.cache   # read once per session: the tests below share it (they only read it)
def import_graph() -> dict[str, set[str]]:
    """Module → the project modules it imports."""
    modules = module_names()
    graph = {name: set() for name in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        skip = _type_checking_only(tree)
        is_package = path.name == "__init__.py"
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:   # relative: from the module's package
                    package = name.split(".") if is_package else name.split(".")[:-1]
                    package = package[: len(package) - node.level + 1]
                    base = ".".join(package + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for target in targets:
                while target and target not in modules:   # import a.b.c of a module a.b
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph as [a, b, ..., a], or None."""
    state: dict[str, int] = {}   # 1 on the stack, 2 done
    for start in sorted(graph):
        if state.get(start):
            continue
        stack = [(start, iter(sorted(graph[start])))]
        path = [start]
        state[start] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                stack.pop()
                path.pop()
                state[node] = 2
            elif state.get(child) == 1:
                return path[path.index(child):] + [child]
            elif not state.get(child):
                state[child] = 1
                path.append(child)
                stack.append((child, iter(sorted(graph[child]))))
    return None


def floors(graph: dict[str, set[str]]) -> dict[str, int]:
    """Each module's floor: 0 for one that imports no project module, else 1 + its highest import's."""
    out: dict[str, int] = {}

    def floor(name):
        if name not in out:
            out[name] = 1 + max((floor(d) for d in graph[name]), default=-1)
        return out[name]

    for name in graph:
        floor(name)
    return out


def test_the_import_graph_has_no_circle():
    graph = import_graph()
    assert len(graph) > 40   # the walk found the modules
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_the_cycle_finder_finds_a_circle_and_the_graph_reader_sees_imports():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None
    graph = import_graph()
    assert "testbed.scenario.fields" in graph["testbed.scenario.schema"]
    assert "testbed.scenario.schema" not in graph["testbed.scenario.fields"]
    assert "controllers" in graph["testbed.factories"]


def test_controllers_never_import_the_testbed():
    graph = import_graph()
    assert not [(a, b) for a, b_ in graph.items() if a.startswith("controllers") for b in b_ if b.startswith("testbed")]


def reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    """Every module ``start`` imports, directly or through others."""
    seen, todo = set(), [start]
    while todo:
        for dep in graph[todo.pop()] - seen:
            seen.add(dep)
            todo.append(dep)
    return seen


def test_a_scenario_never_imports_the_setup_and_the_physics_world_never_the_recorder():
    """Loading a scenario is reading data (``testbed.build`` turns it into a run's objects), and
    the PyBullet world is watched by the recorder, never the other way round."""
    graph = import_graph()
    assert "testbed.build" not in reachable(graph, "testbed.scenario")
    assert not [d for d in reachable(graph, "testbed.worlds.bullet") if d.startswith("testbed.recording")]
    assert "testbed.scenario" in reachable(graph, "testbed.build")   # the reader sees the other direction


if __name__ == "__main__":   # the house in numbers: rooms, floors, circles
    graph = import_graph()
    level = floors(graph) if find_cycle(graph) is None else {}
    print(f"{len(graph)} modules, {1 + max(level.values(), default=-1)} floors, circle: {find_cycle(graph)}")
