"""The study's lights are the scene's lights, read from Blender's own controls
(docs/gui.md#the-lights-c_l-blenders-own-controls, docs/gui.md#lights-are-the-scenes-lights-live).

- every light field Blender 4.5 / 5.x offers (enumerated from RNA) is followed (changing it
  moves the picture, and Verify still PASSes) or named ignored in docs/gui.md (changing it
  leaves the study's picture exactly as it was);
- a light added, deleted, hidden, excluded with its collection, disabled with its collection,
  or changed in type after Apply Study is followed with no click;
- a saved study renders the same picture in a bpy process that never registers the add-on,
  with Python auto-execution off, and after the add-on is disabled and enabled again;
- light linking, an instanced light and a negative Power are refused by name.

Each Verify runs the evaluator in this (bpy-free) process's CLI, against the scene the add-on
exported; the expected c_l of the travelling file is computed here from Blender's numbers.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from addon_harness import run

from blender_phong.scene import Scene
from phong_cli import blender_runner

pytestmark = [pytest.mark.blender, pytest.mark.slow]

DOCS = Path(__file__).resolve().parents[2] / "docs" / "gui.md"


def verify(folder):
    """(exit code, the verdict document) of ``blender-phong verify folder``."""
    proc = subprocess.run([sys.executable, "-m", "blender_phong.cli", "verify", str(folder),
                           "--json"], capture_output=True, text=True, timeout=600)
    lines = proc.stdout.strip().splitlines()
    return proc.returncode, (json.loads(lines[-1]) if lines else proc.stderr)


def image(folder):
    from blender_phong import imageio

    return imageio.read_render(str(Path(folder) / "render.exr")).rgb


def assert_passes(folder):
    code, doc = verify(folder)
    assert code == 0, (folder, doc)


# --- every field, followed or ignored -----------------------------------------------------------

FIELDS_SCRIPT = r'''
import os, sys
from phong_study import livelinks, render
out = sys.argv[1]
scene = standard_scene()
scene.render.resolution_x, scene.render.resolution_y = 96, 72
study_sphere()
lamp, sun = bpy.data.objects["Lamp"].data, bpy.data.objects["Sun"].data
livelinks.set_study_intensity(lamp, 1.0)
livelinks.set_study_intensity(sun, 0.5)
bpy.context.view_layer.update()
id_fields = {p.identifier for p in bpy.types.ID.bl_rna.properties}


def fields(data):
    """Writable RNA fields of the light datablock beyond ID's, and of its Cycles settings."""
    found = {}
    for p in data.bl_rna.properties:
        if p.identifier in id_fields or p.identifier == "rna_type":
            continue
        found[p.identifier] = (data, p)
    cycles = getattr(data, "cycles", None)
    for p in (cycles.bl_rna.properties if cycles is not None else ()):
        if p.identifier not in ("rna_type", "name"):
            found["cycles." + p.identifier] = (cycles, p)
    return found


def changed(owner, p):
    """A different valid value for field ``p`` of ``owner`` (None: nothing to set)."""
    value = getattr(owner, p.identifier)
    if p.type == "BOOLEAN":
        return not value
    if p.type in ("FLOAT", "INT"):
        def one(v):
            new = v * 0.5 + 0.25 if p.type == "FLOAT" else v + 1
            if p.type == "INT":
                new = min(max(new, p.hard_min), p.hard_max)
                return new if new != v else v - 1
            return min(max(new, p.hard_min), p.hard_max)
        return [one(v) for v in value] if p.array_length else one(value)
    if p.type == "ENUM" and p.identifier == "type":
        return "SUN" if value == "POINT" else "POINT"
    return None  # pointers (a light's node tree), read-only values


results = {"followed": dict(livelinks.FOLLOWED_LIGHT_FIELDS),
           "ignored": dict(livelinks.IGNORED_LIGHT_FIELDS), "fields": {}, "renders": {}}
render.render_study(scene, os.path.join(out, "base"), "CYCLES")
for light_name, data in (("Lamp", lamp), ("Sun", sun)):
    table = fields(data)
    results["fields"][light_name] = sorted(name for name, (o, p) in table.items()
                                           if not p.is_readonly)
    for name, (owner, p) in sorted(table.items()):
        if p.is_readonly:
            continue
        before = getattr(owner, p.identifier)
        before = before if isinstance(before, (bool, int, float, str)) else list(before)
        if name == "temperature":
            data.use_temperature = True    # the temperature acts through use_temperature
            bpy.context.view_layer.update()
            render.render_study(scene, os.path.join(out, f"{light_name}-warm-base"), "CYCLES")
        new = changed(owner, p)
        if new is None:
            continue
        if name == "temperature":
            new = 3000.0
        setattr(owner, p.identifier, new)
        bpy.context.view_layer.update()    # as Blender's event loop does after an edit
        tag = f"{light_name}-{name}"
        render.render_study(scene, os.path.join(out, tag), "CYCLES")
        results["renders"][tag] = {"name": name, "before": before,
                                   "after": new if not isinstance(new, list) else list(new),
                                   "base": f"{light_name}-warm-base" if name == "temperature"
                                   else "base"}
        setattr(owner, p.identifier, before)
        if name == "temperature":
            data.use_temperature = False
        bpy.context.view_layer.update()
emit(results)
'''


def test_every_light_field_is_followed_or_named_ignored(tmp_path):
    result, _ = run(FIELDS_SCRIPT, tmp_path, args=[str(tmp_path)])
    followed, ignored = result["followed"], result["ignored"]
    assert not set(followed) & set(ignored)
    docs = DOCS.read_text(encoding="utf-8")
    for name in ignored:
        assert f"`{name}`" in docs, f"docs/gui.md does not name the ignored field {name}"
    for name in followed:
        assert f"`{name}`" in docs, f"docs/gui.md does not name the followed field {name}"
    for light, names in result["fields"].items():
        unknown = [n for n in names if n not in followed and n not in ignored]
        assert not unknown, f"{light}: fields with no decision: {unknown}"
    base = image(tmp_path / "base")
    moved = []
    for tag, info in sorted(result["renders"].items()):
        picture = image(tmp_path / tag)
        reference = image(tmp_path / info["base"])
        if info["name"] in followed:
            # followed: the picture moves by far more than the tolerance, and Verify PASSes
            assert np.abs(picture - reference).max() > 1e-2, (tag, info)
            assert_passes(tmp_path / tag)
            moved.append(tag)
        else:
            # ignored: the study's picture is exactly what it was
            assert np.array_equal(picture, base), (tag, info)
    assert {"Lamp-energy", "Sun-energy", "Lamp-color", "Lamp-exposure", "Lamp-temperature",
            "Sun-type"} <= set(moved)


def test_power_and_strength_map_to_c_l_as_documented(tmp_path):
    """The exported c_l is Color × Power · 2^Exposure / 4π² (point) and Color × Strength ·
    2^Exposure / π (sun), computed here from the numbers set."""
    result, _ = run(r'''
        import os, sys
        from phong_study import render
        scene = standard_scene()
        study_sphere()
        lamp, sun = bpy.data.objects["Lamp"].data, bpy.data.objects["Sun"].data
        lamp.energy, lamp.exposure, lamp.color = 250.0, 1.5, (0.5, 0.25, 1.0)
        sun.energy, sun.exposure = 3.0, -1.0
        bpy.context.view_layer.update()
        render.render_study(scene, sys.argv[1], "CYCLES")
        emit({})
    ''', tmp_path, args=[str(tmp_path / "out")])
    scene = Scene.load(tmp_path / "out" / "scene.json")
    lights = {light.name: light for light in scene.lights}
    assert lights["Lamp"].intensity == pytest.approx(250.0 * 2 ** 1.5 / (4 * math.pi ** 2),
                                                     rel=1e-7)
    assert lights["Lamp"].color.tolist() == pytest.approx([0.5, 0.25, 1.0])
    assert lights["Sun"].intensity == pytest.approx(3.0 * 2 ** -1.0 / math.pi, rel=1e-7)
    assert_passes(tmp_path / "out")


# --- the set of lights, live ----------------------------------------------------------------

LIVE_SCRIPT = r'''
import os, sys
from phong_study import render
out = sys.argv[1]
scene = standard_scene()
scene.render.resolution_x, scene.render.resolution_y = 96, 72
study_sphere()
mat = bpy.data.objects["Sphere"].material_slots[0].material
steps = []


def step(tag):
    # Blender's event loop evaluates the depsgraph after every edit; a script does it here.
    # The handler has rebuilt the material by then (read before the render, which would
    # catch up by itself).
    bpy.context.view_layer.update()
    steps.append([tag, mat.phong_study.light_set])
    render.render_study(scene, os.path.join(out, tag), "CYCLES")


step("base")
sun2 = light("Sun2", "SUN", (0.0, 0.0, 4.0))
sun2.rotation_euler = (-0.9, 0.4, 0.0)
step("added")
bpy.data.objects["Lamp"].hide_render = True
step("hidden")
bpy.data.objects["Lamp"].hide_render = False
rig = bpy.data.collections.new("Rig")
scene.collection.children.link(rig)
rig.objects.link(sun2)
scene.collection.objects.unlink(sun2)
step("relinked")
bpy.context.view_layer.layer_collection.children["Rig"].exclude = True
step("excluded")
bpy.context.view_layer.layer_collection.children["Rig"].exclude = False
rig.hide_render = True
step("collection_off")
rig.hide_render = False
bpy.data.objects.remove(bpy.data.objects["Sun"])
step("deleted")
bpy.data.objects["Lamp"].data.type = "SUN"
step("retyped")
emit(steps)
'''


def test_lights_added_deleted_hidden_excluded_retyped_are_followed_with_no_click(tmp_path):
    steps, _ = run(LIVE_SCRIPT, tmp_path, args=[str(tmp_path)])
    sets = dict(steps)
    assert sets["base"] == "Lamp:POINT|Sun:SUN"
    assert sets["added"] == "Lamp:POINT|Sun:SUN|Sun2:SUN"
    assert sets["hidden"] == "Sun:SUN|Sun2:SUN"
    assert sets["relinked"] == "Lamp:POINT|Sun:SUN|Sun2:SUN"
    assert sets["excluded"] == sets["collection_off"] == "Lamp:POINT|Sun:SUN"
    assert sets["deleted"] == "Lamp:POINT|Sun2:SUN"
    assert sets["retyped"] == "Lamp:SUN|Sun2:SUN"
    previous = None
    for tag, light_set in steps:
        assert_passes(tmp_path / tag)
        exported = Scene.load(tmp_path / tag / "scene.json").lights
        assert "|".join(f"{light.name}:{light.type}" for light in exported) == light_set
        picture = image(tmp_path / tag)
        if previous is not None and light_set != previous[0]:
            assert np.abs(picture - previous[1]).max() > 1e-2, tag   # the picture follows
        previous = (light_set, picture)


NOT_RENDERED_SCRIPT = r'''
import os, sys
from phong_study import livelinks, render
out = sys.argv[1]
scene = standard_scene()
scene.render.resolution_x, scene.render.resolution_y = 96, 72
study_sphere()
mat = bpy.data.objects["Sphere"].material_slots[0].material


def collection(name, parent=None):
    col = bpy.data.collections.new(name)
    (parent or scene.collection).children.link(col)
    return col


def lamp(name, col=None):
    ob = light(name, "POINT", (-3.0, -2.0, 1.0))   # would light the sphere's front
    ob.data.color = (0.2, 1.0, 0.3)
    if col is not None:
        col.objects.link(ob)
        scene.collection.objects.unlink(ob)
    return ob


lamp("Excluded", collection("Off"))
lamp("UnderDisabledParent", collection("Inner", collection("Outer")))
bpy.data.collections["Outer"].hide_render = True
lamp("Hidden").hide_render = True
lamp("OtherLayerOnly", collection("Theirs"))
second = scene.view_layers.new("Second")  # it renders Theirs; the study's layer excludes it
second.use = False
layer = bpy.context.view_layer
layer.layer_collection.children["Off"].exclude = True
layer.layer_collection.children["Theirs"].exclude = True
bpy.context.view_layer.update()
got = {"lights": [ob.name for ob in livelinks.study_lights(scene)],
       "built_for": mat.phong_study.light_set,
       "panel_knows": [ob.name for ob in livelinks.known_lights(scene)]}
render.render_study(scene, os.path.join(out, "with"), "CYCLES")
for name in ("Excluded", "UnderDisabledParent", "Hidden", "OtherLayerOnly"):
    bpy.data.objects.remove(bpy.data.objects[name])
bpy.context.view_layer.update()
render.render_study(scene, os.path.join(out, "without"), "CYCLES")
lamp("Shown")  # the same light where it renders: it changes the picture
bpy.context.view_layer.update()
got["shown_built_for"] = mat.phong_study.light_set
render.render_study(scene, os.path.join(out, "shown"), "CYCLES")
emit(got)
'''


def test_a_light_that_does_not_render_does_not_light_the_study(tmp_path):
    """Lights in an excluded collection, under a parent disabled for renders, hidden in
    renders, or only in another view layer: the render depsgraph has none of them, so neither
    the study materials nor the scene file do, and the picture is the picture without them
    (a second method: the same scene rendered with those lights deleted). The same light where
    it renders changes the picture, so the comparison can fail."""
    got, _ = run(NOT_RENDERED_SCRIPT, tmp_path, args=[str(tmp_path)])
    assert got["lights"] == ["Lamp", "Sun"]
    assert got["built_for"] == "Lamp:POINT|Sun:SUN"
    assert got["panel_knows"] == ["Lamp", "Sun"]   # the light panel's answer, no probe of its own
    assert got["shown_built_for"] == "Lamp:POINT|Shown:POINT|Sun:SUN"
    for tag in ("with", "without", "shown"):
        assert_passes(tmp_path / tag)
    exported = Scene.load(tmp_path / "with" / "scene.json").lights
    assert [light.name for light in exported] == ["Lamp", "Sun"]
    assert np.abs(image(tmp_path / "with") - image(tmp_path / "without")).max() == 0.0
    assert np.abs(image(tmp_path / "shown") - image(tmp_path / "without")).max() > 1e-2


def test_light_linking_is_refused_by_name(tmp_path):
    result, _ = run(r'''
        scene = standard_scene()
        study_sphere()
        only = bpy.data.collections.new("OnlyThese")
        bpy.data.objects["Lamp"].light_linking.receiver_collection = only
        emit(call(bpy.ops.phong.render_study))
    ''', tmp_path)
    assert result[0] is None
    assert "Light 'Lamp' lights only the collection 'OnlyThese' (Light Linking)" in result[1]


def test_an_instanced_light_is_refused_by_name(tmp_path):
    """A lamp in a collection instanced by an empty lights Blender's render; the study's light
    blocks need a light object of their own, so it is refused by name, not silently left out."""
    result, _ = run(r'''
        scene = standard_scene()
        study_sphere()
        rig = bpy.data.collections.new("LampRig")
        lamp = bpy.data.objects.new("RigLamp", bpy.data.lights.new("RigLamp", "POINT"))
        rig.objects.link(lamp)
        holder = bpy.data.objects.new("Holder", None)
        holder.instance_type, holder.instance_collection = "COLLECTION", rig
        scene.collection.objects.link(holder)
        bpy.context.view_layer.update()
        emit(call(bpy.ops.phong.render_study))
    ''', tmp_path)
    assert result[0] is None
    assert "'Holder' instances the light 'RigLamp' in renders" in result[1]
    assert "Make Instances Real" in result[1]


def test_negative_power_is_refused_by_name(tmp_path):
    """Blender allows a negative Power (a light that darkens); the lecture's c_l is ≥ 0."""
    result, _ = run(r'''
        scene = standard_scene()
        study_sphere()
        bpy.data.objects["Lamp"].data.energy = -10.0
        emit(call(bpy.ops.phong.render_study))
    ''', tmp_path)
    assert result[0] is None
    assert "Light 'Lamp' has Power × 2^Exposure (-10): set a finite value ≥ 0" in result[1]


# --- a study file travels -----------------------------------------------------------------------

#: What both processes do to the saved study's lights: moved, recoloured, brightened.
EDITS = """point, sun = bpy.data.objects["Point"], bpy.data.objects["Sun"]
point.location = (-2.5, -2.0, 2.5)
point.data.energy *= 2.0
point.data.color = (0.9, 0.6, 1.0)
sun.rotation_euler = (0.2, 0.9, -0.4)
sun.data.energy = 2.0"""

SAVE_SCRIPT = r'''
import os, sys
from phong_study import headless, render, render_settings, study
out, backend_mode = sys.argv[1], sys.argv[2]
backend, mode = backend_mode.split(":")
scene = headless.build_demo_sphere()
scene.render.resolution_x, scene.render.resolution_y = 160, 120
meshes = [ob for ob in scene.objects if ob.type == "MESH"]
study.apply_study(meshes, scene)
for ob in meshes:
    for slot in ob.material_slots:
        slot.material.phong_study.backend, slot.material.phong_study.shading_mode = backend, mode
# the file carries the study's render settings, as a user's F12 would use them
render_settings.configure_study_render(scene, "CYCLES", 1)
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "study.blend"))
# what the file shows after the edits the travelling process makes, exported by the add-on
EDITS
bpy.context.view_layer.update()
render.render_study(scene, os.path.join(out, "with_addon"), "CYCLES")
emit({"point_energy": point.data.energy, "sun_energy": sun.data.energy})
'''

#: Runs in a bpy process that never imports phong_study.
BARE_SCRIPT = r'''
import json, os, sys
import bpy
out = sys.argv[1]
assert not hasattr(bpy.types.Material, "phong_study")
bpy.context.preferences.filepaths.use_scripts_auto_execute = False
bpy.ops.wm.open_mainfile(filepath=os.path.join(out, "study.blend"), load_ui=False,
                         use_scripts=False)
EDITS
scene = bpy.context.scene
os.makedirs(os.path.join(out, "bare"), exist_ok=True)
scene.render.filepath = os.path.join(out, "bare", "render.exr")
bpy.ops.render.render(write_still=True)
invalid = []
for idb in list(bpy.data.materials) + list(bpy.data.node_groups):
    tree = getattr(idb, "node_tree", None) or idb
    anim = getattr(tree, "animation_data", None)
    invalid += [f.data_path for f in (anim.drivers if anim else ()) if not f.driver.is_valid]
# saved again by a Blender without the extension (the user uninstalled it)
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "saved_without.blend"))
print("PHONG_RESULT " + json.dumps({"invalid": invalid, "phong": "phong_study" in sys.modules}),
      flush=True)
os._exit(0)
'''

#: The way back: the add-on again, the file saved without it, Restore.
BACK_SCRIPT = r'''
import os, sys
bpy.ops.wm.open_mainfile(filepath=os.path.join(sys.argv[1], "saved_without.blend"))
meshes = [ob for ob in bpy.context.scene.objects if ob.type == "MESH"]
for ob in bpy.context.scene.objects:
    ob.select_set(ob.type == "MESH")
bpy.context.view_layer.objects.active = meshes[0]
res = call(bpy.ops.phong.restore)
emit({"res": res, "slots": {ob.name: [s.material.name for s in ob.material_slots]
                            for ob in meshes},
      "study_left": sorted(m.name for m in bpy.data.materials if m.phong_study.is_study)})
'''


@pytest.mark.parametrize("variant", ["NODES:PHONG", "NODES:GOURAUD", "OSL:PHONG"])
def test_a_saved_study_renders_the_same_without_the_addon(tmp_path, variant):
    saved, _ = run(SAVE_SCRIPT.replace("EDITS\n", EDITS + "\n"), tmp_path,
                   args=[str(tmp_path), variant])
    bare = tmp_path / "bare_script.py"
    bare.write_text(BARE_SCRIPT.replace("EDITS\n", EDITS + "\n"))
    proc = blender_runner.run_script(bare, [str(tmp_path)], timeout=600, capture=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [s for s in proc.stdout.splitlines() if s.startswith("PHONG_RESULT ")][-1]
    info = json.loads(line.split(" ", 1)[1])
    assert info == {"invalid": [], "phong": False}
    # c_l of the moved, brightened lights, from Blender's numbers and the documented mapping
    scene = Scene.load(tmp_path / "with_addon" / "scene.json")
    lights = {light.name: light for light in scene.lights}
    assert lights["Point"].intensity == pytest.approx(saved["point_energy"] / (4 * math.pi ** 2),
                                                      rel=1e-7)
    assert lights["Sun"].intensity == pytest.approx(2.0 / math.pi, rel=1e-7)
    assert lights["Point"].position.tolist() == pytest.approx([-2.5, -2.0, 2.5])
    # the bare render judged against the add-on's export of the same scene
    for name in ("scene.json", "scene.npz", "render.json"):
        (tmp_path / "bare" / name).write_bytes((tmp_path / "with_addon" / name).read_bytes())
    assert_passes(tmp_path / "with_addon")
    assert_passes(tmp_path / "bare")
    assert np.abs(image(tmp_path / "bare")).max() > 0.1   # not black
    # uninstalled, saved, installed again: Restore gives the user's own materials back
    back, _ = run(BACK_SCRIPT, tmp_path, args=[str(tmp_path)])
    assert back["res"] == [["FINISHED"], None], back
    assert back["slots"] == {"Sphere": ["Clay"], "Squashed": ["Teal"]}, back
    assert back["study_left"] == []


def test_a_study_of_an_earlier_version_is_rebuilt_on_load(tmp_path):
    """An earlier version recorded no light set and drove c_l's scale from the extension's own
    ``phong_study.intensity`` (gone now): opening such a file rebuilds its study, so no driver
    reads the extension's data and none is invalid. (Checked by hand on a file saved by the
    earlier version itself, e50819b: the same, and Verify PASSes.)"""
    result, _ = run(r'''
        import os, sys
        scene = standard_scene()
        study_sphere()
        mat = bpy.data.objects["Sphere"].material_slots[0].material
        mat.phong_study.light_set = ""
        node = next(n for n in mat.node_tree.nodes if n.type == "GROUP")
        fc = node.inputs["Intensity"].driver_add("default_value")
        fc.driver.type = "SUM"
        var = fc.driver.variables.new()
        var.targets[0].id_type = "LIGHT"
        var.targets[0].id = bpy.data.lights["Lamp"]
        var.targets[0].data_path = "phong_study.intensity"
        path = os.path.join(sys.argv[1], "old.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)
        mat = bpy.data.objects["Sphere"].material_slots[0].material
        paths = [v.targets[0].data_path for f in mat.node_tree.animation_data.drivers
                 for v in f.driver.variables]
        emit({"light_set": mat.phong_study.light_set,
              "reads_extension": [p for p in paths if p.startswith("phong_study")],
              "invalid": [f.data_path for f in mat.node_tree.animation_data.drivers
                          if not f.driver.is_valid]})
    ''', tmp_path, args=[str(tmp_path)])
    assert result == {"light_set": "Lamp:POINT|Sun:SUN", "reads_extension": [], "invalid": []}


def test_disable_and_enable_again_in_a_running_session(tmp_path):
    result, _ = run(r'''
        import os, sys
        from phong_study import render, render_settings
        out = sys.argv[1]
        scene = standard_scene()
        scene.render.resolution_x, scene.render.resolution_y = 96, 72
        study_sphere()
        mat = bpy.data.objects["Sphere"].material_slots[0].material
        render_settings.configure_study_render(scene, "CYCLES", 1)
        phong_study.unregister()
        lamp = bpy.data.objects["Lamp"]
        lamp.location = (-1.0, -3.0, 2.0)
        lamp.data.energy = 80.0
        bpy.context.view_layer.update()
        os.makedirs(os.path.join(out, "disabled"))
        scene.render.filepath = os.path.join(out, "disabled", "render.exr")
        bpy.ops.render.render(write_still=True)
        # a driver Blender flagged invalid (as a study of an older version, met without the
        # extension, was): enabling the extension again must clear it
        mat.node_tree.animation_data.drivers[0].driver.is_valid = False
        phong_study.register()
        valid = all(f.driver.is_valid for f in mat.node_tree.animation_data.drivers)
        render.render_study(scene, os.path.join(out, "enabled"), "CYCLES")
        emit({"valid": valid, "applied": bpy.data.objects["Sphere"].phong_study.applied})
    ''', tmp_path, args=[str(tmp_path)])
    assert result == {"valid": True, "applied": True}
    assert_passes(tmp_path / "enabled")
    for name in ("scene.json", "scene.npz", "render.json"):
        (tmp_path / "disabled" / name).write_bytes((tmp_path / "enabled" / name).read_bytes())
    assert_passes(tmp_path / "disabled")
