"""The one-way rule, checked at run time: blender_phong never imports Blender's modules, and no
module of it imports OpenImageIO at import time (bpy's bundled OpenImageIO and PyPI's are
ABI-incompatible, so the pure modules used inside Blender must not pull PyPI's in). The bench
(phong_bench) sits on top of the core: the core never imports it, and only its Blender worker
imports bpy. And no module of the project imports itself back through others (no import cycle,
function-level imports included).

Each check runs in a fresh interpreter with a meta-path finder that makes bpy, mathutils and
bmesh unimportable and records every attempt, so even a guarded ``try: import bpy`` is caught.
The harness is itself tested on a planted impure package, so these tests can fail.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

BLENDER_MODULES = ("bpy", "mathutils", "bmesh", "_bpy")

HARNESS = r"""
import importlib, importlib.abc, json, pkgutil, sys

BLOCKED = set(sys.argv[3].split(","))
attempts = []

class BlockBlender(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            attempts.append(name)
            raise ImportError(f"{name} is blocked: the pure core must not import it")
        return None

sys.meta_path.insert(0, BlockBlender())
sys.path.insert(0, sys.argv[2])
pkg_name = sys.argv[1]
errors = {}
new_modules = {}

before = set(sys.modules)
pkg = importlib.import_module(pkg_name)
new_modules[pkg_name] = sorted(set(sys.modules) - before)
top_level_loaded = sorted(sys.modules)

def on_error(name):
    errors[name] = repr(sys.exc_info()[1])

for info in pkgutil.walk_packages(pkg.__path__, pkg_name + ".", onerror=on_error):
    before = set(sys.modules)
    try:
        importlib.import_module(info.name)
    except BaseException as exc:
        errors[info.name] = f"{type(exc).__name__}: {exc}"
    # Who pulled a module in first: the submodule during whose import it appeared.
    new_modules[info.name] = sorted(set(sys.modules) - before)

print(json.dumps({"attempts": attempts, "errors": errors, "new_modules": new_modules,
                  "top_level_loaded": top_level_loaded, "all_loaded": sorted(sys.modules)}))
"""


def import_everything(package: str, search_path: Path) -> dict:
    """Import ``package`` and all its submodules in a fresh interpreter with Blender blocked.

    Returns the harness's JSON: ``attempts`` (blocked imports tried), ``errors`` (submodule ->
    exception), ``new_modules`` (module -> modules first loaded while importing it),
    ``top_level_loaded`` / ``all_loaded`` (sys.modules after the package / after everything).
    """
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        # -s: no user site-packages, so only the venv and `search_path` can supply modules.
        [sys.executable, "-s", "-c", HARNESS, package, str(search_path),
         ",".join(BLENDER_MODULES)],
        cwd=search_path, env=env, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, f"harness crashed:\n{proc.stdout}\n{proc.stderr}"
    return json.loads(proc.stdout.splitlines()[-1])


def culprits(result: dict, top: str) -> dict[str, list[str]]:
    """Module -> the modules named ``top`` (or ``top.*``) that first appeared while importing it."""
    found = {}
    for module, new in result["new_modules"].items():
        hits = [m for m in new if m == top or m.startswith(top + ".")]
        if hits:
            found[module] = hits
    return found


@pytest.fixture(scope="module")
def pure_core() -> dict:
    return import_everything("blender_phong", ROOT)


def test_walks_the_real_package(pure_core):
    # A walk that found nothing would make every check below vacuous.
    assert "blender_phong.tolerances" in pure_core["new_modules"]
    assert "blender_phong.children" in pure_core["new_modules"]


def test_every_submodule_imports_without_blender(pure_core):
    assert pure_core["errors"] == {}


def test_no_module_tries_to_import_blender(pure_core):
    assert pure_core["attempts"] == []
    loaded = [m for m in pure_core["all_loaded"] if m.split(".")[0] in BLENDER_MODULES]
    assert loaded == []


def test_importing_the_package_does_not_load_openimageio(pure_core):
    assert "OpenImageIO" not in pure_core["top_level_loaded"]


def test_no_submodule_loads_openimageio_at_import_time(pure_core):
    # imageio imports OpenImageIO inside its functions; an eager import anywhere would break
    # the pure modules when they are used inside Blender.
    assert culprits(pure_core, "OpenImageIO") == {}


def plant(folder, name, files):
    """A package ``name`` in ``folder`` with an empty __init__.py and {file name: source}."""
    pkg = folder / name
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for file, source in files.items():
        (pkg / file).write_text(source)
    return pkg


def test_harness_catches_an_impure_package(tmp_path):
    pkg = plant(tmp_path, "impure", {
        "clean.py": "import math\n",
        "direct.py": "import bpy\n",
        "guarded.py": "try:\n    from mathutils import Vector\nexcept ImportError:\n"
                      "    Vector = None\n"})
    # A stand-in OpenImageIO on the search path, so this runs where PyPI's is not installed.
    (tmp_path / "OpenImageIO.py").write_text("")
    (pkg / "eager_io.py").write_text("import OpenImageIO\n")

    result = import_everything("impure", tmp_path)

    assert sorted(result["attempts"]) == ["bpy", "mathutils"]
    assert set(result["errors"]) == {"impure.direct"}
    assert culprits(result, "OpenImageIO") == {"impure.eager_io": ["OpenImageIO"]}
    assert "OpenImageIO" not in result["top_level_loaded"]


def test_the_core_never_imports_the_bench_the_addon_or_the_command_line(pure_core):
    loaded = {m.split(".")[0] for m in pure_core["all_loaded"]}
    assert "blender_phong" in loaded
    assert not loaded & {"phong_bench", "phong_study", "phong_cli"}


def test_the_command_line_imports_neither_blender_nor_the_addon():
    # it starts the add-on (and bpy) in child processes only: in this process the evaluator's
    # OpenImageIO and bpy's would clash
    upper = import_everything("phong_cli", ROOT)
    assert "phong_cli.blender_runner" in upper["new_modules"]  # the walk found the package
    assert upper["errors"] == {} and upper["attempts"] == []
    assert not {m.split(".")[0] for m in upper["all_loaded"]} & {"phong_study", "phong_bench"}


def test_only_the_bench_worker_imports_blender():
    bench = import_everything("phong_bench", ROOT)
    assert "phong_bench.runner" in bench["new_modules"]  # the walk found the package
    assert set(bench["errors"]) == {"phong_bench.blender_worker"}
    assert "bpy is blocked" in bench["errors"]["phong_bench.blender_worker"]
    assert bench["attempts"] == ["bpy"]
    assert culprits(bench, "OpenImageIO") == {}


# --- import cycles --------------------------------------------------------------------------

#: Package name → its folder (the add-on folder is installed as ``phong_study``).
PACKAGES = {"blender_phong": ROOT / "blender_phong", "phong_bench": ROOT / "phong_bench",
            "phong_cli": ROOT / "phong_cli", "phong_study": ROOT / "addon"}


def _modules(packages):
    """{dotted module name: path} of every .py file of ``packages``."""
    found = {}
    for name, folder in packages.items():
        for path in sorted(folder.rglob("*.py")):
            parts = [name, *path.relative_to(folder).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def import_graph(packages):
    """{module: set of project modules it imports}, from the source (imports inside functions
    count: a lazy import is still a dependency). ``from pkg import name`` depends on
    ``pkg.name`` when that is a module, else on ``pkg`` itself."""
    modules = _modules(packages)
    graph = {}
    for module, path in modules.items():
        is_pkg = path.name == "__init__.py"
        package = module if is_pkg else module.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - node.level + 1]
                    base = ".".join(base + ([node.module] if node.module else []))
                else:
                    base = node.module
                for a in node.names:
                    deps.add(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base)
        graph[module] = {d for d in deps if d in modules and d != module}
    return graph


def cycles(graph):
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    graph = import_graph(PACKAGES)
    assert "blender_phong.arguments" in graph["phong_bench.cli"]  # the graph has edges
    assert cycles(graph) == []
    # one way: the core depends on nothing above it, and the add-on (which ships with the
    # core's wheel alone) depends on nothing but the core
    core = {m: deps for m, deps in graph.items() if m.split(".")[0] == "blender_phong"}
    assert {d for deps in core.values() for d in deps if d.split(".")[0] != "blender_phong"} \
        == set()
    addon = {m: deps for m, deps in graph.items() if m.split(".")[0] == "phong_study"}
    assert {d.split(".")[0] for deps in addon.values() for d in deps} \
        <= {"phong_study", "blender_phong"}


def test_the_cycle_check_finds_a_cycle(tmp_path):
    pkg = plant(tmp_path, "loop", {"a.py": "from . import b\n",
                                   "b.py": "def f():\n    from .c import g\n",
                                   "c.py": "from loop.a import x\n",
                                   "d.py": "from . import a\n"})
    assert cycles(import_graph({"loop": pkg})) == [["loop.a", "loop.b", "loop.c"]]
