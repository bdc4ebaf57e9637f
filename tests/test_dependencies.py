# SPDX-License-Identifier: GPL-3.0-or-later
"""Dependencies run one way (docs/architecture.md): addon -> shader_nodes -> core, inside the add-on
panels -> operators -> the facade addon.api -> addon internals, and no module imports itself back
through others. Read from the source (every import, also those inside functions), so a cycle or an
upward import that only a late import hides is still found."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("core", "shader_nodes", "addon")  # each may import only the ones before it


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    graph = {}
    for layer in LAYERS:
        for path in sorted((ROOT / layer).rglob("*.py")):
            name = _module_name(path)
            package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
            deps = set()
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.ImportFrom) and node.level:
                    base = package[:len(package) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                    if node.module:
                        deps.add(target)
                    deps.update(f"{target}.{a.name}" for a in node.names)
                elif isinstance(node, ast.ImportFrom) and node.module:
                    deps.add(node.module)
                elif isinstance(node, ast.Import):
                    deps.update(a.name for a in node.names)
            graph[name] = deps
    return {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_layers_import_only_downwards():
    graph = import_graph()
    assert len(graph) > 40  # the source was read
    upward = [f"{m} -> {d}" for m, deps in graph.items() for d in deps
              if LAYERS.index(d.split(".")[0]) > LAYERS.index(m.split(".")[0])]
    assert upward == []


def test_no_import_cycles():
    assert cycles(import_graph()) == []


# ----------------------------------------------------------------------------- inside the add-on

#: every module of addon/ and its level (docs/architecture.md, "Layers and the direction of dependencies")
ADDON_LEVELS = {
    "addon": "registration",  # register(): the classes of every level
    "addon.panels": "panels",
    "addon.operators_scatter": "operators",
    "addon.operators_tileset": "operators",
    "addon.api": "facade",
    "addon.properties": "state",  # the property groups the UI edits; their update callbacks push layers
    "addon.layers": "state",  # layer <-> modifier sync, used by the properties and the operators
    "addon.tilesets": "internals",
    "addon.materials": "internals",
    "addon.images": "internals",
    "addon.scatter": "internals",
    "addon.scatter_nodes": "internals",
    "addon.export": "internals",
    "addon.messages": "shared",  # error wording
    "addon.jobs": "shared",  # background jobs (no bpy)
    "addon.limits": "shared",  # the ranges of the numbers (no bpy)
    "addon.preferences": "shared",  # the add-on preferences and the cache folder
}
#: the levels a module of each level may import (its own level included)
ADDON_MAY_IMPORT = {
    "registration": {"registration", "panels", "operators", "facade", "state", "internals", "shared"},
    "panels": {"panels", "operators", "shared"},
    "operators": {"operators", "facade", "state", "shared"},
    "facade": {"facade", "internals", "shared"},
    "state": {"state", "internals", "shared"},
    "internals": {"internals", "shared"},
    "shared": {"shared"},
}


def addon_violations(graph: dict[str, set[str]]) -> list[str]:
    """``module -> import (level -> level)`` for every add-on import the table does not allow."""
    out = []
    for m, deps in sorted(graph.items()):
        if m not in ADDON_LEVELS:
            continue
        for d in sorted(deps):
            d = d if d in ADDON_LEVELS else d.rsplit(".", 1)[0]  # "addon.x.name" (from .x import name)
            if d in ADDON_LEVELS and ADDON_LEVELS[d] not in ADDON_MAY_IMPORT[ADDON_LEVELS[m]]:
                out.append(f"{m} -> {d} ({ADDON_LEVELS[m]} -> {ADDON_LEVELS[d]})")
    return out


def test_every_addon_module_has_a_level():
    graph = import_graph()
    addon = {m for m in graph if m == "addon" or m.startswith("addon.")}
    assert addon == set(ADDON_LEVELS), "place a new add-on module in ADDON_LEVELS (and docs/architecture.md)"


def test_addon_imports_run_panels_operators_facade_internals():
    assert addon_violations(import_graph()) == []


def test_internals_never_import_the_ui_or_the_facade():
    """The rule the table encodes, said once more on its own: below the facade nothing imports
    the operators, the panels or addon.api."""
    graph = import_graph()
    upper = {m for m, lv in ADDON_LEVELS.items() if lv in ("registration", "panels", "operators", "facade")}
    lower = {m for m, lv in ADDON_LEVELS.items() if lv in ("state", "internals", "shared")}
    assert [f"{m} -> {d}" for m in sorted(lower) for d in sorted(graph[m]) if d in upper] == []


def test_the_checker_sees_an_upward_import():
    graph = {"addon.properties": {"addon.operators_scatter", "addon.layers"}, "addon.scatter": {"addon.api"},
             "addon.panels": {"addon.scatter"}, "addon.operators_scatter": {"addon.api", "addon.layers.quiet"}}
    assert addon_violations(graph) == ["addon.panels -> addon.scatter (panels -> internals)",
                                       "addon.properties -> addon.operators_scatter (state -> operators)",
                                       "addon.scatter -> addon.api (internals -> facade)"]


def test_the_checker_sees_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_python_file_carries_the_licence():
    """The manifest and LICENSE say GPL-3.0-or-later; every source file says so too (SPDX)."""
    import subprocess

    files = subprocess.run(["git", "ls-files", "*.py"], cwd=ROOT, capture_output=True, text=True).stdout.split()
    assert len(files) > 100
    missing = [f for f in files
               if "# SPDX-License-Identifier: GPL-3.0-or-later" not in (ROOT / f).read_text().split("\n", 2)[:2]]
    assert missing == []
    assert "GNU GENERAL PUBLIC LICENSE" in (ROOT / "LICENSE").read_text()[:200]
