"""blender_phong.probe: the formula at one point in all three modes.

Checked against (1) the formula written out by hand for a flat quad under one point light (a
closed form: n = +Z everywhere) and (2) the evaluator's image at the same pixel in every mode.
"""

import dataclasses
import math

import numpy as np
import pytest
from study_scenes import study_scene

from blender_phong import evaluate, probe
from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene

KA, KD, KS, P = (0.05, 0.1, 0.15), (0.7, 0.5, 0.3), (0.6, 0.6, 0.6), 12.0
LIGHT = (0.4, -0.3, 1.2)
CAM = (0.1, 0.2, 3.0)
COLOUR = (1.0, 0.9, 0.8)


def quad_scene(mode="phong", blinn=False):
    """A 2×2 quad in z = 0 (two triangles), camera at CAM looking down −Z, one point light."""
    positions = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    normals = np.tile([0.0, 0.0, 1.0], (2, 3, 1))
    cam = np.eye(4)
    cam[:3, 3] = CAM
    light = np.eye(4)
    light[:3, 3] = LIGHT
    mat = Material(name="M", ambient=KA, diffuse=KD, specular=KS, exponent=P,
                   specular_model="blinn" if blinn else "phong", shading=mode)
    return Scene(camera=Camera(matrix_world=cam, resolution_x=64, resolution_y=48),
                 lights=[Light(matrix_world=light, color=COLOUR)], materials=[mat],
                 objects=[MeshObject(name="Quad", matrix_world=np.eye(4), positions=positions,
                                     triangles=triangles, corner_normals=normals)],
                 render=RenderInfo(engine="evaluator"))


def by_hand(point, blinn=False):
    """c (k_a + k_d max(n·L, 0) + k_s max(R·e, 0)^p) at ``point`` on z = 0, n = +Z, in plain
    Python floats (nothing from blender_phong)."""
    def unit(v):
        s = math.sqrt(sum(x * x for x in v))
        return [x / s for x in v]

    n = [0.0, 0.0, 1.0]
    L = unit([a - b for a, b in zip(LIGHT, point)])
    e = unit([a - b for a, b in zip(CAM, point)])
    ndl = sum(a * b for a, b in zip(n, L))
    if blinn:
        h = unit([a + b for a, b in zip(L, e)])
        base = sum(a * b for a, b in zip(n, h))
    else:
        R = [2 * ndl * a - b for a, b in zip(n, L)]
        base = sum(a * b for a, b in zip(R, e))
    spec = max(base, 0.0) ** P if ndl > 0 else 0.0
    terms = [c * ka for c, ka in zip(COLOUR, KA)], \
        [c * kd * max(ndl, 0.0) for c, kd in zip(COLOUR, KD)], \
        [c * ks * spec for c, ks in zip(COLOUR, KS)]
    return {"ndl": ndl, "base": base, "pow": spec, "terms": terms,
            "sum": [a + d + s for a, d, s in zip(*terms)]}


@pytest.mark.parametrize("blinn", [False, True])
def test_closed_form_quad(blinn):
    prep = probe.prepare(quad_scene(blinn=blinn))
    bary = np.array([0.2, 0.5, 0.3])
    got = probe.at_point(prep, "Quad", 0, bary=bary)
    corners = [[-1, -1, 0], [1, -1, 0], [1, 1, 0]]
    point = [sum(b * c[i] for b, c in zip(bary, corners)) for i in range(3)]
    assert got["hit"]["point"] == pytest.approx(point, abs=1e-12)
    want = by_hand(point, blinn)
    li = got["modes"]["phong"]["points"][0]["lights"][0]
    assert li["n_dot_L"] == pytest.approx(want["ndl"], abs=1e-9)
    assert li["R_dot_e" if not blinn else "n_dot_H"] == pytest.approx(want["base"], abs=1e-9)
    assert li["specular_power"] == pytest.approx(want["pow"], abs=1e-9)
    for name, term in zip(("ambient", "diffuse", "specular"), want["terms"]):
        assert li[name] == pytest.approx(term, abs=1e-9)
    assert got["modes"]["phong"]["value"] == pytest.approx(want["sum"], abs=1e-9)
    centroid = [sum(c[i] for c in corners) / 3 for i in range(3)]
    assert got["modes"]["flat"]["value"] == pytest.approx(by_hand(centroid, blinn)["sum"],
                                                          abs=1e-9)
    mix = [sum(b * by_hand(c, blinn)["sum"][ch] for b, c in zip(bary, corners))
           for ch in range(3)]
    assert got["modes"]["gouraud"]["value"] == pytest.approx(mix, abs=1e-9)
    assert got["modes"]["gouraud"]["weights"] == pytest.approx(list(bary), abs=1e-15)
    for k, c in enumerate(corners):
        assert got["modes"]["gouraud"]["points"][k]["sum"] == pytest.approx(
            by_hand(c, blinn)["sum"], abs=1e-9)


def test_world_point_is_located():
    prep = probe.prepare(quad_scene())
    point = np.array([-0.5, 0.6, 0.0])          # in triangle 1 (0, 2, 3): y > x
    t, bary = probe.locate(prep, "Quad", point, triangles=[0])
    assert t == 1
    got = probe.at_point(prep, "Quad", t, point=point)
    assert got["hit"]["point"] == pytest.approx(point.tolist(), abs=1e-12)
    assert got["modes"]["phong"]["value"] == pytest.approx(by_hand(point)["sum"], abs=1e-9)
    assert bary.sum() == pytest.approx(1.0)


def test_pixel_of_and_back():
    prep = probe.prepare(quad_scene())
    got = probe.at_pixel(prep, 20, 30, "Quad", 0)
    px = got["pixel"]
    assert (px["x"], px["y"]) == (20, 30)
    assert px["window"] == pytest.approx([20.5, 48 - 30 - 0.5], abs=1e-9)


@pytest.mark.parametrize("scene_of", [quad_scene, lambda mode: _sphere(mode)],
                         ids=["quad", "sphere"])
def test_matches_the_evaluators_image_in_every_mode(scene_of):
    """At every 7th covered pixel, the probe at that pixel's centre on the evaluator's triangle
    gives the evaluator's colour in each mode (the evaluator rasterises the whole image; the
    probe looks at one point)."""
    prep = probe.prepare(scene_of("phong"))
    evs = {mode: evaluate.evaluate(scene_of(mode)) for mode in probe.MODES}
    ev = evs["phong"]
    ys, xs = np.nonzero(ev.triangle >= 0)
    assert len(ys) > 100
    checked = 0
    for y, x in list(zip(ys, xs))[::7]:
        t = int(ev.triangle[y, x])
        o = int(ev.object[y, x])
        local = t - int(ev.offsets[o])
        got = probe.at_pixel(prep, int(x), int(y), o, local)
        assert got["hit"]["global_triangle"] == t
        for mode in probe.MODES:
            assert got["modes"][mode]["value"] == pytest.approx(
                evs[mode].image[y, x].tolist(), abs=1e-9), (mode, x, y)
        checked += 1
    assert checked > 15


def _sphere(mode):
    scene = study_scene(48, 36)
    scene.materials = [dataclasses.replace(scene.materials[0], shading=mode)]
    return scene


def test_gouraud_miss_reason():
    """A large triangle with the light's mirror point in its middle: Phong sees the highlight,
    Gouraud's three corners do not, and the reason says so."""
    scene = quad_scene()
    light = np.eye(4)
    light[:3, 3] = (0.3, -0.2, 3.0)                # R·e = 1 near (0.2, -0.1): inside triangle 0
    scene.lights = [Light(matrix_world=light)]
    scene.materials = [dataclasses.replace(scene.materials[0], exponent=80.0)]
    prep = probe.prepare(scene)
    t, bary = probe.locate(prep, "Quad", [0.2, -0.1, 0.0])
    got = probe.at_point(prep, "Quad", t, bary=bary)
    m = got["modes"]
    assert np.mean(m["phong"]["value"]) > np.mean(m["gouraud"]["value"]) + 0.1
    assert got["reason"].startswith("a highlight between the corners")
    lines = probe.table_lines(got, wrap=1000)
    assert lines[-1] == got["reason"]
    wrapped = probe.table_lines(got)
    assert max(map(len, wrapped[-4:])) <= 64 and " ".join(wrapped).endswith(got["reason"])
    assert any(line.startswith("flat (") and "phong (" in line for line in lines)
    assert lines[2] == "phong: at the point, with the interpolated normal renormalised"
    gouraud = probe.table_lines(got, "gouraud")
    assert sum(line.startswith("corner ") for line in gouraud) == 3


def test_bad_input():
    prep = probe.prepare(quad_scene())
    with pytest.raises(ValueError, match="no object 'Nope'"):
        probe.at_point(prep, "Nope", 0, bary=[1, 0, 0])
    with pytest.raises(ValueError, match="triangle 5 outside"):
        probe.at_point(prep, "Quad", 5, bary=[1, 0, 0])
    with pytest.raises(ValueError, match="outside the 64x48"):
        probe.at_pixel(prep, 64, 0, "Quad", 0)


def test_render_pixel_reads_the_verdict():
    """A render equal to the evaluator's image except for two pixels: one off by 0.01 (beyond
    the tolerance), one holding the colour of an edge-band candidate (within, matched by it)."""
    from blender_phong import compare
    scene = _sphere("phong")
    ev = evaluate.evaluate(scene)
    render = ev.image.copy()
    ys, xs = np.nonzero(ev.coverage & ~ev.edge)
    y0, x0 = int(ys[len(ys) // 2]), int(xs[len(xs) // 2])
    render[y0, x0] += 0.01
    cand = ev.candidates
    band = np.flatnonzero((cand.kind == evaluate.BAND)
                          & (np.abs(cand.image - ev.image.reshape(-1, 3)[cand.pixel])
                             .max(axis=1) > 1e-3))
    r = int(band[0])
    y1, x1 = divmod(int(cand.pixel[r]), ev.image.shape[1])
    render[y1, x1] = cand.image[r]
    judged = probe.judge_render(scene, render, tolerance=1e-4)
    got = probe.render_pixel(judged, x0, y0)
    assert got["error"] == pytest.approx(0.01, abs=1e-12) and not got["within"]
    assert got["matched"] == "nearest hit" and got["hit"]["object"] == "Sphere"
    assert got["expected"] == pytest.approx(ev.image[y0, x0].tolist(), abs=0)
    assert got["rendered"] == pytest.approx(render[y0, x0].tolist(), abs=0)
    band_px = probe.render_pixel(judged, x1, y1)
    assert band_px["within"] and band_px["matched"] == "edge band"
    assert band_px["error_to_nearest"] > 1e-3 and band_px["error"] <= 1e-12
    ok = probe.render_pixel(judged, 0, 0)
    assert ok["matched"] == "background" and ok["error"] == 0.0
    # the same verdict as compare's over the whole image: exactly one pixel beyond
    metrics = compare.compare(render, ev, 1e-4)
    assert metrics.counts()[0] == 1
    assert any("BEYOND" in line for line in probe.render_lines(got))


def test_heat_map_pixels_map_to_the_render():
    """pixel_at: the render itself 1:1; the heat-map k times enlarged with the colour bar on
    the right (outside the render: None); checked by hand."""
    assert probe.pixel_at((64, 48), (64, 48), 0.5 / 64, 1 - 0.5 / 48) == (0, 0)
    assert probe.pixel_at((64, 48), (64, 48), 63.5 / 64, 0.5 / 48) == (63, 47)
    # 5 times enlarged (240 = 5 x 48), colour bar from x = 320 on
    assert probe.pixel_at((400, 240), (64, 48), 12.0 / 400, 1 - 7.0 / 240) == (2, 1)
    assert probe.pixel_at((400, 240), (64, 48), 330.0 / 400, 0.5) is None
    assert probe.pixel_at((0, 0), (64, 48), 0.5, 0.5) == (32, 24)
    assert probe.pixel_at((64, 48), (64, 48), 1.2, 0.5) is None
