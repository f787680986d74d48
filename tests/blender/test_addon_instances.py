"""Instances in the add-on's own path (issue 16): Apply Study on an instancer applies the study
to the objects it instances, and Render Study / Verify / Render Comparison render and judge the
instanced picture (each instance an object of its own for the render, the scene put back
after), as ``blender-phong render`` does on its copy of the file (tests/blender/
test_user_scenes.py renders the same catalogue scenes through the CLI)."""

import sys
from pathlib import Path

import pytest
from addon_harness import run

from phong_cli import blender_runner

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import user_scenes  # noqa: E402  -- tests/user_scenes.py, without bpy here

pytestmark = [pytest.mark.blender, pytest.mark.slow]

#: catalogue scene → the objects a user selects before Apply Study (the instancers among them)
SELECTIONS = {"collection_instance": ("Sphere", "Grove0"),
              "gn_instances": ("Sphere", "Grid"),
              "particles": ("Sphere", "Emitter")}


@pytest.fixture(scope="module")
def blends(tmp_path_factory):
    folder = tmp_path_factory.mktemp("instance_scenes")
    proc = blender_runner.run_script(Path(user_scenes.__file__),
                                     [str(folder), *SELECTIONS], capture=True, timeout=600)
    assert proc.returncode == 0 and "BUILT" in proc.stdout, proc.stderr[-3000:]
    return folder


BODY = r'''
    import os, sys
    blend, out, names = sys.argv[1], sys.argv[2], sys.argv[3].split(",")
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.phong_study.output_dir = out

    def state():
        """What a render must leave as it was: objects, their instancing and visibility."""
        return {ob.name: [ob.instance_type, ob.hide_render, ob.visible_camera,
                          [m.show_render for m in ob.modifiers], ob.select_get()]
                for ob in bpy.data.objects}

    refused_before = call(bpy.ops.phong.verify)
    select(*names)
    applied = call(bpy.ops.phong.apply_study)
    studied = sorted(ob.name for ob in bpy.data.objects if ob.phong_study.applied)
    # edited after Apply: each edit rebuilds the material for every object that shows it, the
    # instanced ones (not in the scene themselves) included, or the render would not verify
    for m in bpy.data.materials:
        if m.phong_study.is_study:
            m.phong_study.diffuse = (0.3, 0.6, 0.9)
            m.phong_study.shading_mode = "GOURAUD"
    before = state()
    rendered = call(bpy.ops.phong.render_study)
    after_render = state()
    verified = call(bpy.ops.phong.verify)
    st = scene.phong_study
    result = {"refused_before": refused_before, "applied": applied, "studied": studied,
              "rendered": rendered, "render_kept": after_render == before,
              "verified": verified, "passed": st.passed, "max": st.max_error,
              "summary": st.summary if hasattr(st, "summary") else "",
              "verify_kept": state() == before,
              "objects": sorted(bpy.data.objects.keys())}
    import json
    with open(os.path.join(out, "verify", "scene.json")) as f:
        result["exported"] = len(json.load(f)["objects"])
    result["comparison"] = call(bpy.ops.phong.render_comparison)
    result["comparison_kept"] = state() == before
    select(*names)
    result["restored"] = call(bpy.ops.phong.restore)
    result["left_applied"] = [ob.name for ob in bpy.data.objects if ob.phong_study.applied]
    emit(result)
'''


@pytest.mark.parametrize("name,studied,exported", [
    ("collection_instance", ["Sphere", "Trunk"], 3),   # the sphere and two instances of Trunk
    ("gn_instances", ["Pebble", "Sphere"], 14),  # + Pebble itself, 12 instances of it
    ("particles", ["Emitter", "Pebble", "Sphere"], 8),  # + Pebble itself, 6 particles
])
def test_instances_apply_render_verify_through_the_operators(blends, tmp_path, name, studied,
                                                              exported):
    result, stdout = run(BODY, tmp_path, args=[str(blends / f"{name}.blend"),
                                                str(tmp_path / "out"),
                                                ",".join(SELECTIONS[name])])
    # before Apply: refused by name (the instanced mesh has no study), nothing rendered
    assert result["refused_before"][0] is None, result
    assert result["applied"] == [["FINISHED"], None], result
    assert result["studied"] == studied
    assert result["rendered"] == [["FINISHED"], None], stdout[-3000:]
    assert result["verified"] == [["FINISHED"], None], stdout[-3000:]
    assert result["passed"], (result, stdout[-3000:])
    assert result["max"] <= 1e-4
    assert result["exported"] == exported
    assert result["comparison"] == [["FINISHED"], None], stdout[-3000:]
    # each render put the scene back: no copy left, instancing and flags as they were
    assert result["render_kept"] and result["verify_kept"] and result["comparison_kept"]
    assert not any("#" in n for n in result["objects"]), result["objects"]
    assert result["restored"] == [["FINISHED"], None] and result["left_applied"] == []
