"""The probe's path in Blender (bpy wheel): ray cast → Blender's face → the exported loop
triangle → the formula, checked against the evaluator's image of the same exported scene.

The modal operator needs a window's mouse events (tests/real_blender/test_real_probe.py moves a
real pointer); here the ray is cast through the centres of render pixels from the camera, the
way the operator casts it from the view, and ``phong_study.probe.probe_ray`` is called directly.
"""

import pytest
from addon_harness import run

pytestmark = [pytest.mark.blender]

SCRIPT = r'''
import dataclasses
import numpy as np
from phong_study import export, probe
from blender_phong import evaluate, raster, probe as core

standard_scene()
# a sphere of quads and pole triangles: Blender's faces are not the exported triangles
study_sphere()
before = fingerprint()
scene_bpy = bpy.context.scene
depsgraph = bpy.context.evaluated_depsgraph_get()
scene = export.scene_for_evaluator(depsgraph, scene_bpy, study_only=True)  # as the probe does
evs = {}
for mode in core.MODES:
    s = dataclasses.replace(scene, materials=[dataclasses.replace(m, shading=mode)
                                              for m in scene.materials])
    evs[mode] = evaluate.evaluate(s)
ev = evs["phong"]
geom = core.prepare(scene).geom
w = ev.image.shape[1]
ys, xs = np.nonzero((ev.triangle >= 0) & ~ev.edge)
origin = scene.camera.position
rows = []
probe.STATE.dirty = True
for y, x in list(zip(ys, xs))[::5]:
    t = int(ev.triangle[y, x])
    _, point = raster.hits_at(scene.camera, geom.soup, np.array([t]), np.array([y * w + x]),
                              (0.5, 0.5))
    r = probe.probe_ray(bpy.context, origin, point[0] - origin)
    rows.append({"x": int(x), "y": int(y), "t": t, "got_t": r["hit"]["global_triangle"],
                 "polygon": r["polygon"], "pixel": r["pixel"],
                 "centre": r["pixel_centre"],
                 "at_point": {m: r["modes"][m]["value"] for m in core.MODES},
                 "want": {m: evs[m].image[y, x].tolist() for m in core.MODES}})
exports = probe.STATE.exports
nothing = probe.probe_ray(bpy.context, origin, scene.camera.view_axis)   # away
box = probe.probe_ray(bpy.context, (0.0, -7.0, 0.0), (0.0, 1.0, 0.0))   # hidden from renders
emit({"rows": rows, "exports": exports, "nothing": nothing, "box": box,
      "unchanged": fingerprint() == before,
      "triangles": len(scene.objects[0].triangles),
      "polygons": len(bpy.data.objects["Sphere"].evaluated_get(depsgraph).data.polygons)})
'''


def test_ray_cast_to_formula_matches_the_evaluator(tmp_path):
    result, _ = run(SCRIPT, tmp_path)
    rows = result["rows"]
    assert len(rows) > 30
    # One export for every probe (the cache), and probing changed nothing.
    assert result["exports"] == 1 and result["unchanged"]
    for r in rows:
        assert r["got_t"] == r["t"], r
        assert (r["pixel"]["x"], r["pixel"]["y"]) == (r["x"], r["y"]), r
        for mode, want in r["want"].items():
            # the same float64 formula at the same pixel centre as the evaluator
            assert r["centre"][mode] == pytest.approx(want, abs=1e-9), (mode, r)
            # at Blender's own (float32) hit point: the same colour to float32 precision
            assert r["at_point"][mode] == pytest.approx(want, abs=1e-4), (mode, r)
    assert result["nothing"] is None
    assert "'Box' is not in the study" in result["box"]["miss"]
    # Blender's faces (quads and pole triangles) are not the exported triangles
    assert result["polygons"] < result["triangles"]


RENDER_SCRIPT = r'''
import numpy as np
from phong_study import probe_render, comparison
from phong_study.render import render_study
from blender_phong import evaluate
from blender_phong.scene import Scene

standard_scene()
study_sphere()
out = os.path.join(OUT, "r")
render_study(bpy.context.scene, out, restore=True)
image = bpy.data.images.load(os.path.join(out, "render.exr"))
ev = evaluate.evaluate(Scene.load(os.path.join(out, "scene.json")))
rgb = comparison.load_linear_rgb(os.path.join(out, "render.exr"))
h, w = rgb.shape[:2]
rows = []
ys, xs = np.nonzero(ev.coverage & ~ev.edge)
ey, ex = np.nonzero(ev.edge)
picks = [(int(xs[len(xs) // 2]), int(ys[len(ys) // 2])), (int(xs[len(xs) // 4]),
         int(ys[len(ys) // 4])), (0, 0), (int(ex[len(ex) // 2]), int(ey[len(ey) // 2]))]
for x, y in picks:
    u, v = (x + 0.5) / w, 1.0 - (y + 0.5) / h
    r = probe_render.probe_render_at(bpy.context, image, u, v)
    rows.append({"xy": [x, y], "reading": r, "expected": ev.image[y, x].tolist(),
                 "rendered": rgb[y, x].tolist()})
stranger = bpy.data.images.new("Stranger", 4, 4)
try:
    probe_render.study_folder(stranger)
    refused = None
except ValueError as exc:
    refused = str(exc)
emit({"rows": rows, "refused": refused, "size": [w, h],
      "json": json.loads(bpy.context.window_manager.phong_probe)})
'''


def test_render_probe_reads_a_study_render(tmp_path):
    result, _ = run(RENDER_SCRIPT.replace("OUT", repr(str(tmp_path))), tmp_path)
    for row in result["rows"]:
        r = row["reading"]
        assert [r["pixel"]["x"], r["pixel"]["y"]] == row["xy"]
        assert r["expected"] == pytest.approx(row["expected"], abs=1e-12)
        assert r["rendered"] == pytest.approx(row["rendered"], abs=0)
        # a correct Cycles study render: every pixel within the engine's tolerance
        assert r["within"] and r["error"] <= r["tolerance"], r
        assert r["error"] == pytest.approx(max(abs(a - b) for a, b in zip(
            row["expected"], row["rendered"])), abs=1e-12) or r["matched"] != "nearest hit"
    assert result["rows"][0]["reading"]["hit"]["object"] == "Sphere"
    assert result["rows"][2]["reading"]["matched"] == "background"
    assert "'Stranger' is not in a study render's folder" in result["refused"]
    assert result["json"]["render"] == result["rows"][-1]["reading"]

