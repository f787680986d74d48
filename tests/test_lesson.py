"""The numbers of docs/lesson.md's exercise answers and docs/model.md's worked pixel,
recomputed with blender_phong from the numbers those pages give: parsed from the pages, so a
page cannot drift from the evaluator."""

import ast
import math
import re
from pathlib import Path

import numpy as np
import pytest

from blender_phong import lighting, rays, transform
from blender_phong.demo import look_at, trs
from blender_phong.scene import Camera, Light, Material

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _block(page, marker):
    """name → value of the code block after the ``<!-- marker`` comment on ``page``."""
    text = (DOCS / page).read_text(encoding="utf-8")
    start = text.index(f"<!-- {marker}")
    body = text[start:].split("```", 2)[1]
    out = {}
    for line in body.splitlines():
        m = re.match(r"^(.+?)\s+= (\[.*?\]|\(.*?\)|[-\d.e+]+)(\s{2,}.*)?$", line.strip())
        if m:
            value = m[2].replace("(", "[").replace(")", "]")
            out[m[1].strip()] = np.array(ast.literal_eval(value), dtype=np.float64)
    return out


def _assert_shown(got, shown, name):
    """``got`` rounds to the values the page shows: 4 decimals, window coordinates 2."""
    half_step = 0.005 if name == "window" else 0.00005
    np.testing.assert_allclose(got, shown, rtol=0, atol=half_step + 1e-12, err_msg=name)


WORKED = _block("model.md", "worked-pixel")
_ANSWERS = _block("lesson.md", "lesson-answers")
E1, E2, E3 = ({k[3:]: v for k, v in _ANSWERS.items() if k.startswith(f"E{i} ")}
              for i in (1, 2, 3))


def _chain(p):
    M, Ci, P, D = (WORKED[k] for k in ("M", "C⁻¹", "P", "D"))
    world = M @ p
    camera = Ci @ world
    clip = P @ camera
    ndc = clip / clip[3]
    window = D @ ndc
    return {"world": world, "camera": camera, "clip": clip, "NDC": ndc[:3],
            "window": window[:2], "pixel": np.floor(window[:2])}


def _camera():
    """The transform_chain demo's camera as the page describes it, C from the page's C⁻¹."""
    return Camera(matrix_world=np.linalg.inv(WORKED["C⁻¹"]), lens=45.0, sensor_width=36.0,
                  resolution_x=480, resolution_y=360, clip_start=0.1, clip_end=1000.0)


def test_the_pages_P_and_D_are_the_evaluators_for_that_camera():
    cam = _camera()
    np.testing.assert_allclose(transform.P_matrix(cam), WORKED["P"], rtol=0, atol=5e-5)
    np.testing.assert_allclose(transform.D_matrix(cam), WORKED["D"], rtol=0, atol=0)


@pytest.mark.parametrize("where", ["model.md worked pixel", "lesson.md exercise 1"])
def test_the_transform_chain_answers(where):
    shown = {"world": WORKED["world   M p"], "camera": WORKED["camera  C⁻¹ M p"],
             "clip": WORKED["clip    P C⁻¹ M p"], "NDC": WORKED["NDC     ÷ w"],
             "window": WORKED["window  D · NDC"][:2], "pixel": WORKED["pixel"],
             "p": WORKED["p"]} if where.startswith("model") else {**E1, "p": [1, -1, 1, 1]}
    got = _chain(np.asarray(shown["p"], dtype=np.float64))
    for name in ("world", "camera", "clip", "NDC", "window"):
        _assert_shown(got[name], shown[name], name)
    np.testing.assert_array_equal(got["pixel"], shown["pixel"])
    # the evaluator's own projection of the same point agrees to a hundredth of a pixel (the
    # page's matrices are rounded to 4 decimals)
    window, depth = transform.project(_camera(), WORKED["M"], np.asarray(shown["p"][:3]))
    np.testing.assert_allclose(window[:2], shown["window"], rtol=0, atol=0.01)
    assert depth == pytest.approx(-got["camera"][2], abs=1e-3)


def _gouraud_miss():
    corners = np.array([(-2.2, -1.6, 0.0), (2.2, -1.6, 0.0), (0.1, 2.0, 0.0)])
    c = corners.mean(axis=0)
    eye, at = c + np.array([0.0, -2.6, 4.6]), c + np.array([0.0, 2.6, 4.6])
    light = Light(name="Key", type="POINT", matrix_world=trs(tuple(at)), color=[1, 1, 1],
                  intensity=1.0)
    material = Material(name="Slate", ambient=[0.0] * 3, diffuse=[0.0] * 3,
                        specular=[0.8] * 3, exponent=150.0, shading="phong")
    points = np.vstack([corners, c])
    return points, eye, light, material


def test_exercise_2_where_gouraud_misses_the_highlight():
    points, eye, light, material = _gouraud_miss()
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    e = lighting.normalize(eye - points)
    L = lighting.normalize(light.position - points)
    r_e = np.sum((2.0 * np.sum(n * L, axis=1)[:, None] * n - L) * e, axis=1)
    np.testing.assert_allclose(r_e, E2["R·e"], rtol=0, atol=5e-4)
    spec = lighting.shade_material(points, n, e, material, [light]).specular[:, 0]
    np.testing.assert_allclose(spec, E2["specular"], rtol=0.05)
    # Gouraud at the centroid: the corners' colours mixed 1/3 each; Phong: the formula there
    assert spec[:3].mean() == pytest.approx(float(E2["gouraud"]), rel=0.05)
    assert spec[3] == pytest.approx(float(E2["phong"]), abs=5e-4)


def test_exercise_3_the_exponent_from_the_highlights_size():
    p = float(E3["p"])
    # at 10° between R and e the evaluator's specular is half of k_s for the page's p
    theta = math.radians(10.0)
    n = np.array([[0.0, 0.0, 1.0]])
    # the sun (world +Z) straight above n: L = R = n, and e 10° off it
    e = np.array([[math.sin(theta), 0.0, math.cos(theta)]])
    material = Material(name="m", ambient=[0.0] * 3, diffuse=[0.0] * 3, specular=[1.0] * 3,
                        exponent=p, shading="phong")
    sun = Light(name="Sun", type="SUN", matrix_world=np.eye(4), color=[1, 1, 1], intensity=1)
    half = lighting.shade_material(np.zeros((1, 3)), n, e, material, [sun]).specular[0, 0]
    assert half == pytest.approx(0.5, abs=1e-3)      # p as printed, to one decimal
    assert -math.log(2) / math.log(math.cos(theta)) == pytest.approx(p, abs=0.05)
    assert 2 * math.log(2) / theta ** 2 == pytest.approx(float(E3["rule"]), abs=0.05)
    # (b) the arithmetic, and the rule's premise: on the exponent sweep's sphere (exact, lit by
    # the evaluator) the area above k_s/2 scales as 1/p
    assert 64 * 89 / 22 == pytest.approx(float(E3["from areas"]), abs=0.5)
    cam = Camera(matrix_world=look_at((0.05, -4.0, 0.3), (0.0, 0.0, 0.0)), lens=60.0,
                 resolution_x=200, resolution_y=200)
    key = Light(name="Key", type="POINT", matrix_world=trs((2.0, -3.5, 2.5)), color=[1, 1, 1],
                intensity=1.0)
    areas = {}
    for q in (64.0, 256.0):
        spec_only = Material(name="s", ambient=[0.0] * 3, diffuse=[0.0] * 3,
                             specular=[0.45] * 3, exponent=q, shading="phong")
        image, _ = rays.shade_sphere(cam, [key], spec_only)
        areas[q] = int((image[..., 1] > 0.5 * 0.45).sum())
    assert 64 * areas[64.0] / areas[256.0] == pytest.approx(256, rel=0.15)
