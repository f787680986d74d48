"""Users' own scenes (docs/scenes.md): every scene of the catalogue (tests/user_scenes.py) rendered
with ``blender-phong render`` either PASSes ``blender-phong verify`` or is refused with its named
reason (exit 2, one line); a combination of render settings toggled on the base scene (hypothesis)
does the same, never a FAIL; and deliberately wrong renders still FAIL.

Every render is a real ``blender-phong render`` child process (bpy wheel), every verdict the real
evaluator. docs/scenes.md has the table of what the study follows, neutralises and refuses.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from console import console_script
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from phong_cli import blender_runner

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import user_scenes  # noqa: E402  -- tests/user_scenes.py, without bpy here

pytestmark = [pytest.mark.blender, pytest.mark.slow]

BUILDER = Path(user_scenes.__file__)


def build(folder, *args):
    proc = blender_runner.run_script(BUILDER, [str(folder), *args], capture=True, timeout=600)
    assert proc.returncode == 0 and "BUILT" in proc.stdout, proc.stderr[-3000:]
    return folder


@pytest.fixture(scope="module")
def blends(tmp_path_factory):
    return build(tmp_path_factory.mktemp("user_scenes"))


@pytest.fixture(scope="module")
def rendered(blends, tmp_path_factory):
    """name → (render's exit code, its stderr, OUT): each catalogue scene rendered once."""
    done = {}
    folder = tmp_path_factory.mktemp("renders")

    def get(name):
        if name not in done:
            out = folder / name
            code, _, err = cli("render", blends / f"{name}.blend", "-o", out)
            done[name] = (code, err, out)
        return done[name]
    return get


def cli(*argv, timeout=600):
    proc = subprocess.run([console_script(), *map(str, argv)], capture_output=True, text=True,
                          timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def render_and_verify(blend, out):
    """(render's exit code, its stderr, verify's exit code, verify's first line)."""
    code, _, err = cli("render", blend, "-o", out)
    if code != 0:
        return code, err, None, None
    vcode, vout, verr = cli("verify", out)
    return code, err, vcode, (vout.splitlines() or [verr])[0]


def one_error_line(stderr):
    assert "Traceback" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("blender-phong: error: "), stderr[-2000:]
    return lines[0]


@pytest.mark.parametrize("name", sorted(user_scenes.EXPECTED))
def test_each_user_scene_passes_or_is_refused_by_name(rendered, name):
    expected = user_scenes.EXPECTED[name]
    code, err, out = rendered(name)
    if expected is None:
        assert code == 0, err[-3000:]
        vcode, vout, verr = cli("verify", out)
        assert vcode == 0 and vout.startswith("PASS"), vout + verr
    else:
        assert code == 2, err[-3000:]
        line = one_error_line(err)
        for fragment in expected:
            assert fragment in line, line
        assert not out.exists()


def _scene(out):
    return json.loads((out / "scene.json").read_text())


def _settings(out):
    return {name: value for name, value, _ in json.loads((out / "render.json").read_text())
            ["settings"]}


def test_the_scene_file_is_what_the_render_shows(rendered):
    """What the scene files hold, scene by scene: the objects Blender draws for the camera."""
    names, outs = {}, {}
    for name in ("excluded_collection", "parent_disabled_for_render", "second_view_layer",
                 "camera_ray_invisible", "holdout_object", "collection_instance",
                 "gn_instances", "particles", "border_crop", "freestyle",
                 "hidden_in_viewport"):
        code, err, outs[name] = rendered(name)
        assert code == 0, err[-2000:]
        names[name] = sorted(o["name"] for o in _scene(outs[name])["objects"])
    # left out: excluded, in a collection whose parent is off for renders, in another layer,
    # invisible to camera rays
    for name in ("excluded_collection", "parent_disabled_for_render", "second_view_layer",
                 "camera_ray_invisible"):
        assert names[name] == ["Sphere"], (name, names[name])
    assert names["hidden_in_viewport"] == ["Box", "Crate", "Sphere"]
    # the holdout is in the scene file, with the all-zero material
    holdout = _scene(outs["holdout_object"])
    assert sorted(o["name"] for o in holdout["objects"]) == ["Mask", "Sphere"]
    zero = [m for m in holdout["materials"] if m["name"].startswith("Holdout")]
    assert len(zero) == 1 and zero[0]["diffuse"] == [0, 0, 0] == zero[0]["ambient"]
    # instances made real, one object each (two collection instances; 3 x 4 grid points)
    assert len([n for n in names["collection_instance"] if n.startswith("Trunk")]) == 2
    assert len([n for n in names["gn_instances"] if n.startswith("Pebble")]) == 1 + 12
    assert len([n for n in names["particles"] if n.startswith("Pebble")]) == 1 + 6
    assert "Emitter" not in names["particles"]  # Show Emitter off for renders
    # the border: 48 x 36 at 0.3-0.81 x 0.17-0.66 is pixels 14..38 x 6..23 (float32, truncated)
    camera = _scene(outs["border_crop"])["camera"]
    assert camera["border"] == [14, 6, 38, 23] and camera["crop_to_border"] is True
    assert _settings(outs["freestyle"])["render.use_freestyle"] is False
    assert _settings(outs["second_view_layer"])["view_layer"] == "ViewLayer"


def test_wrong_renders_still_fail(rendered, tmp_path):
    """The verdict is as strict as before: the scene files of another scene, and a border one
    pixel off, FAIL (exit 1) with the pixels named."""
    import shutil

    copies = {}
    for name in ("several_collections", "excluded_collection", "border"):
        code, err, out = rendered(name)
        assert code == 0, err[-2000:]
        copies[name] = shutil.copytree(out, tmp_path / name)
    one, other = copies["several_collections"], copies["excluded_collection"]
    for suffix in ("json", "npz"):
        (one / f"scene.{suffix}").write_bytes((other / f"scene.{suffix}").read_bytes())
    code, stdout, _ = cli("verify", one)
    assert code == 1 and stdout.startswith("FAIL"), stdout
    border = copies["border"]
    doc = _scene(border)
    doc["camera"]["border"][3] -= 1  # the top row of the border, where it cuts the sphere
    (border / "scene.json").write_text(json.dumps(doc))
    code, stdout, _ = cli("verify", border)
    assert code == 1 and stdout.startswith("FAIL"), stdout


def test_the_ui_renders_a_scene_with_an_excluded_collection(blends, tmp_path):
    """In Blender, the mesh in an excluded collection (which the user cannot select) no longer
    stops Render Study with "shows no Phong Study material"; the render verifies."""
    script = tmp_path / "ui.py"
    script.write_text(f'''
import json, sys
import bpy
import phong_study
bpy.ops.wm.open_mainfile(filepath={str(blends / "excluded_collection.blend")!r})
phong_study.register()
sphere = bpy.data.objects["Sphere"]
bpy.ops.object.select_all(action="DESELECT")
sphere.select_set(True)
bpy.context.view_layer.objects.active = sphere
got = {{"apply": sorted(bpy.ops.phong.apply_study())}}
bpy.context.scene.phong_study.output_dir = {str(tmp_path / "ui_out")!r}
got["render"] = sorted(bpy.ops.phong.render_study())
print("RESULT", json.dumps(got), flush=True)
from phong_study import headless
headless.finish(0)
''')
    proc = blender_runner.run_script(script, [], capture=True, timeout=600)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert lines, proc.stdout[-2000:] + proc.stderr[-3000:]
    got = json.loads(lines[0][len("RESULT "):])
    assert got == {"apply": ["FINISHED"], "render": ["FINISHED"]}, proc.stderr[-3000:]
    code, stdout, _ = cli("verify", tmp_path / "ui_out" / "render")
    assert code == 0 and stdout.startswith("PASS"), stdout


#: Settings toggled together on the base scene by the property test.
_TOGGLES = sorted(user_scenes.TOGGLES)


@settings(max_examples=5, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(keys=st.sets(st.sampled_from(_TOGGLES), min_size=3, max_size=6))
def test_toggled_render_settings_pass_or_are_refused_never_fail(tmp_path_factory, keys):
    folder = tmp_path_factory.mktemp("toggles")
    chosen = {k: user_scenes.TOGGLES[k] for k in sorted(keys)}
    build(folder, "--settings", json.dumps(chosen))
    out = folder / "out"
    code, err, vcode, verdict = render_and_verify(folder / "toggles.blend", out)
    if code == 2:
        one_error_line(err)
        return
    assert code == 0, (chosen, err[-3000:])
    assert vcode == 0 and verdict.startswith("PASS"), (chosen, verdict)
