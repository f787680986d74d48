"""Runs in a bpy process: apply the study to the demo scene, save it, reopen it with Python
auto-execution disabled, move and recolour the lights, and render a study into OUT/<variant>.

    live_links_probe.py OUT BACKEND:MODE [BACKEND:MODE ...]

Prints one JSON line: every driver's type and validity after reopening, per variant.
"""

import json
import os
import sys

import bpy
import phong_study
from phong_study import headless, render, study

out = sys.argv[1]
phong_study.register()
report = {}
for variant in sys.argv[2:]:
    backend, mode = variant.split(":")
    scene = headless.build_demo_sphere()
    scene.render.resolution_x, scene.render.resolution_y = 240, 180
    meshes = [ob for ob in scene.objects if ob.type == "MESH"]
    study.apply_study(meshes, scene)
    for ob in meshes:
        for slot in ob.material_slots:
            slot.material.phong_study.backend = backend
            slot.material.phong_study.shading_mode = mode
    path = os.path.join(out, f"{variant.replace(':', '-')}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.context.preferences.filepaths.use_scripts_auto_execute = False
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)
    scene = bpy.context.scene
    drivers = []
    for idb in list(bpy.data.materials) + list(bpy.data.objects) + list(bpy.data.node_groups):
        tree = getattr(idb, "node_tree", None)
        for owner in (idb, tree):
            anim = getattr(owner, "animation_data", None) if owner is not None else None
            for fc in (anim.drivers if anim else ()):
                drivers.append({"type": fc.driver.type, "valid": bool(fc.driver.is_valid),
                                "expression": fc.driver.expression,
                                "simple": bool(fc.driver.is_simple_expression)})
    # the study must follow the lights with no manual step: move and recolour them
    bpy.data.objects["Point"].location = (-2.5, -2.0, 2.5)
    bpy.data.objects["Point"].data.color = (0.9, 0.6, 1.0)
    bpy.data.objects["Point"].data.energy *= 1.7           # Blender's own Power drives c_l
    bpy.data.objects["Sun"].rotation_euler = (0.2, 0.9, -0.4)
    render.render_study(scene, os.path.join(out, variant.replace(":", "-")), "CYCLES")
    report[variant] = {"drivers": drivers,
                       "autoexec": bpy.context.preferences.filepaths.use_scripts_auto_execute}
print(json.dumps(report))
phong_study.unregister()
headless.finish(0)
