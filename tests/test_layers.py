"""The package's import rules (docs/architecture.md, Layers), read from the source with `ast`
(nothing is imported): every import counts, inside functions and under TYPE_CHECKING too.

Layers, bottom up; a module imports only its own layer and those below it:
foundation, scene, gpu, passes, framegraph, pipeline, session, commands."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "usdrender"

FOUNDATION = {"usdrender", "usdrender.errors", "usdrender.log", "usdrender.yaml_safe",
              "usdrender.signals", "usdrender.memory", "usdrender.resources", "usdrender.frames",
              "usdrender.usd_diagnostics"}
LAYERS = ["foundation", "scene", "gpu", "passes", "framegraph", "pipeline", "session", "commands"]
# third-party modules a layer must not import, whatever the layer rules allow
FORBIDDEN_LIBRARIES = {"scene": {"moderngl"}, "pipeline": {"moderngl", "pxr"},
                       "framegraph": {"pxr"}}


def layer_of(module: str) -> str:
    if module in FOUNDATION:
        return "foundation"
    parts = module.split(".")
    if len(parts) > 1 and parts[1] in ("scene", "gpu", "passes", "framegraph", "pipeline"):
        return parts[1]
    if module == "usdrender.session":
        return "session"
    return "commands"


def modules() -> dict[str, tuple[Path, bool]]:
    """Module name -> (file, is a package's __init__)."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        found[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return found


def _resolve(name: str, known: dict) -> str | None:
    """The package module ``name`` is, or lies in (an attribute of a module)."""
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def imports_of(module: str, path: Path, is_package: bool, known: dict) -> dict[str, set[str]]:
    """(package modules imported, with the package __init__ files that importing them runs),
    and third-party top-level names, from every import statement of the file."""
    inside, outside = set(), set()
    base = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base[: len(base) - node.level + 1]
                source = ".".join(anchor + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in known else source
                       for a in node.names]
        for target in targets:
            if target.split(".")[0] != "usdrender":
                outside.add(target.split(".")[0])
                continue
            resolved = _resolve(target, known)
            # importing a.b.c runs a/__init__ and a/b/__init__ first (not the importer's own)
            parts = resolved.split(".")
            for depth in range(1, len(parts) + 1):
                name = ".".join(parts[:depth])
                if name != module and not module.startswith(name + "."):
                    inside.add(name)
    return {"package": inside, "libraries": outside}


def import_graph() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    known = modules()
    graph, libraries = {}, {}
    for module, (path, is_package) in known.items():
        found = imports_of(module, path, is_package, known)
        graph[module], libraries[module] = found["package"], found["libraries"]
    return graph, libraries


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iteratively)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def layer_breaks(graph: dict[str, set[str]]) -> list[str]:
    breaks = []
    for module, targets in sorted(graph.items()):
        mine = LAYERS.index(layer_of(module))
        for target in sorted(targets):
            theirs = LAYERS.index(layer_of(target))
            if theirs > mine:
                breaks.append(f"{module} ({LAYERS[mine]}) imports {target} ({LAYERS[theirs]})")
            elif layer_of(module) == "framegraph" and layer_of(target) == "passes" \
                    and target not in ("usdrender.passes", "usdrender.passes.base"):
                breaks.append(f"{module} imports the concrete pass {target}: the frame graph "
                              f"knows passes only through usdrender.passes.base")
    return breaks


def test_the_reader_finds_cycles_and_breaks_it_is_shown():
    """The checks themselves, on a made-up graph: a cycle of three, and an upward import."""
    graph = {"usdrender.gpu.a": {"usdrender.gpu.b"}, "usdrender.gpu.b": {"usdrender.gpu.c"},
             "usdrender.gpu.c": {"usdrender.gpu.a"}, "usdrender.scene.x": {"usdrender.passes.base"},
             "usdrender.passes.base": set(), "usdrender.framegraph.g": {"usdrender.passes.ssao"},
             "usdrender.passes.ssao": set()}
    assert cycles(graph) == [["usdrender.gpu.a", "usdrender.gpu.b", "usdrender.gpu.c"]]
    assert layer_breaks(graph) == [
        "usdrender.framegraph.g imports the concrete pass usdrender.passes.ssao: the frame graph "
        "knows passes only through usdrender.passes.base",
        "usdrender.scene.x (scene) imports usdrender.passes.base (passes)"]


def test_imports_inside_functions_and_type_checking_count(tmp_path):
    source = ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
              "    from usdrender.session import RenderSession\n"
              "def f():\n    from ..framegraph import graph\n    import moderngl\n")
    path = tmp_path / "m.py"
    path.write_text(source)
    known = {"usdrender.gpu.m": None, "usdrender.session": None, "usdrender.framegraph": None,
             "usdrender.framegraph.graph": None, "usdrender.gpu": None, "usdrender": None}
    found = imports_of("usdrender.gpu.m", path, False, known)
    # the importer's own packages (usdrender, usdrender.gpu) are running already
    assert found["package"] == {"usdrender.session", "usdrender.framegraph",
                                "usdrender.framegraph.graph"}
    assert found["libraries"] == {"typing", "moderngl"}


@pytest.fixture(scope="module")
def graphs():
    return import_graph()


def test_no_import_cycle_anywhere_in_the_package(graphs):
    graph, _ = graphs
    assert len(graph) > 100  # the whole package was read
    assert cycles(graph) == []


def test_every_import_keeps_to_the_layers(graphs):
    graph, _ = graphs
    assert layer_breaks(graph) == []


def test_no_layer_imports_a_library_it_must_not(graphs):
    _, libraries = graphs
    found = [f"{module} imports {lib}" for module, libs in sorted(libraries.items())
             for lib in sorted(libs & FORBIDDEN_LIBRARIES.get(layer_of(module), set()))]
    assert found == []


def test_every_benchmark_lives_in_the_bench_package():
    known = modules()
    benchmarks = ("bench", "dome_cost", "many_lights")
    outside = [m for m in known if m.rpartition(".")[2].startswith(benchmarks)
               and not m.startswith("usdrender.bench.") and m != "usdrender.bench"]
    assert outside == [] and known["usdrender.bench"][1]  # a package
