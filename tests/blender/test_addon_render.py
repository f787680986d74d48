"""The render operators end to end: Verify (render, evaluator in a subprocess, result in the
scene) and Render Comparison (three modes side by side, labelled)."""

import pytest
from addon_harness import run

pytestmark = [pytest.mark.blender, pytest.mark.slow]


def test_verify_and_comparison_from_the_operators(tmp_path):
    result, stdout = run(r'''
        import numpy as np, os, sys
        scene = standard_scene()
        scene.render.resolution_x, scene.render.resolution_y = 160, 120
        scene.phong_study.output_dir = os.path.join(sys.argv[1], "out")
        for name in ("Box", "Bare", "Twin2"):
            bpy.data.objects[name].hide_render = True
        select("Sphere", "Twin1")
        call(bpy.ops.phong.apply_study)
        engine_before = scene.render.engine
        res_v = call(bpy.ops.phong.verify)
        st = scene.phong_study
        verify = {"res": res_v, "has": st.has_result, "passed": st.passed,
                  "max": st.max_error, "share": st.within_share, "time": st.render_time,
                  "report": os.path.isfile(st.report_path)}
        modes = [m.phong_study.shading_mode for m in bpy.data.materials
                 if m.phong_study.is_study]
        res_c = call(bpy.ops.phong.render_comparison)
        img = bpy.data.images.load(st.comparison_path)
        w, h = img.size
        px = np.empty(w * h * 4, np.float32)
        img.pixels.foreach_get(px)
        px = px.reshape(h, w, 4)[::-1]
        from phong_study import comparison
        band = comparison.label_height(120)
        label_rows = px[comparison.GAP:comparison.GAP + band, :, :3]
        emit({"verify": verify, "compare": res_c, "size": [w, h],
              "label_bright": int((label_rows > 0.9).any(axis=2).sum()),
              "modes_kept": modes == [m.phong_study.shading_mode for m in bpy.data.materials
                                      if m.phong_study.is_study],
              "engine_kept": scene.render.engine == engine_before})
        call(bpy.ops.phong.restore)
    ''', tmp_path, args=[str(tmp_path)])
    v = result["verify"]
    assert v["res"] == [["FINISHED"], None], v
    assert v["has"] and v["report"] and v["time"] > 0
    assert v["passed"], v
    assert v["max"] <= 1e-4 and v["share"] >= 0.99
    assert result["compare"] == [["FINISHED"], None]
    # Three 160-px tiles with 8-px gaps, one label band above them.
    assert result["size"][0] == 8 + 3 * (160 + 8)
    assert result["label_bright"] > 20  # white label text was drawn
    assert result["modes_kept"] and result["engine_kept"]
    assert "Flat · per triangle" in stdout and "Gouraud · per vertex" in stdout


def test_verify_writes_the_reference_exr_only_when_the_option_is_on(tmp_path):
    result, _ = run(r'''
        import os, sys
        scene = standard_scene()
        scene.render.resolution_x, scene.render.resolution_y = 64, 48
        scene.phong_study.output_dir = os.path.join(sys.argv[1], "out")
        study_sphere()
        st = scene.phong_study
        folders = []
        for on in (False, True):
            st.reference_exr = on
            res = call(bpy.ops.phong.verify)
            folder = os.path.dirname(st.report_path)
            folders.append({"res": res, "passed": st.passed, "files": sorted(os.listdir(folder))})
        emit({"folders": folders})
    ''', tmp_path, args=[str(tmp_path)])
    off, on = result["folders"]
    assert off["res"] == on["res"] == [["FINISHED"], None]
    assert off["passed"] and on["passed"]
    assert off["files"] == ["diff.png", "reference.png", "render.png", "report.json"]
    assert on["files"] == ["diff.png", "reference.exr", "reference.png", "render.png",
                           "report.json"]


def test_verify_names_what_to_install_when_the_evaluator_python_lacks_modules(tmp_path):
    """Verify's child Python without numpy and OpenImageIO (``python -S``: no site-packages):
    one error line naming both and how to install them, no traceback, nothing recorded."""
    import sys
    nosite = tmp_path / "python-without-site"
    nosite.write_text(f'#!/bin/sh\nexec "{sys.executable}" -S "$@"\n')
    nosite.chmod(0o755)
    result, _ = run(r'''
        import os, sys
        os.environ["PHONG_STUDY_EVAL_PYTHON"] = sys.argv[2]
        scene = standard_scene()
        scene.phong_study.output_dir = os.path.join(sys.argv[1], "out")
        study_sphere()
        emit({"verify": call(bpy.ops.phong.verify), "has": scene.phong_study.has_result})
    ''', tmp_path, args=[str(tmp_path), str(nosite)])
    res, error = result["verify"]
    assert res is None and error is not None
    assert "Traceback" not in error and len(error.strip().splitlines()) == 1, error
    assert "numpy and OpenImageIO" in error and "pip install numpy OpenImageIO" in error, error
    assert str(nosite) in error
    assert result["has"] is False
