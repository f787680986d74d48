"""Run inside a real Blender on a saved user scene::

    blender --background user_scene.blend --python-expr "exec(open(THIS).read())" -- OUT_DIR

Calls every operator as a script would (Apply, Set Mode, Render Study, Render Comparison,
Verify on Cycles and EEVEE, Restore), the refusals too, and prints one ``PHONG_RESULT`` JSON
line with what each did, what it wrote, what the panel's last result says, and a fingerprint of
the user's data before Apply and after Restore.
"""

import json
import os
import sys

import bpy

OUT = sys.argv[sys.argv.index("--") + 1]
scene = bpy.context.scene
result = {"calls": {}}


def call(name, **kw):
    """Run bpy.ops.phong.NAME; records and returns (result set, error text or None)."""
    try:
        res, err = sorted(getattr(bpy.ops.phong, name)(**kw)), None
    except RuntimeError as exc:  # an operator that reported an ERROR
        res, err = None, str(exc)
    result["calls"].setdefault(name, []).append([res, err])
    return res, err


def select(*names):
    for ob in scene.objects:
        ob.select_set(ob.name in names)
    bpy.context.view_layer.objects.active = bpy.data.objects[names[0]] if names else None


def value(v):
    if isinstance(v, bpy.types.ID):
        return "<" + v.name + ">"
    if hasattr(v, "__len__") and not isinstance(v, str):
        return [value(x) for x in v]
    return round(v, 9) if isinstance(v, float) else v


def fingerprint():
    """Everything of the user's that Apply, the renders and Restore could touch."""
    fp = {"objects": {}, "materials": {}, "meshes": {}, "scene": {}}
    for ob in bpy.data.objects:
        entry = {"modifiers": [m.name for m in ob.modifiers], "anim": ob.animation_data is not None,
                 "location": value(ob.location)}
        if ob.type == "MESH":
            slots = []
            for i, slot in enumerate(ob.material_slots):
                link = slot.link
                slot.link = "OBJECT"
                obj_level = value(slot.material)
                slot.link = link
                slots.append([link, obj_level, value(ob.data.materials[i])])
            entry["slots"] = slots
        fp["objects"][ob.name] = entry
    for m in bpy.data.materials:
        tree = m.node_tree
        fp["materials"][m.name] = {
            "users": m.users, "diffuse": value(m.diffuse_color),
            "nodes": None if tree is None else sorted(
                [n.name, n.bl_idname, [value(s.default_value) for s in n.inputs
                                      if hasattr(s, "default_value")]] for n in tree.nodes),
            "links": None if tree is None else len(tree.links)}
    for me in bpy.data.meshes:
        fp["meshes"][me.name] = {"materials": [value(m) for m in me.materials],
                                 "attributes": sorted(a.name for a in me.attributes)}
    vs = scene.view_settings
    fp["scene"] = {"engine": scene.render.engine, "world": value(scene.world),
                   "view": [vs.view_transform, vs.look, vs.exposure, vs.gamma],
                   "samples": scene.cycles.samples, "denoise": scene.cycles.use_denoising,
                   "filepath": scene.render.filepath,
                   "format": scene.render.image_settings.file_format,
                   "aovs": [[a.name for a in vl.aovs] for vl in scene.view_layers],
                   "node_groups": sorted(g.name for g in bpy.data.node_groups),
                   "worlds": sorted(w.name for w in bpy.data.worlds),
                   "texts": sorted(t.name for t in bpy.data.texts)}
    return fp


def study_modes():
    return sorted({m.phong_study.shading_mode for m in bpy.data.materials
                   if m.phong_study.is_study})


def panel_result():
    """What the Phong tab's Last Result panel shows (it draws these properties)."""
    st = scene.phong_study
    return {"has": st.has_result, "passed": st.passed, "summary": st.summary,
            "max": st.max_error, "share": st.within_share, "time": st.render_time,
            "report": bpy.path.abspath(st.report_path), "mode": st.last_mode}


scene.phong_study.output_dir = OUT
# The study renders with Blender's engine: the user's scene renders with Cycles (5.x's startup
# file has EEVEE), so the first Verifies are Cycles ones.
scene.phong_study.engine = "CYCLES"
before = fingerprint()
# Refusals first: nothing selected, then Verify before any study material exists.
select()
call("set_mode", mode="FLAT")
call("apply_study")
call("verify")
select("Sphere", "Box")
call("apply_study")
result["after_apply"] = {"modes": study_modes(),
                         "view": scene.view_settings.view_transform,
                         "study_materials": sorted(m.name for m in bpy.data.materials
                                                   if m.phong_study.is_study)}
call("set_mode", mode="FLAT")
result["after_set_mode"] = study_modes()
call("render_study")
render_dir = os.path.join(OUT, "render")
result["render_files"] = sorted(os.listdir(render_dir)) if os.path.isdir(render_dir) else []
result["render_time"] = scene.phong_study.render_time
call("render_comparison")
result["comparison"] = bpy.path.abspath(scene.phong_study.comparison_path)
result["modes_after_comparison"] = study_modes()
call("verify")
result["verify_cycles"] = panel_result()
call("set_mode", mode="PHONG")
call("verify")
result["verify_cycles_phong"] = panel_result()
scene.phong_study.engine = "EEVEE"
call("verify")
result["verify_eevee"] = panel_result()
scene.phong_study.engine = "CYCLES"
# The OSL backend, where this Blender has none: refused with the reason, nothing rendered.
osl_material = next(m for m in bpy.data.materials if m.phong_study.is_study)
osl_material.phong_study.backend = "OSL"
call("render_study")
osl_material.phong_study.backend = "NODES"
result["osl_build"] = bpy.app.build_options.cycles_osl
select("Sphere", "Box")
call("restore")
after = fingerprint()
result["before"], result["after"] = before, after
result["restored_exactly"] = before == after
print("PHONG_RESULT " + json.dumps(result), flush=True)
