"""The one-way rule, checked at run time: blender_phong never imports Blender's modules, and no
module of it imports OpenImageIO at import time (bpy's bundled OpenImageIO and PyPI's are
ABI-incompatible, so the pure modules used inside Blender must not pull PyPI's in).

Each check runs in a fresh interpreter with a meta-path finder that makes bpy, mathutils and
bmesh unimportable and records every attempt, so even a guarded ``try: import bpy`` is caught.
The harness is itself tested on a planted impure package, so these tests can fail.
"""

from __future__ import annotations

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
    assert "blender_phong.blender_runner" in pure_core["new_modules"]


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


def test_harness_catches_an_impure_package(tmp_path):
    pkg = tmp_path / "impure"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "clean.py").write_text("import math\n")
    (pkg / "direct.py").write_text("import bpy\n")
    (pkg / "guarded.py").write_text(
        "try:\n    from mathutils import Vector\nexcept ImportError:\n    Vector = None\n")
    # A stand-in OpenImageIO on the search path, so this runs where PyPI's is not installed.
    (tmp_path / "OpenImageIO.py").write_text("")
    (pkg / "eager_io.py").write_text("import OpenImageIO\n")

    result = import_everything("impure", tmp_path)

    assert sorted(result["attempts"]) == ["bpy", "mathutils"]
    assert set(result["errors"]) == {"impure.direct"}
    assert culprits(result, "OpenImageIO") == {"impure.eager_io": ["OpenImageIO"]}
    assert "OpenImageIO" not in result["top_level_loaded"]
