"""Bad input through the CLI: ``blender-phong render SCENE.blend`` on a .blend saved with the bad
condition gives one stderr line ``blender-phong: error: ...`` naming the thing and what to do,
exit 2, no traceback, nothing written, and the .blend (and its library) byte-for-byte and
mtime unchanged. Inputs that are not errors (no lights, an empty, a bare path, a GPU device)
render and verify. The table of every bad input is docs/bad-input.md.

The .blend files are built once per module by one bpy script; every render is a real
``blender-phong render`` child process (bpy wheel), every verify the real evaluator.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from console import console_script

from phong_cli import blender_runner

pytestmark = [pytest.mark.blender, pytest.mark.slow]

#: Builds every .blend in sys.argv[1]. Each scene: camera, one point light, a smooth sphere with
#: the user's own Principled material "Clay", 64x48 pixels (small: verify judges every pixel,
#: edges included); then one bad condition.
BUILD = r'''
import math, os, sys
import bpy
import phong_study

out = sys.argv[1]


def base(light=True):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 64, 48
    scene.render.resolution_percentage = 100
    bpy.ops.mesh.primitive_uv_sphere_add(segments=12, ring_count=6, radius=1.0)
    sphere = bpy.context.object
    sphere.name = "Sphere"
    for p in sphere.data.polygons:
        p.use_smooth = True
    clay = bpy.data.materials.new("Clay")
    if clay.node_tree is None:
        clay.use_nodes = True
    clay.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (
        0.8, 0.35, 0.2, 1.0)
    sphere.data.materials.append(clay)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -6.0, 0.0)
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)
    scene.camera = cam
    if light:
        add_light("Lamp", "POINT", (2.0, -3.0, 3.0))
    return scene


def add_light(name, kind, location):
    ob = bpy.data.objects.new(name, bpy.data.lights.new(name, kind))
    ob.location = location
    bpy.context.scene.collection.objects.link(ob)
    return ob


def save(name):
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, name + ".blend"))


def study_with(key, value):
    """The study applied to Sphere, then a value set from Python past the property's limits."""
    if not hasattr(bpy.types.Material, "phong_study"):
        phong_study.register()
    bpy.context.view_layer.update()
    bpy.ops.object.select_all(action="DESELECT")
    sphere = bpy.data.objects["Sphere"]
    sphere.select_set(True)
    bpy.context.view_layer.objects.active = sphere
    assert bpy.ops.phong.apply_study() == {"FINISHED"}
    bpy.data.materials["Clay · Phong Study"].phong_study[key] = value


base(); save("good")
s = base(); bpy.data.objects["Sphere"].location.x = 0.6; save("moved")
s = base(); bpy.data.objects.remove(bpy.data.objects["Camera"]); save("no_camera")
base(light=False); save("no_lights")
s = base()
s.collection.objects.link(bpy.data.objects.new("Empty", None))
path = bpy.data.curves.new("PathData", "CURVE")
path.splines.new("BEZIER").bezier_points.add(1)
s.collection.objects.link(bpy.data.objects.new("Path", path))
save("empty_and_path")
s = base()
text = bpy.data.objects.new("Label", bpy.data.curves.new("LabelData", "FONT"))
text.location = (0.0, 0.0, -1.5)
s.collection.objects.link(text)
save("text")
s = base()
tube = bpy.data.curves.new("TubeData", "CURVE")
tube.bevel_depth = 0.1
tube.splines.new("POLY").points.add(1)
tube.splines[0].points[1].co = (1.0, 0.0, 0.0, 1.0)
s.collection.objects.link(bpy.data.objects.new("Tube", tube))
save("bevelled_curve")
s = base()
wire = bpy.data.meshes.new("WireMesh")
wire.from_pydata([(0, 0, 0), (1, 0, 0)], [(0, 1)], [])
s.collection.objects.link(bpy.data.objects.new("Wire", wire))
save("no_faces")
s = base(); add_light("Panel", "AREA", (0.0, -2.0, 3.0)); save("area_light")
s = base(); add_light("Beam", "SPOT", (0.0, -2.0, 3.0)); save("spot_light")
base(); study_with("diffuse", (-1.0, 0.0, 0.0)); save("negative_diffuse")
base(); study_with("specular", (0.5, float("nan"), 0.5)); save("nan_specular")
base(); study_with("exponent", float("nan")); save("nan_exponent")
base(); study_with("ambient", (0.0, -0.25, 0.0)); save("negative_ambient")
s = base()
s.cycles.device = "GPU"
save("gpu_device")
# A mesh linked from a library file (the library is written first, next to the scene).
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_cube_add(size=1.0)
bpy.context.object.name = "LibCube"
lib_path = os.path.join(out, "lib.blend")
bpy.data.libraries.write(lib_path, {bpy.data.objects["LibCube"], bpy.data.objects["LibCube"].data})
s = base()
with bpy.data.libraries.load(lib_path, link=True) as (src, dst):
    dst.objects = ["LibCube"]
s.collection.objects.link(dst.objects[0])
save("linked")
# docs/bad-input.md, "Round two": refused before the render, not after it.
s = base(); s.camera = bpy.data.objects.new("Marker", None)
s.collection.objects.link(s.camera); save("camera_empty")
s = base(); s.camera.data.type = "PANO"; save("camera_pano")
s = base(); s.camera.scale = (0.0, 1.0, 1.0); save("camera_zero_scale")
s = base(); bpy.data.objects["Sphere"].scale = (1.0, 0.0, 1.0); save("mesh_zero_scale")
s = base(); bpy.data.objects["Lamp"].scale = (0.0, 0.0, 0.0); save("light_zero_scale")
s = base(); bpy.data.objects["Sphere"].data.vertices[3].co = (float("nan"), 0.0, 0.0)
save("nan_vertex")
s = base(); lamp = bpy.data.objects["Lamp"]
if not hasattr(bpy.types.Light, "phong_study"):
    phong_study.register()
lamp.data.phong_study.use_attenuation = True
lamp.data.phong_study.attenuation = (0.0, 1.0, 0.0); save("attenuation_kc_zero")
from phong_study.livelinks import set_study_intensity
# c_l's scale 1e38: Power × 2^Exposure / 4π², past float32 only with Exposure at its top (32)
s = base(); bpy.data.objects["Lamp"].data.exposure = 32.0
set_study_intensity(bpy.data.objects["Lamp"].data, 1e38)
bpy.data.objects["Lamp"].data.color = (1.0, 1.0, 10.0); save("huge_intensity")
s = base(); set_study_intensity(bpy.data.objects["Lamp"].data, 1e5); save("eevee_overflow")
s = base()
text = bpy.data.objects.new("Two\nLines", bpy.data.curves.new("LabelData", "FONT"))
s.collection.objects.link(text); save("newline_name")
phong_study.unregister()
print("BUILT", flush=True)
from phong_study import headless
headless.finish(0)
'''


@pytest.fixture(scope="module")
def blends(tmp_path_factory):
    folder = tmp_path_factory.mktemp("blends")
    script = folder / "build.py"
    script.write_text(BUILD)
    proc = blender_runner.run_script(script, [str(folder)], capture=True, timeout=600)
    assert proc.returncode == 0 and "BUILT" in proc.stdout, proc.stderr[-3000:]
    return folder


def cli(*argv, timeout=600):
    proc = subprocess.run([console_script(), *map(str, argv)], capture_output=True, text=True,
                          timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def file_state(path):
    """(sha256 of the bytes, mtime in ns) of a file: what "left exactly as it was" means."""
    path = Path(path)
    return hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_mtime_ns


def assert_one_error_line(code, stderr, *fragments):
    assert code == 2, stderr
    assert "Traceback" not in stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("blender-phong: error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def render_refused(blends, tmp_path, name, *fragments, extra=()):
    """Render ``name``.blend, expect the refusal; check nothing was written or changed."""
    blend = blends / f"{name}.blend"
    watched = [blend] + ([blends / "lib.blend"] if name == "linked" else [])
    before = [file_state(p) for p in watched]
    out = tmp_path / "out"
    code, _, err = cli("render", blend, "-o", out, *extra)
    line = assert_one_error_line(code, err, *fragments)
    assert [file_state(p) for p in watched] == before
    assert not (out / "render.exr").exists() and not (out / "scene.json").exists()
    # nothing at all: the output folder is made only once nothing is refused
    assert not out.exists()
    return line


# --- refused: one line, exit 2, the file untouched ---------------------------------------------

REFUSED = {
    "no_camera": ("Scene 'Scene' has no active camera", "add a camera and make it active"),
    "text": ("'Label' is a text object that renders", "Object › Convert › Mesh",
             "disable it in renders"),
    "bevelled_curve": ("'Tube' is a curve object that renders", "Object › Convert › Mesh"),
    "no_faces": ("Mesh 'Wire' has no faces", "fill it with faces", "disable it in renders"),
    "area_light": ("Unsupported light 'Panel' (area)", "change its type or disable it"),
    # spot cones are evaluated by blender_phong but not built into study materials
    "spot_light": ("Unsupported light 'Beam' (spot)", "point and sun lights only"),
    "negative_diffuse": ("Material 'Clay · Phong Study' has diffuse (-1, 0, 0)",
                         "finite value ≥ 0"),
    "nan_specular": ("Material 'Clay · Phong Study' has specular (0.5, nan, 0.5)",
                     "finite value ≥ 0"),
    "nan_exponent": ("Material 'Clay · Phong Study' has exponent nan", "finite value ≥ 0"),
    "negative_ambient": ("Material 'Clay · Phong Study' has ambient (0, -0.25, 0)",),
    "linked": ("'LibCube' is linked from library", "Make Local"),
    # before "Round two" (docs/bad-input.md) each was refused only after the render, or not at all
    "camera_empty": ("The scene's camera 'Marker' is an empty object, not a camera",
                     "make a camera active"),
    "camera_pano": ("Camera 'Camera' is panoramic", "perspective and orthographic"),
    "camera_zero_scale": ("Camera 'Camera' has a zero scale",),
    "mesh_zero_scale": ("Mesh 'Sphere' has a zero scale", "non-zero scale"),
    "light_zero_scale": ("Light 'Lamp' has a zero scale",),
    "nan_vertex": ("Mesh 'Sphere' has vertex 3 at (nan, 0.0, 0.0)", "finite position"),
    # modifiers' render levels and collection instances are followed now
    # (docs/scenes.md#the-scenes-content; tests/blender/test_user_scenes.py renders and
    # verifies them)
    "attenuation_kc_zero": ("Light 'Lamp' has attenuation k_c, k_l, k_q = (0, 1, 0)",
                            "k_c > 0"),
    # colour 10 × intensity 1e38 × (k_a + k_d + k_s = 0.05 + 0.8 + 0.5)
    "huge_intensity": ("can reach 1.35e+39", "a Cycles render (float32)"),
    "newline_name": ("'Two\\nLines' is a text object that renders",),
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_render_refuses_the_bad_blend_and_leaves_it_as_it_was(blends, tmp_path, name):
    render_refused(blends, tmp_path, name, *REFUSED[name])


def test_eevee_half_float_film_bounds_the_formula(blends, tmp_path):
    # intensity 1e5: fine in Cycles' float32, past EEVEE's half float (65504)
    render_refused(blends, tmp_path, "eevee_overflow", "can reach 1.35e+05",
                   "EEVEE's half-float film", extra=("--engine", "eevee"))


def test_osl_with_eevee_is_refused_before_blender_starts(blends, tmp_path):
    render_refused(blends, tmp_path, "good", "osl backend runs in Cycles only",
                   extra=("--backend", "osl", "--engine", "eevee"))


def test_unwritable_output_folder(blends, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    blend = blends / "good.blend"
    before = file_state(blend)
    for target, fragment in ((blocker, "is a file, not a folder"),
                             (blocker / "sub", "cannot create the output folder")):
        code, _, err = cli("render", blend, "-o", target)
        assert_one_error_line(code, err, "a_file", fragment)
    assert blocker.read_text() == "x"
    assert file_state(blend) == before


# --- not errors: the render goes ahead ----------------------------------------------------------

def render_ok(blends, tmp_path, name, *extra):
    blend = blends / f"{name}.blend"
    before = file_state(blend)
    out = tmp_path / name
    code, stdout, err = cli("render", blend, "-o", out, *extra)
    assert code == 0, err[-3000:]
    assert "Traceback" not in err
    assert file_state(blend) == before
    return out, stdout, err


def test_no_lights_warns_and_renders_black(blends, tmp_path):
    from blender_phong import imageio

    out, _, err = render_ok(blends, tmp_path, "no_lights")
    warnings = [ln for ln in err.splitlines() if ln.startswith("warning: ")]
    assert warnings == ["warning: Scene 'Scene' has no point or sun light: the render is "
                        "black (the formula sums over lights, ambient included)"]
    # Σ over no lights is 0: ambient is per light in the lecture's formula, so black everywhere.
    render = imageio.read_render(out / "render.exr")
    assert np.all(render.rgb == 0.0)
    code, stdout, err = cli("verify", out)
    assert code == 0, stdout + err


def test_an_empty_and_a_bare_path_are_skipped_and_the_render_verifies(blends, tmp_path):
    # Neither draws anything, so leaving them out of the study loses nothing: the evaluator,
    # which never sees them, agrees with the render.
    out, stdout, _ = render_ok(blends, tmp_path, "empty_and_path")
    assert "1 object(s)" in stdout
    names = [o["name"] for o in json.loads((out / "scene.json").read_text())["objects"]]
    assert names == ["Sphere"]
    code, stdout, err = cli("verify", out)
    assert code == 0, stdout + err


def test_gpu_device_with_osl_renders_on_the_cpu(blends, tmp_path):
    # The scene asks for GPU compute; the study render sets cycles.device = CPU (where Cycles
    # runs OSL and shades reproducibly) and says so in render.json; the .blend keeps its GPU.
    out, _, _ = render_ok(blends, tmp_path, "gpu_device", "--backend", "osl")
    settings = {name: value for name, value, _why in
                json.loads((out / "render.json").read_text())["settings"]}
    assert settings["cycles.device"] == "CPU"
    # The combined image matches the formula. (The OSL backend's AOVs currently come out zero,
    # a builder matter reported separately, so this checks the combined image only.)
    code, stdout, err = cli("verify", out, "--json")
    doc = json.loads(stdout.strip().splitlines()[-1])
    assert doc["nonfinite"] == 0 and doc["share_within"] == 1.0, doc
    assert doc["max_abs"] <= doc["tolerance"], doc


# --- scene files that do not belong to the render -----------------------------------------------

def test_scene_files_from_another_render(blends, tmp_path):
    good, _, _ = render_ok(blends, tmp_path, "good")
    moved, _, _ = render_ok(blends, tmp_path, "moved")
    small = tmp_path / "small"
    # (--samples is passed through to the headless child, which takes the CLI's spelling.)
    code, _, err = cli("render", blends / "good.blend", "-o", small, "--resolution", "32", "24",
                       "--samples", "1")
    assert code == 0, err[-3000:]
    # Same size, other content: the pixels disagree, verify fails (exit 1), report written.
    swapped = tmp_path / "swapped"
    shutil.copytree(good, swapped)
    for name in ("scene.json", "scene.npz"):
        shutil.copy(moved / name, swapped / name)
    code, stdout, err = cli("verify", swapped)
    assert code == 1, stdout + err
    assert stdout.startswith("FAIL")
    assert (swapped / "verify" / "report.json").is_file()
    # Another size: refused as bad input before evaluating.
    for name in ("scene.json", "scene.npz"):
        shutil.copy(small / name, swapped / name)
    code, _, err = cli("verify", swapped)
    assert_one_error_line(code, err, "64x48", "32x24", "do not belong together")


def test_a_resolution_too_large_for_memory_is_refused_before_allocating(blends, tmp_path):
    from blender_phong.limits import BYTES_PER_PIXEL, MEMORY_CAP

    out, _, _ = render_ok(blends, tmp_path, "good")
    # Anti-aliased, the evaluation holds whole sample passes (BYTES_PER_PIXEL and 16 float64
    # RGB arrays a pixel): a side whose square needs 4x the fixed cap is refused, whatever
    # the machine has free.
    side = math.isqrt(4 * MEMORY_CAP // (BYTES_PER_PIXEL + 16 * 24)) + 1
    doc = json.loads((out / "scene.json").read_text())
    doc["camera"]["resolution_x"] = doc["camera"]["resolution_y"] = side
    doc["render"]["aa_samples"] = 4
    (out / "scene.json").write_text(json.dumps(doc))
    code, _, err = cli("evaluate", out / "scene.json", "-o", tmp_path / "ref.exr", timeout=120)
    assert_one_error_line(code, err, f"{side}x{side}", "needs about", "GiB", "MEMORY_CAP")
    assert not (tmp_path / "ref.exr").exists()
    # verify refuses on loading the scene, before it reads render.exr
    code, _, err = cli("verify", out, timeout=120)
    assert_one_error_line(code, err, f"{side}x{side}", "needs about", "GiB", "MEMORY_CAP")


# --- no stray files: refused, failed and interrupted renders leave nothing behind --------------

def test_a_corrupt_blend_is_one_line_without_blenders_own_prefix(tmp_path):
    bad = tmp_path / "broken.blend"
    bad.write_bytes(b"BLENDER-v404" + bytes(range(256)) * 4)
    code, _, err = cli("render", bad, "-o", tmp_path / "out")
    line = assert_one_error_line(code, err, "broken.blend")
    assert "Error:" not in line  # bpy.ops reports start with "Error: "; said once is enough
    assert not (tmp_path / "out").exists()


def _private_tmp(tmp_path):
    """An environment whose system temp folder is a fresh, empty folder of the test's own, so
    what a render leaves in the temp folder can be seen (the machine's /tmp is shared)."""
    import os

    folder = tmp_path / "system-tmp"
    folder.mkdir()
    return {**os.environ, "TMPDIR": str(folder)}, folder


@pytest.mark.parametrize("name", ["good", "no_camera"])
def test_a_render_leaves_nothing_in_the_temp_folder(blends, tmp_path, name):
    # Blender makes a session folder blender_* (and its render buffers) in the temp folder; a
    # bpy process that skips its exit handlers would leave it there, every time.
    env, tmp = _private_tmp(tmp_path)
    proc = subprocess.run([console_script(), "render", str(blends / f"{name}.blend"), "-o",
                           str(tmp_path / "out")], capture_output=True, text=True, env=env,
                          timeout=600)
    assert proc.returncode == (0 if name == "good" else 2), proc.stderr
    assert list(tmp.iterdir()) == []
    if name == "good":
        # blender.log: Blender's own log, kept out of the terminal (--verbose shows it instead)
        assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
            "blender.log", "render.exr", "render.json", "scene.json", "scene.npz"]


def test_an_interrupted_render_leaves_nothing_behind(blends, tmp_path):
    import os
    import signal
    import time

    env, tmp = _private_tmp(tmp_path)
    out = tmp_path / "out"
    # large enough that the render is still running when the signal comes
    proc = subprocess.Popen([console_script(), "render", str(blends / "good.blend"), "-o",
                             str(out), "--resolution", "1600", "1200", "--samples", "64"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while not list(out.glob(".phong_study-partial-*")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C in a terminal
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 2, err  # a signal: exit 2, not 130
    assert err.strip().splitlines()[-1].startswith("blender-phong: error: stopped by SIGINT"), err
    assert not out.exists()  # it did not exist before: nothing of the render is left
    assert list(tmp.iterdir()) == []


def test_an_interrupted_render_keeps_the_earlier_study(blends, tmp_path):
    # A study already in the folder stays as it was until a new one is complete.
    import os
    import signal
    import time

    out, _, _ = render_ok(blends, tmp_path, "good")
    before = {p.name: file_state(p) for p in out.iterdir()}
    proc = subprocess.Popen([console_script(), "render", str(blends / "good.blend"), "-o",
                             str(out), "--resolution", "1600", "1200", "--samples", "64"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while not list(out.glob(".phong_study-partial-*")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    proc.communicate(timeout=300)
    assert proc.returncode == 2
    assert {p.name: file_state(p) for p in out.iterdir()} == before
