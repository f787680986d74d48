"""Blender's own light controls drive the study (docs/gui.md#the-lights-c_l-blenders-own-controls),
in the real Blender's GUI with real input (gui_light_session.py drives it): Power typed into the
Light properties and Color reset there change the light's data, the study's picture changes by
exactly what the formula says, and Verify still PASSes. Pictures go to
out/test/real-blender/gui-light/.

The closed form: with one light, every term of Σ_l c_l (k_d (n·L) + k_s (R·e)^p + k_a) is a
multiple of c_l = Color × Power / 4π² (a point light), so each pixel's channel scales by
(P1 C1) / (P0 C0) and nothing else moves. It is derived from the formula alone, not from the
add-on's code; Verify judges the new picture against the evaluator (blender_phong) on its own.
"""

import json
import math
import shutil

import numpy as np
import pytest
from conftest import ARTEFACTS

from blender_phong.imageio import read_render
from blender_phong.tolerances import CYCLES_MAX_ABS

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]

ADDON = "bl_ext.user_default.phong_study"
#: The light before the person changes it: c_l = (1, 0.8, 0.6) × 0.5.
POWER_BEFORE = 0.5 * 4 * math.pi ** 2
COLOR_BEFORE = (1.0, 0.8, 0.6)
#: What the session types (gui_light_session.NEW_POWER) and what Backspace gives (the default).
POWER_AFTER = 50.0
COLOR_AFTER = (1.0, 1.0, 1.0)

#: Blender's default scene, the cube replaced by a smooth UV sphere with the study applied; its
#: own point light, "Light", lights it.
BUILD = r"""
import importlib, os, sys
import bpy
out = sys.argv[sys.argv.index("--") + 1]
ps = lambda name: importlib.import_module("%(addon)s." + name)
scene = bpy.context.scene
bpy.data.objects.remove(bpy.data.objects["Cube"])
bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, radius=1.0)
sphere = bpy.context.object
sphere.name = "Sphere"
bpy.ops.object.shade_smooth()
light = bpy.data.objects["Light"]
light.data.energy = %(power)r
light.data.color = %(color)r
scene.render.engine = "CYCLES"
scene.render.resolution_x, scene.render.resolution_y = 160, 120
scene.render.resolution_percentage = 100
ps("study").apply_study([sphere], scene)
ps("render_settings").configure_study_render(scene, "CYCLES", 1)
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "light.blend"))
"""


@pytest.fixture(scope="module")
def light(real):
    out = real.folder("gui-light")
    built = real.blender(["--background", "--python-exit-code", "1", "--python-expr",
                          BUILD % {"addon": ADDON, "power": POWER_BEFORE,
                                   "color": COLOR_BEFORE}, "--", real.path(out)])
    assert built.returncode == 0, built.stderr[-3000:]
    session = real.path(real.project / "tests" / "real_blender" / "gui_light_session.py")
    proc = real.rb.gui([real.rb.blender, real.path(out / "light.blend"), "--python", session,
                        "--", real.path(out)], env=real.env(), timeout=900)
    pictures = ARTEFACTS / "gui-light"
    if pictures.exists():
        shutil.rmtree(pictures)
    pictures.mkdir(parents=True)
    (pictures / "blender.log").write_text(proc.stdout + "\n--- stderr ---\n" + proc.stderr)
    result_path = out / "result.json"
    assert result_path.is_file(), (proc.returncode, proc.stdout[-3000:], proc.stderr[-3000:])
    result = json.loads(result_path.read_text())
    for name in result["shots"]:
        shutil.copy(out / name, pictures / name)
    shutil.copy(result_path, pictures / "result.json")
    result["_dir"], result["_proc"], result["_real"] = out, proc, real
    return result


def test_the_session_ran_to_its_end(light):
    assert light["problems"] == [], light["problems"]
    assert "Traceback" not in light["_proc"].stdout + light["_proc"].stderr, (
        light["_proc"].stderr[-3000:])
    assert light["phong_tab"] == "Phong"
    assert light["active_after_click"] == "Light"  # the click in the viewport selected it
    assert light["properties_context"] == "DATA"   # the Object Data tab: the light's


def test_the_typed_power_and_the_reset_color_are_the_lights(light):
    before, after = light["light_before"], light["light_after"]
    assert before["type"] == "POINT" and before["exposure"] == 0.0
    assert before["energy"] == pytest.approx(POWER_BEFORE, rel=1e-6)
    assert before["color"] == pytest.approx(COLOR_BEFORE, rel=1e-6)
    assert light["light_after_power"]["energy"] == POWER_AFTER
    assert after["energy"] == POWER_AFTER and after["color"] == list(COLOR_AFTER), after


def test_the_picture_scales_by_the_new_c_l(light):
    """Each pixel's channel times (P1 C1) / (P0 C0), the formula's closed form; the sphere's
    pixels are most of the picture's and each one changed."""
    for name in ("before", "after"):
        assert light["renders"][name]["kind"] == "Render Study", light["renders"]
    before = read_render(light["_dir"] / "before.exr").rgb.astype(np.float64)
    after = read_render(light["_dir"] / "after.exr").rgb.astype(np.float64)
    ratio = (POWER_AFTER * np.array(COLOR_AFTER)) / (POWER_BEFORE * np.array(COLOR_BEFORE))
    lit = before.max(axis=2) > 0
    assert lit.sum() > 1000, lit.sum()  # the sphere: 1218 pixels of the 160 × 120
    assert np.all(before[~lit] == after[~lit])  # the background is no light's
    expected = before * ratio
    # float32 renders: each value good to CYCLES_MAX_ABS of the formula, before and after.
    error = np.abs(after - expected)
    assert error.max() <= CYCLES_MAX_ABS * (1 + ratio.max()), error.max()
    assert np.all(np.abs(after - before)[lit].max(axis=1) > 10 * CYCLES_MAX_ABS)


def test_verify_still_passes(light):
    verify = light["verify"]
    assert verify["kind"] == "Verify" and verify["passed"], verify
    assert verify["summary"].startswith("PASS"), verify
    report = light["_real"].rb.host(verify["report"])
    assert json.loads(report.read_text())["passed"] is True
    # The scene file the evaluator judged the render against: the folder Verify rendered into.
    scene = json.loads((report.parent.parent / "scene.json").read_text())
    (lamp,) = scene["lights"]
    assert lamp["intensity"] == pytest.approx(POWER_AFTER / (4 * math.pi ** 2), rel=1e-7)
    assert lamp["color"] == pytest.approx(COLOR_AFTER)
