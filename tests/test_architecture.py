"""The import rules of DESIGN.md, enforced by walking every module's imports.

Each package may import only the packages listed for it; a new edge is a
decision, so it is made here on purpose, not by accident.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# package -> the first-party packages it may import (itself always allowed)
ALLOWED: dict[str, set[str]] = {
    "backend.petri": set(),
    "backend.analysis": {"backend.petri"},
    "backend.learning": set(),
    "backend.executor": {"backend.petri"},
    # the Zenoh transport (backend.zenohnet) and ROS 2 actions (backend.ros2)
    "backend.taskserver": {"backend.petri", "backend.zenohnet", "backend.ros2"},
    "backend.store": {"backend.petri"},
    # the ROS 2 wire format: pure (names, CDR, hashes), used by the Zenoh parts
    "backend.ros2": set(),
    # Zenoh sessions and rmw_zenoh entities on top of the wire format
    "backend.zenohnet": {"backend.ros2"},
    # run exports (XES, CSV, MCAP) read the executor's records
    "backend.export": {"backend.petri", "backend.executor"},
    "backend.services": {
        "backend.petri",
        "backend.analysis",
        "backend.executor",
        "backend.learning",
        "backend.store",
        "backend.taskserver",
        "backend.ros2",
        "backend.zenohnet",
        "backend.export",
    },
    "backend.api": {"backend.services", "backend.petri"},
    "backend.commands": {
        "backend.petri",
        "backend.analysis",
        "backend.executor",
        "backend.learning",
        "backend.taskserver",
        "backend.ros2",
        "backend.zenohnet",
        "backend.services",
        "backend.store",
        "backend.api",
        "backend.commands",
        "backend.export",
    },
    "robot_sim": set(),
    # starts rtm's processes for tests, bench/ and examples/ by their command
    # lines only, so it may import no rtm package at all
    "backend.launch": set(),
}

# third-party modules a package must never import
FORBIDDEN_THIRD_PARTY: dict[str, set[str]] = {
    "backend.petri": {"fastapi", "starlette", "uvicorn", "websockets", "httpx", "viser", "scipy"},
    "backend.analysis": {"fastapi", "starlette", "uvicorn", "websockets", "httpx", "viser"},
    "backend.executor": {
        "fastapi",
        "starlette",
        "uvicorn",
        "websockets",
        "httpx",
        "viser",
        "socket",
        "zenoh",
    },
    "backend.learning": {"fastapi", "starlette", "uvicorn", "websockets", "httpx", "viser"},
    "backend.ros2": {"zenoh", "fastapi", "starlette", "uvicorn", "websockets", "httpx", "socket"},
    "backend.zenohnet": {"fastapi", "starlette", "uvicorn", "websockets", "httpx"},
    "backend.export": {"fastapi", "starlette", "uvicorn", "websockets", "httpx", "viser"},
    "robot_sim": {"fastapi", "starlette", "uvicorn"},
    # the standard library only: bench/ and examples/ import it without the service's stack
    "backend.launch": {"fastapi", "starlette", "uvicorn", "websockets", "httpx", "viser", "pytest"},
}
# viser is allowed in robot_sim only inside robot_sim/viewer/
VISER_ONLY_IN = "robot_sim.viewer"

FIRST_PARTY = ("backend", "robot_sim")


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, module: str) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            found.append((node.lineno, name))
    return found


def _owner(module: str) -> str | None:
    for pkg in sorted(ALLOWED, key=len, reverse=True):
        if module == pkg or module.startswith(pkg + "."):
            return pkg
    return None


def _sources() -> list[Path]:
    files = [*ROOT.joinpath("backend").rglob("*.py"), *ROOT.joinpath("robot_sim").rglob("*.py")]
    return sorted(f for f in files if "__pycache__" not in f.parts)


def test_there_are_sources_to_check() -> None:
    names = {_module_name(p) for p in _sources()}
    assert "backend.petri.net" in names
    assert "backend.cli" in names
    assert "backend.launch" in names


def _problems(path: Path, module: str) -> list[str]:
    owner = _owner(module)
    problems: list[str] = []
    for lineno, name in _imports(path, module):
        top = name.split(".")[0]
        if owner is None:
            continue  # backend.cli and backend/__init__ may wire anything
        if top in FIRST_PARTY:
            target = _owner(name) or name
            if target == owner or target.startswith(owner + "."):
                continue
            if name in ("backend", "backend.__init__"):
                continue  # the version string
            if target not in ALLOWED[owner]:
                problems.append(f"line {lineno}: {owner} must not import {name}")
        else:
            if top in FORBIDDEN_THIRD_PARTY.get(owner, set()):
                problems.append(f"line {lineno}: {owner} must not import {top}")
            if top == "viser" and not module.startswith(VISER_ONLY_IN):
                problems.append(f"line {lineno}: viser only inside {VISER_ONLY_IN}")
    return problems


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_follow_the_layer_rules(path: Path) -> None:
    module = _module_name(path)
    problems = _problems(path, module)
    assert not problems, f"{module}: " + "; ".join(problems)


def test_checker_flags_forbidden_edges(tmp_path: Path) -> None:
    """The checker itself works on modules placed (virtually) in each layer."""
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import backend.petri\nfrom ..analysis import x\nimport viser\n", encoding="utf-8"
    )
    robot = _problems(probe, "robot_sim.probe")
    assert any("must not import backend.petri" in p for p in robot)
    assert any("viser only inside" in p for p in robot)
    petri = _problems(probe, "backend.petri.probe")
    assert petri == [
        "line 2: backend.petri must not import backend.analysis",
        "line 3: backend.petri must not import viser",
        "line 3: viser only inside robot_sim.viewer",
    ]
    assert _problems(probe, "backend.services.probe") == [
        "line 3: viser only inside robot_sim.viewer"
    ]


def _module_graph() -> dict[str, set[str]]:
    """Imports between modules (packages' ``__init__`` left out: a package
    re-exporting its modules is no cycle), including ``TYPE_CHECKING`` and
    function-level imports, since those too tie two modules together."""
    paths = {_module_name(p): p for p in _sources() if p.name != "__init__.py"}
    return {
        m: {name for _, name in _imports(p, m) if name in paths and name != m}
        for m, p in paths.items()
    }


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` as a path, or None (iterative DFS)."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    for root in sorted(graph):
        if root in state:
            continue
        stack = [(root, iter(sorted(graph[root])))]
        state[root] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                state[node] = 2
                stack.pop()
            elif state.get(child) == 1:
                path = [n for n, _ in stack]
                return [*path[path.index(child) :], child]
            elif child not in state:
                state[child] = 1
                stack.append((child, iter(sorted(graph[child]))))
    return None


def test_no_module_imports_itself_through_others() -> None:
    cycle = _cycle(_module_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_cycle_finder_finds_a_cycle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def _store_reads(path: Path) -> list[int]:
    """Lines of ``path`` that read an attribute named ``store`` (``services.store``,
    ``self.services.store``): the API reaches the store only through a service."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    return sorted(
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute) and node.attr == "store"
    )


def test_routes_and_the_hub_call_services_not_the_store() -> None:
    api = sorted(
        p for p in ROOT.joinpath("backend", "api").rglob("*.py") if "__pycache__" not in p.parts
    )
    assert any(p.name == "hub.py" for p in api)
    found = {str(p.relative_to(ROOT)): lines for p in api if (lines := _store_reads(p))}
    assert found == {}, f"the API reads the store directly: {found}"


def test_store_reads_are_found(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text("def f(services):\n    return services.store.get_net('n')\n", encoding="utf-8")
    assert _store_reads(probe) == [2]
