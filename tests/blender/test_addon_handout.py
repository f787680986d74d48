"""Export Handout from the add-on: the study's scene as a handout (bpy process), then read
back, compared with the study's own export, and graded here (an independent renderer's image
of it passes)."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from addon_harness import run

pytestmark = [pytest.mark.blender]

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def test_export_handout_button(tmp_path):
    result, stdout = run(r'''
        import os, sys
        from phong_study import export
        scene = standard_scene()
        scene.phong_study.output_dir = os.path.join(sys.argv[1], "out")
        study_sphere()
        before = fingerprint()
        first = call(bpy.ops.phong.export_handout)
        second = call(bpy.ops.phong.export_handout)
        after = fingerprint()
        export.export_scene(scene, os.path.join(sys.argv[1], "study", "scene.json"))
        bpy.data.objects["Box"].hide_render = False     # not a study material
        refused = call(bpy.ops.phong.export_handout)
        emit({"first": first, "second": second, "refused": refused,
              "unchanged": before == after})
    ''', tmp_path, args=[str(tmp_path)])
    assert result["first"] == [["FINISHED"], None], result
    assert result["second"] == [["FINISHED"], None]
    assert result["unchanged"]
    assert result["refused"][0] is None and "Box" in result["refused"][1]
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["handout", "handout-2",
                                                     "handout-2-instructor",
                                                     "handout-instructor"]

    import handout_renderer as hr

    from blender_phong import grading, handout
    from blender_phong.evaluate import evaluate
    from blender_phong.scene import Scene

    h = handout.load_handout(out / "handout")
    doc = json.loads((out / "handout" / "scene.json").read_text())
    assert [o["name"] for o in doc["objects"]] == ["Sphere"]
    study = evaluate(Scene.load(tmp_path / "study" / "scene.json"))
    assert np.abs(grading.evaluation_of(h).image - study.image).max() < 1e-12
    assert (out / "handout-instructor" / "reference.exr").is_file()
    image = hr.write(tmp_path / "student.png", hr.render(out / "handout"))
    grade = grading.grade_image(h, image)
    assert grade.verdict == "PASS", grade.summary


def test_handout_of_a_blend(tmp_path):
    """`blender-phong handout SCENE.blend`: the add-on exports the saved study in a Blender
    child; the handout's image is the study's. A .blend whose meshes carry no study material
    is refused in one line naming the object, leaving nothing behind."""
    import subprocess

    from console import console_script

    result, _ = run(r'''
        import os, sys
        from phong_study import export
        scene = standard_scene()
        study_sphere()
        export.export_scene(scene, os.path.join(sys.argv[1], "study", "scene.json"))
        bpy.ops.wm.save_as_mainfile(filepath=os.path.join(sys.argv[1], "study.blend"))
        bpy.data.objects["Box"].hide_render = False
        bpy.ops.wm.save_as_mainfile(filepath=os.path.join(sys.argv[1], "raw.blend"))
        emit({"saved": True})
    ''', tmp_path, args=[str(tmp_path)])
    assert result["saved"]
    proc = subprocess.run([console_script(), "handout", str(tmp_path / "study.blend"), "-o",
                           str(tmp_path / "hw")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr

    from blender_phong import grading, handout
    from blender_phong.evaluate import evaluate
    from blender_phong.scene import Scene

    h = handout.load_handout(tmp_path / "hw")
    study = evaluate(Scene.load(tmp_path / "study" / "scene.json"))
    assert np.abs(grading.evaluation_of(h).image - study.image).max() < 1e-12
    proc = subprocess.run([console_script(), "handout", str(tmp_path / "raw.blend"), "-o",
                           str(tmp_path / "hw2")], capture_output=True, text=True)
    assert proc.returncode == 2 and "Box" in proc.stderr and proc.stderr.count("\n") == 1, \
        proc.stderr
    assert not (tmp_path / "hw2").exists() and not (tmp_path / "hw2-instructor").exists()
