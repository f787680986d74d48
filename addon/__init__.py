"""Phong Study: flat, Gouraud and per-pixel Phong shading with the lecture's lighting formula,
rendered by Blender and verified against the standalone evaluator (``blender_phong``).

A Blender extension (see ``blender_manifest.toml``); every import inside it is relative, because
Blender installs it as ``bl_ext.<repository>.phong_study``. Each module registers its own classes;
this file only calls them in order and unregisters in reverse.
"""

import atexit

import bpy

from . import last_result, livesync, operators, probe, probe_render, properties, ui

# Properties first: operators, panels and the live-light handlers refer to them; the probes'
# panel is a child of ui's.
_modules = (properties, operators, ui, probe, probe_render, last_result, livesync)


def _unregister_at_exit():
    # Measured: the bpy 4.5 wheel hangs at interpreter exit while a Python operator class is
    # still registered. Blender itself unregisters add-ons on quit; bpy-as-a-module does not.
    if hasattr(bpy.types.Scene, "phong_study"):
        unregister()


def register():
    for module in _modules:
        module.register()
    if not bpy.app.binary_path:  # bpy as a Python module (the PyPI wheel)
        atexit.register(_unregister_at_exit)


def unregister():
    atexit.unregister(_unregister_at_exit)
    for module in reversed(_modules):
        module.unregister()
