"""The package's import graph: a DAG in the documented order, Warp and pxr loaded only when needed.

Imports are read from the source (ast), every ``import`` statement of a module counting,
function-level (deferred) ones included: a deferred import is still a dependency.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "warp_light"

#: The engine's layers, each importing only layers to its left (docs/architecture.md).
LAYERS = ("model", "precision", "approx", "features", "plan", "kernels", "engine")



def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def imports_of(name: str) -> tuple[set[str], set[str]]:
    """(modules of warp_light, top-level names of other packages) that module ``name`` imports."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    internal: set[str] = set()
    external: set[str] = set()

    def add(target: str) -> None:
        if target == "warp_light" or target.startswith("warp_light."):
            # the longest prefix that is a module (``from . import x`` may name a module or an attribute)
            while target not in MODULES:
                target = target.rpartition(".")[0]
            internal.add(target)
        else:
            external.add(target.partition(".")[0])

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module
            for alias in node.names:
                add(f"{base}.{alias.name}")
    # a package's __init__ runs before any of its modules: an edge to it says nothing
    internal -= {target for target in internal if MODULES[target].name == "__init__.py"}
    internal.discard(name)
    return internal, external


GRAPH = {name: imports_of(name) for name in MODULES}


def layer(name: str) -> str | None:
    """The layer of a module: ``warp_light.kernels.lanes`` is in layer ``kernels``."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def closure(name: str) -> set[str]:
    seen: set[str] = set()
    stack = [name]
    while stack:
        for target in GRAPH[stack.pop()][0]:
            if target not in seen:
                seen.add(target)
                stack.append(target)
    return seen


def test_every_layer_exists():
    assert {layer(name) for name in MODULES} >= set(LAYERS)


def test_layers_import_only_layers_to_their_left():
    for name, (internal, _) in GRAPH.items():
        own = layer(name)
        if own is None:
            continue
        allowed = set(LAYERS[: LAYERS.index(own) + 1])
        wrong = sorted(target for target in internal if layer(target) is not None and layer(target) not in allowed)
        assert not wrong, f"{name} (layer {own}) imports {wrong}: layers are {' <- '.join(LAYERS)}"


#: The kernels package's modules, each importing only those to its left; layout and
#: packing are the host side (no Warp).
KERNEL_MODULES = ("layout", "packing", "lanes", "inputs", "powers", "light_term", "kernel", "launch", "extent")


def test_kernel_modules_import_only_modules_to_their_left():
    for position, module in enumerate(KERNEL_MODULES):
        internal, external = GRAPH[f"warp_light.kernels.{module}"]
        siblings = {target.rpartition(".")[2] for target in internal if target.startswith("warp_light.kernels.")}
        assert siblings <= set(KERNEL_MODULES[:position]), f"kernels.{module} imports {sorted(siblings)}"
        if module in ("layout", "packing"):
            assert "warp" not in external, f"kernels.{module} is host code: no Warp"
    assert {name.rpartition(".")[2] for name in MODULES if name.startswith("warp_light.kernels.")} == set(KERNEL_MODULES)


#: Modules still over the limit, to be split by the work on their layer (this test fails
#: once one of them is under it, so that the list only shrinks). None left.
OVER_600_LINES: set[str] = set()


def test_no_module_of_the_package_exceeds_600_lines():
    lengths = {name: len(path.read_text().splitlines()) for name, path in MODULES.items()}
    over = {name for name, length in lengths.items() if length > 600}
    assert over == OVER_600_LINES, {name: lengths[name] for name in over ^ OVER_600_LINES}


def test_precision_is_a_leaf():
    internal, external = GRAPH["warp_light.precision"]
    assert internal == set() and "warp" not in external


def test_the_import_graph_has_no_cycle():
    state: dict[str, str] = {}

    def visit(name: str, path: list[str]) -> None:
        state[name] = "open"
        for target in sorted(GRAPH[name][0]):
            if state.get(target) == "open":
                cycle = path[path.index(target):] + [target] if target in path else [name, target]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target, path + [target])
        state[name] = "done"

    for name in MODULES:
        if name not in state:
            visit(name, [name])


def test_usd_layer_never_reaches_warp():
    usd = [name for name in MODULES if name.startswith("warp_light.usd")]
    assert usd
    for name in usd:
        reached = {name} | closure(name)
        with_warp = sorted(module for module in reached if "warp" in GRAPH[module][1])
        assert not with_warp, f"{name} reaches Warp through {with_warp}"
        assert not any(layer(module) in ("kernels", "engine") for module in reached), name


def test_no_module_imports_opengl():
    # the Mesa oracle (PyOpenGL) is a test oracle: it lives in tools/support, not in the wheel
    for name, (_, external) in GRAPH.items():
        assert "OpenGL" not in external, f"{name} imports OpenGL"


def run_python(code: str) -> str:
    root = str(PACKAGE.parent)  # this checkout's package, whatever is installed
    environment = dict(os.environ, PYTHONPATH=root)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=root, env=environment)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_importing_the_package_loads_neither_warp_nor_pxr():
    loaded = run_python(
        "import sys, warp_light as wl\n"
        "import warp_light.model, warp_light.precision, warp_light.approx, warp_light.features, warp_light.plan, "
        "warp_light.culling, warp_light.reference\n"
        "wl.Light(); wl.FeatureKey; wl.feature_key([wl.Light()]); wl.shade_reference([[0, 0, 0]], [[0, 0, 1]], [wl.Light()])\n"
        "print(sorted(name for name in ('warp', 'pxr') if name in sys.modules))"
    )
    assert loaded == "[]"


def test_the_engine_is_loaded_on_first_use():
    loaded = run_python(
        "import sys, warp_light as wl\n"
        "shade = wl.shade\n"
        "print('warp' in sys.modules, shade.__module__)"
    )
    assert loaded == "True warp_light.engine"
