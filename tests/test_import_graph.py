"""The import graph has one direction (issue 12), read from the source with ``ast``: every import
counts, the function-local (lazy) ones too.

- app/ has no cycle: listener protocol and pipeline at the bottom, the listeners (recorder, view,
  estimates CSV) above, the commands (``app.commands``) on top;
- no command module imports another (what they share is in ``app.commands.args`` / ``.inputs``);
- nothing below the commands imports them;
- ``firmware_bridge`` (the protocol and the C firmware) imports nothing of ours, and the device
  registry's backends (named by strings) are all in ``drivers``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "drivers", "estimator", "firmware_bridge")
COMMAND_SHARED = {"app.commands", "app.commands.args", "app.commands.inputs"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}


def _imported_names(module: str, path: Path) -> set[str]:
    """Every dotted name an ``import`` / ``from ... import`` anywhere in the file may refer to."""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.add(target)
            out.update(f"{target}.{a.name}" for a in node.names)
    return out


def _graph() -> dict[str, set[str]]:
    """module -> the modules of ours it imports (a name resolves to its longest known module)."""
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for mod, path in mods.items():
        deps = set()
        for name in _imported_names(mod, path):
            parts = name.split(".")
            for k in range(len(parts), 0, -1):
                cand = ".".join(parts[:k])
                if cand in mods:
                    if cand != mod:
                        deps.add(cand)
                    break
        graph[mod] = deps
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


@pytest.fixture(scope="module")
def graph():
    return _graph()


def test_the_checker_sees_lazy_and_relative_imports_and_cycles(tmp_path):
    src = tmp_path / "x.py"
    src.write_text("import os\nfrom . import y\n\ndef f():\n    from ..b import c as d\n")
    names = _imported_names("app.sub.x", src)
    assert {"os", "app.sub", "app.sub.y", "app.b", "app.b.c"} <= names
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_the_graph_knows_the_packages(graph):
    assert "app.pipeline" in graph and "app.commands.live" in graph and "firmware_bridge.codec" in graph
    assert "app.listener" in graph["app.recorder"]  # a top-level import
    assert "app.recorder" in graph["app.session"]  # a function-local one


def test_app_has_no_import_cycle(graph):
    app = {m: {d for d in deps if d.split(".")[0] == "app"} for m, deps in graph.items() if m.split(".")[0] == "app"}
    assert _cycles(app) == []


def test_no_command_imports_another(graph):
    commands = {m for m in graph if m.startswith("app.commands.") and m not in COMMAND_SHARED}
    assert {"app.commands.replay", "app.commands.validate", "app.commands.live"} <= commands
    bad = {m: sorted(graph[m] & commands) for m in sorted(commands) if graph[m] & commands}
    assert bad == {}


def test_only_the_cli_imports_the_commands(graph):
    bad = {m: sorted(d for d in deps if d.startswith("app.commands"))
           for m, deps in graph.items() if not m.startswith("app.commands") and m != "app.cli"}
    assert {m: d for m, d in bad.items() if d} == {}
def test_firmware_bridge_imports_nothing_of_ours(graph):
    bad = {m: sorted(d for d in deps if not d.startswith("firmware_bridge"))
           for m, deps in graph.items() if m.startswith("firmware_bridge")}
    assert {m: d for m, d in bad.items() if d} == {}


def test_the_registry_opens_only_drivers():
    # backends are imported by name (strings), which the graph above cannot see
    from drivers.registry import BACKENDS, EMULATORS

    specs = {**BACKENDS, **{f"emu:{k}": v for k, v in EMULATORS.items()}}
    assert {k: v for k, v in specs.items() if not v.startswith("drivers.")} == {}
    assert EMULATORS["bridge"].startswith("drivers.emul.")
