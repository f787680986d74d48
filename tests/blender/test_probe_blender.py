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
scene = export.scene_for_evaluator(depsgraph, scene_bpy)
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
