"""The tree's shape: the packages import one way (learner -> matcher -> sim, never back), and no
two modules import each other, directly or round a longer loop (module-level and function-level
imports alike: a cycle hidden in a function still ties the two modules together)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Each package, and the packages it may import.
ALLOWED = {
    "c4il_sim": {"c4il_sim", "c4il_msgs"},
    "c4il_matcher": {"c4il_matcher", "c4il_sim", "c4il_msgs"},
    "c4il_learner": {"c4il_learner", "c4il_matcher", "c4il_sim", "c4il_msgs"},
}


def _modules() -> dict[str, Path]:
    found = {}
    for package in ALLOWED:
        for path in sorted((ROOT / "src" / package / package).glob("*.py")):
            found[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return found


def imports_of(path: Path, known: set[str]) -> set[str]:
    """The project modules ``path`` imports anywhere in it (``from pkg import module`` included)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] in ALLOWED or a.name in known}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            root = node.module.split(".")[0]
            if root in ALLOWED or root == "c4il_msgs":
                out.add(node.module)
                out |= {f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in known}
    return out


def test_packages_import_only_downwards() -> None:
    known = set(_modules())
    wrong = [
        f"{module} imports {target}"
        for module, path in _modules().items()
        for target in imports_of(path, known)
        if target.split(".")[0] not in ALLOWED[module.split(".")[0]]
    ]
    assert not wrong, wrong


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import loop of ``graph`` (module -> modules it imports), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt in graph and not state.get(nxt) and (loop := visit(nxt)):
                return loop
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if not state.get(start) and (loop := visit(start)):
            return loop
    return None


def test_no_module_imports_itself_round_a_loop() -> None:
    modules = _modules()
    known = set(modules)
    graph = {m: {t for t in imports_of(p, known) if t in known and t != m} for m, p in modules.items()}
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_the_loop_finder_finds_a_loop() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_readme_module_map_names_every_module_and_only_those() -> None:
    readme = (ROOT / "README.md").read_text()
    for package in ALLOWED:
        row = next(line for line in readme.splitlines() if line.startswith(f"| `src/{package}` |"))
        named = set(re.findall(r"`([a-z_0-9]+)\.py`", row))
        modules = {p.stem for p in (ROOT / "src" / package / package).glob("*.py")} - {"__init__"}
        assert named == modules, (
            f"README's {package} row: missing {sorted(modules - named)}, "
            f"not in the tree {sorted(named - modules)}"
        )
