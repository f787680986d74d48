"""Shared by the add-on tests: run a script in a real bpy process and read back its result.

``run(body, tmp_path)`` prepends ``PRELUDE`` (a fresh empty file, the add-on registered, scene
builders, a fingerprint of everything Apply/Restore may touch) to ``body``, runs it through
``blender_runner.run_script`` and returns ``(result, stdout)``; the script calls ``emit(obj)``
once with a JSON-able result. Blender prints operator reports to stdout ("Warning: ..."), so
tests read warnings from there.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

from phong_cli import blender_runner

MARKER = "PHONG_RESULT "

PRELUDE = r'''
import json, math, os, sys
import bpy
import phong_study

bpy.ops.wm.read_factory_settings(use_empty=True)
phong_study.register()
# The study renders with Blender's engine (scene.render.engine): the tests' scenes use Cycles
# unless they choose EEVEE, as the study's own engine setting defaulted to before.
bpy.context.scene.render.engine = "CYCLES"
EEVEE = "BLENDER_EEVEE_NEXT" if bpy.app.version < (5, 0, 0) else "BLENDER_EEVEE"


def emit(obj):
    print("PHONG_RESULT " + json.dumps(obj), flush=True)


def new_material(name, base=None, viewport=None):
    m = bpy.data.materials.new(name)
    if viewport is not None:
        m.diffuse_color = (*viewport, 1.0)
    if base is not None:
        if m.node_tree is None:
            m.use_nodes = True
        m.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*base, 1.0)
    return m


def link(ob):
    bpy.context.scene.collection.objects.link(ob)
    return ob


def mesh_object(name, kind="cube", mesh=None):
    import bmesh
    if mesh is None:
        mesh = bpy.data.meshes.new(name + "Mesh")
        bm = bmesh.new()
        if kind == "cube":
            bmesh.ops.create_cube(bm, size=1.0)
        else:
            bmesh.ops.create_uvsphere(bm, u_segments=12, v_segments=6, radius=0.8)
        bm.to_mesh(mesh)
        bm.free()
        for p in mesh.polygons:
            p.use_smooth = kind != "cube"
    return link(bpy.data.objects.new(name, mesh))


def light(name, kind, location):
    data = bpy.data.lights.new(name, kind)
    ob = link(bpy.data.objects.new(name, data))
    ob.location = location
    return ob


def camera():
    from mathutils import Vector
    cam = link(bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera")))
    cam.location = (0.0, -7.0, 3.0)
    cam.rotation_euler = (-cam.location).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.camera = cam
    return cam


def standard_scene():
    """Camera, a point and a sun light, and meshes covering every slot arrangement."""
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 64, 48
    camera()
    light("Lamp", "POINT", (2.0, -3.0, 4.0))
    light("Sun", "SUN", (0.0, 0.0, 5.0))
    red = new_material("Red", base=(0.8, 0.1, 0.1))
    blue = new_material("Blue", base=(0.1, 0.2, 0.9))
    green = new_material("Green", base=(0.1, 0.7, 0.2))
    gold = new_material("Gold", viewport=(1.0, 0.8, 0.2))
    shared = new_material("Shared", base=(0.5, 0.5, 0.5))
    sphere = mesh_object("Sphere", "sphere")
    sphere.data.materials.append(red)
    sphere.location = (-2.0, 0.0, 0.0)
    box = mesh_object("Box")
    box.data.materials.append(blue)
    box.data.materials.append(green)
    for i, p in enumerate(box.data.polygons):
        p.material_index = i % 2
    # Slot 2 shows an object-level material over the mesh's own.
    box.material_slots[1].link = "OBJECT"
    box.material_slots[1].material = gold
    box.modifiers.new("Subdivision", "SUBSURF").levels = 1
    mesh_object("Bare").location = (2.0, 0.0, 0.0)
    twin1 = mesh_object("Twin1")
    twin1.data.name = "SharedMesh"
    twin1.data.materials.append(shared)
    twin2 = mesh_object("Twin2", mesh=twin1.data)
    twin1.location, twin2.location = (0.0, 2.0, 0.0), (0.0, 4.0, 0.0)
    return scene


def select(*names):
    # 5.x resyncs the view layer lazily: without an update a just-linked object is not in it.
    bpy.context.view_layer.update()
    for ob in bpy.context.scene.objects:
        ob.select_set(ob.name in names)
    if names:
        bpy.context.view_layer.objects.active = bpy.data.objects[names[0]]


def study_sphere():
    """The study on the standard scene's Sphere alone: the other meshes hidden from the
    render, the Sphere selected, Apply Study."""
    for name in ("Box", "Bare", "Twin1", "Twin2"):
        bpy.data.objects[name].hide_render = True
    select("Sphere")
    return call(bpy.ops.phong.apply_study)


def call(op, **kw):
    """Run an operator; returns (result set, error text or None)."""
    try:
        return sorted(op(**kw)), None
    except RuntimeError as exc:  # Blender raises when an operator reports an ERROR
        return None, str(exc)


def _value(v):
    if isinstance(v, bpy.types.ID):
        return "<" + v.name + ">"
    if hasattr(v, "__len__") and not isinstance(v, str):
        return [_value(x) for x in v]
    if isinstance(v, float):
        return round(v, 9)
    return v


def _tree_fp(tree):
    if tree is None:
        return None
    nodes = {}
    for n in tree.nodes:
        nodes[n.name] = [n.bl_idname, [[s.identifier, _value(s.default_value)]
                                      for s in n.inputs if hasattr(s, "default_value")]]
    links = sorted(f"{l.from_node.name}.{l.from_socket.identifier}->"
                   f"{l.to_node.name}.{l.to_socket.identifier}" for l in tree.links)
    return {"nodes": nodes, "links": links, "drivers": _drivers(tree)}


def _drivers(id_block):
    anim = id_block.animation_data
    if anim is None:
        return None
    return sorted(f"{f.data_path}[{f.array_index}]" for f in anim.drivers)


def _slot_sides(ob, i):
    slot = ob.material_slots[i]
    data = ob.data.materials[i]
    if ob.library is not None:
        return [slot.link, _value(slot.material), _value(data)]
    link = slot.link
    slot.link = "OBJECT"
    obj_level = slot.material
    slot.link = link
    return [link, _value(obj_level), _value(data)]


def fingerprint():
    """Everything of the user's that Apply and Restore could touch, as plain data."""
    fp = {"objects": {}, "materials": {}, "meshes": {}}
    for ob in bpy.data.objects:
        entry = {"type": ob.type, "data": _value(ob.data),
                 "modifiers": [[m.name, m.type, _value(getattr(m, "node_group", None)),
                                getattr(m, "levels", None)] for m in ob.modifiers],
                 "anim": ob.animation_data is not None, "drivers": _drivers(ob),
                 "selected": ob.select_get()}
        if ob.type == "MESH":
            entry["slots"] = [_slot_sides(ob, i) for i in range(len(ob.material_slots))]
            entry["applied"] = ob.phong_study.applied
        fp["objects"][ob.name] = entry
    for m in bpy.data.materials:
        fp["materials"][m.name] = {"users": m.users, "diffuse_color": _value(m.diffuse_color),
                                   "tree": _tree_fp(m.node_tree),
                                   "is_study": m.phong_study.is_study}
    for me in bpy.data.meshes:
        fp["meshes"][me.name] = {"materials": [_value(m) for m in me.materials],
                                 "material_index": [p.material_index for p in me.polygons],
                                 "attributes": sorted(a.name for a in me.attributes)}
    fp["node_groups"] = sorted(g.name for g in bpy.data.node_groups)
    fp["aovs"] = [[a.name for a in vl.aovs] for vl in bpy.context.scene.view_layers]
    return fp


def diff(a, b, path=""):
    """Paths where two fingerprints differ (empty: identical)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += diff(a.get(k, "<missing>"), b.get(k, "<missing>"), f"{path}/{k}")
        return out
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]
'''


def run(body: str, tmp_path: Path, args: list[str] | None = None,
        timeout: float = 900) -> tuple[object, str]:
    """Run PRELUDE + body in a bpy process; returns (the emitted result, stdout)."""
    script = Path(tmp_path) / "addon_test_script.py"
    script.write_text(PRELUDE + "\n" + textwrap.dedent(body))
    proc = blender_runner.run_script(script, list(args or []), timeout=timeout, capture=True)
    lines = [s for s in proc.stdout.splitlines() if s.startswith(MARKER)]
    if proc.returncode != 0 or not lines:
        raise AssertionError(f"bpy script failed (exit {proc.returncode})\n--- stdout\n"
                             f"{proc.stdout[-4000:]}\n--- stderr\n{proc.stderr[-4000:]}")
    return json.loads(lines[-1][len(MARKER):]), proc.stdout
