"""The extension's wheel holds the evaluator only (tools/build_extension.py builds it): every
file of ``blender_phong/`` and nothing else, no name of what sits above the core, and nothing
that refers to a module it lacks. Read from the built zip, as Blender unpacks it."""

from __future__ import annotations

import ast
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from test_core_names import CORE, offences

from tools import build_extension


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The core's wheel from the portable extension zip, unpacked into a folder."""
    tmp = tmp_path_factory.mktemp("extension")
    zip_path = build_extension.build_extension(tmp)
    with zipfile.ZipFile(zip_path) as zf:
        wheels = [n for n in zf.namelist() if n.endswith(".whl")]
        assert len(wheels) == 1, wheels
        (tmp / "core.whl").write_bytes(zf.read(wheels[0]))
    unpacked = tmp / "site"
    with zipfile.ZipFile(tmp / "core.whl") as zf:
        zf.extractall(unpacked)
    return unpacked


def test_the_wheel_holds_the_core_and_nothing_else(wheel):
    shipped = sorted(p.relative_to(wheel / "blender_phong").as_posix()
                     for p in (wheel / "blender_phong").rglob("*") if p.is_file())
    source = sorted(p.relative_to(CORE).as_posix() for p in build_extension._files(CORE))
    assert shipped == source
    tops = sorted(p.name for p in wheel.iterdir())
    assert tops == ["blender_phong", f"blender_phong-{build_extension.core_version()}.dist-info"]
    # the layer above the core stays in the repository
    assert not [s for s in shipped if "blender_runner" in s or "bench" in s]


def test_the_wheel_names_nothing_it_lacks(wheel):
    assert offences(wheel / "blender_phong") == []
    modules = {".".join(p.relative_to(wheel).with_suffix("").parts).removesuffix(".__init__")
               for p in (wheel / "blender_phong").rglob("*.py")}
    missing = []
    for path in (wheel / "blender_phong").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = "blender_phong" if node.level == 1 else None
                names = [f"{base}.{node.module}" if node.module else base]
                if node.module is None:
                    names = [f"{base}.{a.name}" for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module.startswith("blender_phong"):
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names if a.name.startswith("blender_phong")]
            else:
                continue
            # ``from . import x``: x a module of the package or a name of its __init__
            missing += [f"{path.name}: {n}" for n in names
                        if n not in modules and n.rpartition(".")[0] not in modules]
    assert len(modules) > 20 and missing == []


def test_every_module_of_the_wheel_imports_from_the_wheel(wheel):
    code = ("import importlib, json, pkgutil, sys\n"
            "sys.path.insert(0, sys.argv[1])\n"
            "import blender_phong\n"
            "files = {}\n"
            "for info in pkgutil.walk_packages(blender_phong.__path__, 'blender_phong.'):\n"
            "    files[info.name] = importlib.import_module(info.name).__file__\n"
            "print(json.dumps(files))\n")
    proc = subprocess.run([sys.executable, "-s", "-c", code, str(wheel)], capture_output=True,
                          text=True, timeout=120, cwd=wheel)
    assert proc.returncode == 0, proc.stderr
    import json

    files = json.loads(proc.stdout.splitlines()[-1])
    assert "blender_phong.cli" in files and "blender_phong.evaluate" in files
    assert all(Path(f).is_relative_to(wheel) for f in files.values()), files
