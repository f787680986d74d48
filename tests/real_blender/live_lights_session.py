"""Runs inside the real Blender's GUI (``blender live.blend --python live_lights_session.py --
OUT``): with the study applied, a light is added, one deleted, one hidden, and the extension
disabled and enabled again, each from a timer tick, so that Blender's own event loop (not a
script's ``view_layer.update()``) evaluates the depsgraph in between and runs the add-on's
handler. Each tick records the study material's light set; the last renders a study into
OUT/final and writes OUT/result.json, then quits."""

import importlib
import json
import os
import sys
import traceback

import addon_utils
import bpy

ADDON = "bl_ext.user_default.phong_study"
OUT = sys.argv[sys.argv.index("--") + 1]
record = {"sets": [], "error": None, "updates": []}


def _spy(scene, depsgraph):
    names = []
    for u in depsgraph.updates:
        try:
            names.append(type(u.id).__name__ + ":" + u.id.name)
        except ReferenceError as exc:
            names.append(f"removed: {exc}")
    record["updates"].append(names)


bpy.app.handlers.depsgraph_update_post.append(_spy)


def light_set():
    mat = bpy.data.objects["Sphere"].material_slots[0].material
    return mat.phong_study.light_set


def add_sun():
    sun = bpy.data.objects.new("Sun2", bpy.data.lights.new("Sun2", "SUN"))
    sun.rotation_euler = (-0.9, 0.4, 0.0)
    bpy.context.scene.collection.objects.link(sun)


def delete_point():
    # as a person deletes it (X in the viewport): the operator, on the selection
    point = bpy.data.objects["Point"]
    window = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(window=window, selected_objects=[point],
                                   active_object=point, object=point):
        bpy.ops.object.delete(use_global=False)


def hide_sun2():
    bpy.data.objects["Sun2"].hide_render = True


def toggle_extension():
    addon_utils.disable(ADDON, default_set=True)
    bpy.data.objects["Sun"].data.energy = 2.5     # the study follows it with the extension off
    addon_utils.enable(ADDON, default_set=True)


STEPS = [("start", add_sun), ("added", delete_point), ("deleted", hide_sun2),
         ("hidden", toggle_extension), ("toggled", None)]
state = {"i": 0}


def finish():
    with open(os.path.join(OUT, "result.json"), "w") as f:
        json.dump(record, f)
    bpy.ops.wm.quit_blender()


def tick():
    try:
        name, action = STEPS[state["i"]]
        record["sets"].append([name, light_set()])
        if action is None:
            render = importlib.import_module(ADDON + ".render")
            render.render_study(bpy.context.scene, os.path.join(OUT, "final"), "CYCLES")
            finish()
            return None
        action()
        state["i"] += 1
        return 1.0   # the event loop runs (depsgraph, handlers, redraws) before the next tick
    except Exception:
        record["error"] = traceback.format_exc()
        finish()
        return None


bpy.app.timers.register(tick, first_interval=3.0)
