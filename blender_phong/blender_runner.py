"""Run Blender work (the bpy wheel) in its own Python process.

Why a separate process: PyPI's OpenImageIO and bpy's bundled one are ABI-incompatible
("Unregistered type: OpenImageIO::v3_1::TypeDesc"), so the evaluator and Blender never share one.
This module never imports bpy; it only finds it and starts a child interpreter.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

#: Prepended to every child: bpy-as-a-module does not put its bundled site-packages (oslquery,
#: Blender's OpenImageIO) on sys.path, and OSL script nodes need them *before* ``import bpy``.
BOOTSTRAP = r"""
import glob, importlib.util, os, sys
_spec = importlib.util.find_spec("bpy")
if _spec is not None and _spec.submodule_search_locations:
    _root = list(_spec.submodule_search_locations)[0]
    _pattern = os.path.join(_root, "*", "python", "lib", "python3*", "site-packages")
    for _sp in sorted(glob.glob(_pattern)):
        if _sp not in sys.path:
            sys.path.insert(0, _sp)
"""


class BlenderNotFound(RuntimeError):
    """No bpy in the interpreter that would run the Blender work."""


def bpy_python() -> str:
    """The interpreter to run bpy in: $PHONG_STUDY_BPY_PYTHON, else this one if it has bpy."""
    override = os.environ.get("PHONG_STUDY_BPY_PYTHON")
    if override:
        return override
    if importlib.util.find_spec("bpy") is None:
        raise BlenderNotFound(
            "no Blender (bpy) in this Python: install it with `pip install -e .[blender]` "
            "(bpy 4.5 on Python 3.11, bpy 5.x on Python 3.13) or set PHONG_STUDY_BPY_PYTHON"
        )
    return sys.executable


def run_module(module: str, args: list[str], *, timeout: float | None = None,
               capture: bool = False) -> subprocess.CompletedProcess:
    """Run ``python -m module args`` in a bpy interpreter, with Blender's site-packages fixed up."""
    code = BOOTSTRAP + f"\nimport runpy\nsys.argv = [{module!r}] + {list(args)!r}\n" \
        f"runpy.run_module({module!r}, run_name='__main__', alter_sys=True)\n"
    return _run(code, timeout=timeout, capture=capture)


def run_script(path: str | os.PathLike, args: list[str], *, timeout: float | None = None,
               capture: bool = False) -> subprocess.CompletedProcess:
    """Run a Python file as ``__main__`` in a bpy interpreter (``blender --python`` style)."""
    path = str(Path(path).resolve())
    code = BOOTSTRAP + f"\nimport runpy\nsys.argv = [{path!r}] + {list(args)!r}\n" \
        f"runpy.run_path({path!r}, run_name='__main__')\n"
    return _run(code, timeout=timeout, capture=capture)


def _run(code: str, *, timeout, capture) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    # The child must not pick up PyPI's OpenImageIO through a .pth or PYTHONPATH trick first.
    env.setdefault("PYTHONNOUSERSITE", "1")
    return subprocess.run(
        [bpy_python(), "-c", code],
        env=env,
        timeout=timeout,
        capture_output=capture,
        text=True,
    )
