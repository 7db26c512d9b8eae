"""The tree's shape.

- The packages import one way (learner -> matcher -> sim, never back).
- Inside a package, its rooms (a subpackage, or a module at its top) import downwards only, in the
  order ROOMS names; each subpackage's docstring says what it may import, and says the truth.
- No two modules import each other, directly or round a longer loop (module-level and
  function-level imports alike: a cycle hidden in a function still ties the two modules together).
- No room holds more than about a dozen modules, and the README's map names every module in its
  room's row.
"""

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
# Each package's rooms, from the bottom up: a room imports only the rooms before it (and itself).
ROOMS = {
    "c4il_sim": [
        "errors", "conventions", "env", "demonstrations", "nodes", "record", "dataset_cli", "train_expert",
    ],
    "c4il_matcher": [
        "errors", "body", "matching", "reward", "stream", "node", "bench", "plot", "cli_match",
    ],
    "c4il_learner": [
        "errors", "cli", "training", "ros", "experiments", "graph", "deployment", "commands",
    ],
}  # fmt: skip
MAX_MODULES_PER_ROOM = 12


def _package_dir(package: str) -> Path:
    return ROOT / "src" / package / package


def _modules() -> dict[str, Path]:
    """Every module of the three packages, by dotted name (a package's ``__init__`` by the package's)."""
    found = {}
    for package in ALLOWED:
        base = _package_dir(package)
        for path in sorted(base.rglob("*.py")):
            parts = path.relative_to(base).with_suffix("").parts
            parts = parts[:-1] if parts[-1] == "__init__" else parts
            found[".".join((package, *parts))] = path
    return found


def room_of(module: str) -> str | None:
    """``c4il_matcher.reward.model`` -> ``reward``; a package itself -> None."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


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


def test_every_module_lives_in_a_named_room() -> None:
    for package, rooms in ROOMS.items():
        base = _package_dir(package)
        found = {p.stem for p in base.glob("*.py")} | {p.parent.name for p in base.glob("*/__init__.py")}
        assert found - {"__init__"} == set(rooms), (
            f"{package}: rooms in the tree but not in ROOMS {sorted(found - set(rooms) - {'__init__'})}, "
            f"in ROOMS but not in the tree {sorted(set(rooms) - found)}"
        )
        assert not list(base.glob("*/*/__init__.py")), f"{package}: a room inside a room"


def test_rooms_import_only_downwards() -> None:
    known = set(_modules())
    wrong = []
    for module, path in _modules().items():
        package, room = module.split(".")[0], room_of(module)
        if room is None:
            continue
        below = ROOMS[package][: ROOMS[package].index(room) + 1]
        for target in imports_of(path, known):
            if target.split(".")[0] == package and room_of(target) not in (None, *below):
                wrong.append(f"{module} ({room}) imports {target} ({room_of(target)}), a room above it")
    assert not wrong, "\n".join(wrong)


def _may_import(docstring: str) -> tuple[list[str], set[str]]:
    """The rooms and the other packages a subpackage's docstring says it may import."""
    line = next((ln for ln in docstring.splitlines() if ln.startswith("May import:")), None)
    assert line is not None, "no line 'May import: rooms; packages.'"
    rooms, _, packages = line.removeprefix("May import:").rstrip(".").partition(";")
    names = [r.strip() for r in rooms.split(",") if r.strip()]
    return names, {p.strip() for p in packages.split(",") if p.strip()}


def test_each_room_says_what_it_is_for_and_what_it_may_import() -> None:
    modules = _modules()
    known = set(modules)
    for package, rooms in ROOMS.items():
        for room in rooms:
            init = _package_dir(package) / room / "__init__.py"
            if not init.exists():
                continue  # a module at the package's top: its own docstring says what it is
            doc = ast.get_docstring(ast.parse(init.read_text())) or ""
            purpose = doc.split("May import:")[0].split()
            assert len(purpose) >= 10, f"{package}.{room}: say what the room is for"
            said_rooms, said_packages = _may_import(doc)
            assert said_rooms == rooms[: rooms.index(room)], (
                f"{package}.{room} says it may import {said_rooms}; the rooms below it are "
                f"{rooms[: rooms.index(room)]}"
            )
            assert said_packages <= ALLOWED[package] - {package}, f"{package}.{room}: {said_packages}"
            used = {
                t.split(".")[0]
                for m, p in modules.items()
                if m.startswith(f"{package}.{room}.")
                for t in imports_of(p, known)
            } - {package}
            assert used <= said_packages, f"{package}.{room} imports {sorted(used - said_packages)} unsaid"


def test_no_room_is_a_long_list() -> None:
    for package in ALLOWED:
        base = _package_dir(package)
        for folder in [base, *(p.parent for p in base.glob("*/__init__.py"))]:
            modules = [p for p in folder.glob("*.py") if p.stem != "__init__"]
            assert len(modules) <= MAX_MODULES_PER_ROOM, (
                f"{folder.relative_to(ROOT)} holds {len(modules)} modules: split it in rooms"
            )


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


def test_the_readme_module_map_names_every_module_in_its_rooms_row() -> None:
    readme = (ROOT / "README.md").read_text()
    for package, rooms in ROOMS.items():
        base = _package_dir(package)
        top = sorted(r for r in rooms if not (base / r).is_dir())
        row = next((ln for ln in readme.splitlines() if ln.startswith(f"| `{package}` |")), "")
        named = set(re.findall(r"`([a-z_0-9]+)\.py`", row))
        assert named == set(top), f"README's `{package}` row names {sorted(named)}, not {top}"
        for room in (r for r in rooms if (base / r).is_dir()):
            rows = [ln for ln in readme.splitlines() if ln.startswith(f"| `{package}/{room}/` |")]
            assert len(rows) == 1, f"README's module map has no row `{package}/{room}/`, or two"
            named = set(re.findall(r"`([a-z_0-9]+)\.py`", rows[0]))
            modules = {p.stem for p in (base / room).glob("*.py")} - {"__init__"}
            assert named == modules, (
                f"README's {package}/{room}/ row: missing {sorted(modules - named)}, "
                f"not in the tree {sorted(named - modules)}"
            )


def test_the_tests_map_names_every_test_file_once() -> None:
    table = (ROOT / "tests" / "README.md").read_text()
    named = re.findall(r"`(test_[a-z_0-9]+\.py)`", table.split("| room | its tests |")[1])
    on_disk = sorted(p.name for p in (ROOT / "tests").glob("test_*.py"))
    twice = sorted({n for n in named if named.count(n) > 1})
    assert sorted(named) == on_disk, (
        f"tests/README.md: missing {sorted(set(on_disk) - set(named))}, "
        f"not on disk {sorted(set(named) - set(on_disk))}, twice {twice}"
    )
