"""Run Blender work in its own process: the bpy wheel (default) or a real Blender program.

Why a separate process: PyPI's OpenImageIO and bpy's bundled one are ABI-incompatible
("Unregistered type: OpenImageIO::v3_1::TypeDesc"), so the evaluator and Blender never share one.
This module never imports bpy; it only finds Blender and starts it.

Which Blender: ``blender=`` (the CLI's ``--blender PATH``), else ``$PHONG_STUDY_BLENDER``, else
the bpy wheel of ``$PHONG_STUDY_BPY_PYTHON`` or this interpreter. A real Blender runs as
``blender --background --factory-startup --python-expr ...`` (the user's add-ons and preferences
stay out of it) with this checkout's add-on loaded as ``phong_study``, so the CLI and the add-on
it drives are always the same version.

Blender's own log (Cycles' ``Fra:1 Mem:...`` lines, EGL warnings, "Saved: ...") is written to
``log=`` when one is given: the child keeps its own Python prints on the terminal and sends
everything written to file descriptors 1 and 2 by C code to the log.

How the child ended is not read from its exit status alone (``/bin/true`` as ``--blender``
exits 0, a crash or a Python error in Blender 1, which is a FAIL verdict's code): every bpy
entry ends with ``phong_study.headless.finish(code)``, which writes ``exit CODE`` into the file
named by ``$PHONG_STUDY_RESULT`` (a headless render writes ``committed`` there too, once its
study is in the output folder). :func:`finished` accepts an exit status only with that line.
The child runs in a process group of its own, ended with the command (``children.run``).
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import blender_phong
from blender_phong import children
from blender_phong.children import RESULT_ENV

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

#: With a log: Python's own prints stay on the terminal (duplicates of fd 1 and 2), while what C
#: code writes to fd 1 and 2 goes to the log file.
QUIET = r"""
import io as _io
_log_fd = os.open({log!r}, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
sys.stdout.flush()
sys.stderr.flush()
_out, _err = os.dup(1), os.dup(2)
os.dup2(_log_fd, 1)
os.dup2(_log_fd, 2)
os.close(_log_fd)
sys.stdout = _io.TextIOWrapper(_io.FileIO(_out, "w"), encoding="utf-8", line_buffering=True)
sys.stderr = _io.TextIOWrapper(_io.FileIO(_err, "w"), encoding="utf-8", line_buffering=True)
"""

#: In a real Blender: this CLI's own ``blender_phong`` and add-on (as the package
#: ``phong_study``), loaded from their folders, never by putting a whole site-packages of another
#: Python on sys.path (the extension, if the user installed one, stays off under
#: --factory-startup).
ADDON = r"""
def _load_package(name, init):
    _pspec = importlib.util.spec_from_file_location(
        name, init, submodule_search_locations=[os.path.dirname(init)])
    _package = importlib.util.module_from_spec(_pspec)
    sys.modules[name] = _package
    _pspec.loader.exec_module(_package)
for _name, _init in (("blender_phong", {core_init!r}), ("phong_study", {addon_init!r})):
    if _name not in sys.modules:
        _load_package(_name, _init)
"""


#: The add-on in a checkout, beside this package (the command line always drives the add-on of
#: its own checkout or installation, so both are the same version).
CHECKOUT_ADDON = Path(__file__).resolve().parent.parent / "addon" / "__init__.py"


class BlenderNotFound(RuntimeError):
    """No bpy in the interpreter that would run the Blender work, or no such Blender program."""


class BlenderFailed(RuntimeError):
    """The Blender child (or the program run as Blender) ended without finishing its work."""


def bpy_python() -> str:
    """The interpreter to run bpy in: $PHONG_STUDY_BPY_PYTHON, else this one if it has bpy."""
    override = os.environ.get("PHONG_STUDY_BPY_PYTHON")
    if override:
        return override
    if importlib.util.find_spec("bpy") is None:
        raise BlenderNotFound(
            "no Blender (bpy) in this Python: install it with `pip install -e .[blender]` "
            "(bpy 4.5 on Python 3.11, bpy 5.x on Python 3.13), set PHONG_STUDY_BPY_PYTHON, or "
            "point at a Blender program with --blender PATH (or $PHONG_STUDY_BLENDER)"
        )
    return sys.executable


def blender_program(blender: str | None = None) -> str | None:
    """The real Blender program to use (``blender``, else $PHONG_STUDY_BLENDER), or None for the
    bpy wheel. Raises BlenderNotFound when the named program does not exist."""
    program = blender or os.environ.get("PHONG_STUDY_BLENDER") or None
    if program is None:
        return None
    import shutil

    found = shutil.which(program)
    if found is None:
        raise BlenderNotFound(f"{program}: no such Blender program (check --blender or "
                              "$PHONG_STUDY_BLENDER)")
    return found


def addon_init() -> Path:
    """The add-on's ``__init__.py``: the installed ``phong_study`` package (pip), else this
    checkout's ``addon/`` beside this package."""
    spec = importlib.util.find_spec("phong_study")
    if spec is not None and spec.origin:
        return Path(spec.origin)
    if CHECKOUT_ADDON.is_file():
        return CHECKOUT_ADDON
    raise BlenderNotFound("the add-on (phong_study) is not installed: `pip install -e .` from "
                          "the repository installs it")


def run_module(module: str, args: list[str], *, timeout: float | None = None,
               capture: bool = False, blender: str | None = None,
               log: str | os.PathLike | None = None) -> subprocess.CompletedProcess:
    """Run ``python -m module args`` in Blender, with Blender's site-packages fixed up."""
    code = f"\nimport runpy\nsys.argv = [{module!r}] + {list(args)!r}\n" \
        f"runpy.run_module({module!r}, run_name='__main__', alter_sys=True)\n"
    return _run(code, timeout=timeout, capture=capture, blender=blender, log=log)


def run_script(path: str | os.PathLike, args: list[str], *, timeout: float | None = None,
               capture: bool = False, blender: str | None = None,
               log: str | os.PathLike | None = None) -> subprocess.CompletedProcess:
    """Run a Python file as ``__main__`` in Blender (``blender --python`` style)."""
    path = str(Path(path).resolve())
    code = f"\nimport runpy\nsys.argv = [{path!r}] + {list(args)!r}\n" \
        f"runpy.run_path({path!r}, run_name='__main__')\n"
    return _run(code, timeout=timeout, capture=capture, blender=blender, log=log)


def finished(proc: subprocess.CompletedProcess, log=None) -> int:
    """The exit status of a child that ended through ``finish(code)`` with that status; else
    :class:`BlenderFailed` naming the program, how it ended and, if it wrote one, its log."""
    if f"exit {proc.returncode}" in proc.reported:
        return proc.returncode
    program = proc.args[0]
    if proc.returncode < 0:
        how = f"was killed by {children.signal_name(-proc.returncode)}"
    else:
        how = f"ended with exit status {proc.returncode}"
    where = ""
    if log is not None and Path(log).is_file() and Path(log).stat().st_size:
        where = f"; its log: {log}"
    raise BlenderFailed(f"{program} {how} before it finished the study's work{where} (is it "
                        f"a Blender program? check --blender and $PHONG_STUDY_BLENDER, or "
                        f"$PHONG_STUDY_BPY_PYTHON)")


def _reported(path) -> tuple[str, ...]:
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return tuple(line.strip() for line in f.read(4096).splitlines())
    except OSError:
        return ()


def _run(code: str, *, timeout, capture, blender, log) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    # The child must not pick up PyPI's OpenImageIO through a .pth or PYTHONPATH trick first.
    env.setdefault("PYTHONNOUSERSITE", "1")
    prelude = BOOTSTRAP
    if log is not None:
        prelude += QUIET.format(log=str(Path(log).resolve()))
    program = blender_program(blender)
    if program is None:
        argv = [bpy_python(), "-c", prelude + code]
    else:
        init = addon_init()
        prelude += ADDON.format(core_init=str(Path(blender_phong.__file__).resolve()),
                                addon_init=str(init))
        argv = [program, "--background", "--factory-startup", "--python-exit-code", "1",
                "--python-expr", prelude + code]
    handle, result = tempfile.mkstemp(prefix="phong-study-result-")
    os.close(handle)
    env[RESULT_ENV] = result
    try:
        proc = children.run(argv, env=env, timeout=timeout, capture=capture)
        proc.reported = _reported(result)
        return proc
    except children.Stopped as exc:
        exc.reported = _reported(result)
        raise
    finally:
        os.unlink(result)
