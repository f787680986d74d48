"""A study file travels (docs/gui.md#a-study-file-travels-disabling-and-enabling-the-extension), in
the real Blender: saved with the installed extension, rendered by the same Blender started with
``--factory-startup`` (so the extension is not enabled) and ``--disable-autoexec``, after moving and
brightening the lights; and in one running session with the extension disabled and enabled again
(``addon_utils``, what the Preferences' checkbox calls). Each render is judged by the evaluator
against the installed add-on's export of the same scene. The bpy-wheel twin is
tests/blender/test_lights.py."""

import json
import math

import pytest
from conftest import emitted

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]

ADDON = "bl_ext.user_default.phong_study"

#: What both sessions do to the saved study's lights.
EDITS = """
point, sun = bpy.data.objects["Point"], bpy.data.objects["Sun"]
point.location = (-2.5, -2.0, 2.5)
point.data.energy *= 2.0
point.data.color = (0.9, 0.6, 1.0)
sun.rotation_euler = (0.2, 0.9, -0.4)
sun.data.energy = 2.0
bpy.context.view_layer.update()
"""

#: The demo sphere with the study applied, by the installed extension.
STUDY = """import addon_utils, importlib, json, os, sys
import bpy
out = sys.argv[sys.argv.index("--") + 1]
ps = lambda name: importlib.import_module("{addon}." + name)
scene = ps("headless").build_demo_sphere()
addon_utils.enable("{addon}", default_set=True)   # the factory reset of build_demo_sphere
scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y = 160, 120
meshes = [ob for ob in scene.objects if ob.type == "MESH"]
ps("study").apply_study(meshes, scene)
"""

SAVE = r"""
%(study)sps("render_settings").configure_study_render(scene, "CYCLES", 1)
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "study.blend"))
%(edits)s
ps("render").render_study(scene, os.path.join(out, "with_addon"), "CYCLES")
print("PHONG_RESULT " + json.dumps({"point_energy": point.data.energy}), flush=True)
"""

BARE = r"""
import json, os, sys
import bpy
out = sys.argv[sys.argv.index("--") + 1]
%(edits)s
os.makedirs(os.path.join(out, "bare"), exist_ok=True)
bpy.context.scene.render.filepath = os.path.join(out, "bare", "render.exr")
bpy.ops.render.render(write_still=True)
invalid = []
for idb in list(bpy.data.materials) + list(bpy.data.node_groups):
    tree = getattr(idb, "node_tree", None) or idb
    anim = getattr(tree, "animation_data", None)
    invalid += [f.data_path for f in (anim.drivers if anim else ()) if not f.driver.is_valid]
print("PHONG_RESULT " + json.dumps({
    "invalid": invalid, "addon": any("phong_study" in m for m in sys.modules)}), flush=True)
"""

TOGGLE = r"""
%(study)sps("render_settings").configure_study_render(scene, "CYCLES", 1)
addon_utils.disable("%(addon)s", default_set=True)
disabled = not hasattr(bpy.types.Material, "phong_study")
%(edits)s
os.makedirs(os.path.join(out, "disabled"), exist_ok=True)
scene.render.filepath = os.path.join(out, "disabled", "render.exr")
bpy.ops.render.render(write_still=True)
addon_utils.enable("%(addon)s", default_set=True)
ps("render").render_study(scene, os.path.join(out, "enabled"), "CYCLES")
print("PHONG_RESULT " + json.dumps({"disabled": disabled,
                                    "applied": meshes[0].phong_study.applied}), flush=True)
"""


def cli(real, *args, timeout=900):
    project = real.path(real.project)
    return real.rb.run(["python3", "-m", "phong_cli", *args],
                       env={"PYTHONPATH": project, "PYTHONNOUSERSITE": "1"}, cwd=project,
                       timeout=timeout)


def script(text):
    return text % {"addon": ADDON, "edits": EDITS, "study": STUDY.format(addon=ADDON)}


def passes(real, folder):
    proc = cli(real, "verify", real.path(folder))
    assert proc.returncode == 0 and proc.stdout.startswith("PASS"), (folder, proc.stdout,
                                                                     proc.stderr)


def copy_scene(source, target):
    for name in ("scene.json", "scene.npz", "render.json"):
        (target / name).write_bytes((source / name).read_bytes())


def test_a_saved_study_renders_the_same_in_a_blender_without_the_extension(real):
    out = real.folder("travel")
    saved = real.blender(["--background", "--python-exit-code", "1", "--python-expr",
                          script(SAVE), "--", real.path(out)])
    assert saved.returncode == 0 and emitted(saved.stdout), saved.stderr[-3000:]
    energy = emitted(saved.stdout)["point_energy"]
    bare = real.blender(["--background", "--python-exit-code", "1", "--factory-startup",
                         "--disable-autoexec",
                         real.path(out / "study.blend"), "--python-expr", script(BARE), "--",
                         real.path(out)])
    assert bare.returncode == 0, bare.stderr[-3000:]
    info = emitted(bare.stdout)
    assert info["invalid"] == [] and info["addon"] is False, info
    scene = json.loads((out / "with_addon" / "scene.json").read_text())
    point = next(light for light in scene["lights"] if light["name"] == "Point")
    assert point["intensity"] == pytest.approx(energy / (4 * math.pi ** 2), rel=1e-7)
    passes(real, out / "with_addon")
    copy_scene(out / "with_addon", out / "bare")
    passes(real, out / "bare")


def test_disable_and_enable_again_in_a_running_session(real):
    out = real.folder("toggle")
    proc = real.blender(["--background", "--python-exit-code", "1", "--python-expr",
                         script(TOGGLE), "--", real.path(out)])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert emitted(proc.stdout) == {"disabled": True, "applied": True}
    assert "disabled with the study applied to 2 object(s)" in proc.stderr
    passes(real, out / "enabled")
    copy_scene(out / "enabled", out / "disabled")
    passes(real, out / "disabled")


LIVE_SAVE = r"""
%(study)sbpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "live.blend"))
"""


def test_in_the_gui_lights_added_deleted_hidden_are_followed_with_no_click(real):
    out = real.folder("live-lights")
    saved = real.blender(["--background", "--python-exit-code", "1", "--python-expr",
                          script(LIVE_SAVE), "--", real.path(out)])
    assert saved.returncode == 0, saved.stderr[-3000:]
    session = real.path(real.project / "tests" / "real_blender" / "live_lights_session.py")
    proc = real.rb.gui([real.rb.blender, real.path(out / "live.blend"), "--python", session,
                        "--", real.path(out)], env=real.env(), timeout=900)
    result_path = out / "result.json"
    assert result_path.is_file(), (proc.returncode, proc.stdout[-3000:], proc.stderr[-3000:])
    result = json.loads(result_path.read_text())
    assert result["error"] is None, result["error"]
    assert dict(result["sets"]) == {"start": "Point:POINT|Sun:SUN",
                                    "added": "Point:POINT|Sun:SUN|Sun2:SUN",
                                    "deleted": "Sun:SUN|Sun2:SUN",
                                    "hidden": "Sun:SUN",
                                    "toggled": "Sun:SUN"}, result["sets"]
    passes(real, out / "final")
    scene = json.loads((out / "final" / "scene.json").read_text())
    assert [light["name"] for light in scene["lights"]] == ["Sun"]
    assert scene["lights"][0]["intensity"] == pytest.approx(2.5 / math.pi, rel=1e-7)
