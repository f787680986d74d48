"""What the running Blender offers the study: OSL, an OpenImageIO to read renders with, and a
Python for the evaluator (and the compiled kernels' cache). One place, so the panels, the
operators and Verify agree.

Blenders come three ways, and each is handled by what it actually offers, not by its name:
- blender.org builds bundle Python, numpy and OpenImageIO inside Blender's folder, with OSL;
- Linux distributions' builds (Debian's 5.2, ...) use the system's Python and libraries, so
  numpy and OpenImageIO come from distribution packages, and OSL may be left out;
- bpy as a Python module (the PyPI wheel) bundles its own OpenImageIO in its folder but does
  not put it on ``sys.path``; PyPI's OpenImageIO may be there instead, and it must never load
  into the same process as bpy (its TypeDesc clashes with the bundled copy's). That clash is the
  only case refused here.
"""

import importlib.util
import os
import sys

import bpy

#: The modules the evaluator needs, besides ``blender_phong`` itself.
EVALUATOR_MODULES = ("numpy", "OpenImageIO")


def is_bpy_module():
    """True in bpy-as-a-Python-module (the PyPI wheel), False in a Blender program."""
    return not bpy.app.binary_path


def osl_unavailable_reason():
    """Why the OSL backend cannot render in this Blender, or None when it can."""
    if not bpy.app.build_options.cycles_osl:
        return "this Blender is built without OSL (common in Linux distributions' builds)"
    return None


def install_hint(missing, python=None):
    """One sentence saying how to give ``python`` (default: Blender's own) the modules in
    ``missing`` (names as imported: 'numpy', 'OpenImageIO')."""
    python = python or sys.executable
    names = " and ".join(missing)
    version = f"{sys.version_info[0]}.{sys.version_info[1]}"
    if is_bpy_module() or python != sys.executable:
        return (f"the Python {python} has no {names}: `{python} -m pip install numpy "
                "OpenImageIO`, or set PHONG_STUDY_EVAL_PYTHON to a Python that has them")
    if _bundled_python(python):
        return (f"Blender's bundled Python ({python}) has no {names}: blender.org builds ship "
                "them, so reinstall Blender from blender.org, or set PHONG_STUDY_EVAL_PYTHON to "
                f"a Python {version} with `pip install numpy OpenImageIO`")
    if sys.platform.startswith("linux"):
        packages = " ".join({"numpy": "python3-numpy", "OpenImageIO": "python3-openimageio"}
                            .get(m, m) for m in missing)
        return (f"this Blender runs the system's Python ({python}), which has no {names}: "
                f"install your distribution's {packages} (Debian/Ubuntu: "
                f"sudo apt install {packages})")
    return (f"the Python {python} has no {names}: install them for it (`{python} -m pip "
            "install numpy OpenImageIO`), or set PHONG_STUDY_EVAL_PYTHON to a Python that has "
            "them")


def _bundled_python(python):
    """Whether ``python`` lives inside Blender's own folder (a blender.org build)."""
    local = os.path.realpath(bpy.utils.resource_path("LOCAL"))
    return os.path.realpath(python).startswith(local + os.sep)


def openimageio_problem():
    """None when ``import OpenImageIO`` is safe and works in this process, else one line saying
    what is wrong and what to do."""
    spec = importlib.util.find_spec("OpenImageIO")
    if spec is None:
        return "Cannot read EXR renders: " + install_hint(["OpenImageIO"])
    if is_bpy_module():
        # PyPI's OpenImageIO and bpy's bundled one clash in one process: accept only the
        # copy inside bpy's folder (phong_cli.blender_runner puts it first on sys.path).
        local = os.path.realpath(bpy.utils.resource_path("LOCAL"))
        origin = os.path.realpath(spec.origin) if spec.origin else ""
        if not origin.startswith(local + os.sep):
            return ("bpy's bundled OpenImageIO is not the one on sys.path (found "
                    f"{origin or 'none'}): start bpy work through phong_cli.blender_runner, "
                    "which puts it first")
    return None


def imageio():
    """``blender_phong.imageio``, after checking that its OpenImageIO is safe to load here.
    Raises RuntimeError with :func:`openimageio_problem`'s message otherwise."""
    problem = openimageio_problem()
    if problem is not None:
        raise RuntimeError(problem)
    from blender_phong import imageio as module
    return module


def evaluator_env():
    """Variables Verify's evaluator child needs besides this process's environment.

    ``NUMPY_MADVISE_HUGEPAGE=0`` (``blender_phong.page_advice`` says why): the child is a
    fresh process per click, one evaluation each. An existing value is kept.

    The platform zips carry numba's and llvmlite's wheels (tools/build_extension.py), which
    Blender unpacks beside ``blender_phong``, so the child finds them on the path it already
    gets. numba caches its compiled kernels; ``NUMBA_CACHE_DIR`` puts that cache in this
    extension's own user folder (``bpy.utils.extension_path_user``) rather than beside the
    installed wheels, so compiling (about 5 s) happens once per machine and version, and the
    cache lives where Blender keeps an extension's data. An existing ``$NUMBA_CACHE_DIR`` is
    kept; bpy-as-a-module (no extension) gets no cache folder."""
    from blender_phong import page_advice

    env = page_advice.child_env()
    package = __package__ or ""
    if not package.startswith("bl_ext.") or os.environ.get("NUMBA_CACHE_DIR"):
        return env
    try:
        folder = bpy.utils.extension_path_user(package, path="numba-cache", create=True)
    except (ValueError, OSError):
        return env
    env["NUMBA_CACHE_DIR"] = folder
    return env
