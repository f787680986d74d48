"""Blender's render border in the evaluator (``camera.border``, docs/scene-format.md): the window
camera projects every point exactly where the full camera does, less the window's offset; a
cropped evaluation is the full frame's pixels in the border; an uncropped one is the full frame
with 0 outside the border. Each is checked against the full-frame evaluation (a second method)."""

import json
from dataclasses import replace

import numpy as np
import pytest

from blender_phong import demo, evaluate, transform
from blender_phong.scene import Camera, Scene, SceneError

POINTS = np.array([[0.0, 0.0, 0.0], [1.3, -0.4, 0.7], [-2.0, 1.1, -0.5], [0.2, 2.5, 1.0]])


def _camera(**kw):
    C = np.eye(4)
    C[:3, 3] = (0.4, -0.3, 9.0)
    base = dict(matrix_world=C, resolution_x=90, resolution_y=50, shift_x=0.07, shift_y=-0.05)
    base.update(kw)
    return Camera(**base)


@pytest.mark.parametrize("kw", [
    {}, {"sensor_fit": "VERTICAL"}, {"sensor_fit": "HORIZONTAL"}, {"type": "ORTHO"},
    {"pixel_aspect_x": 1.7}, {"pixel_aspect_y": 2.3, "sensor_fit": "VERTICAL"},
    {"resolution_x": 40, "resolution_y": 80, "resolution_percentage": 150},
])
@pytest.mark.parametrize("window", [(0, 0, 90, 50), (13, 7, 31, 22), (-3, -3, 96, 56)])
def test_the_window_camera_projects_where_the_full_camera_does(kw, window):
    cam = _camera(**kw)
    w, h = transform.image_size(cam)
    x0, y0, ww, wh = window
    ww, wh = min(ww, w - x0 + 6), min(wh, h - y0 + 6)
    win = evaluate.window_camera(cam, x0, y0, ww, wh)
    assert transform.image_size(win) == (ww, wh)
    full, _ = transform.project(cam, np.eye(4), POINTS)
    part, _ = transform.project(win, np.eye(4), POINTS)
    np.testing.assert_allclose(part[:, :2], full[:, :2] - (x0, y0), atol=1e-9)


def _scene(border, crop, aa=1):
    scene = demo.build("modes", resolution=(64, 40))
    scene.camera = replace(scene.camera, border=border, crop_to_border=crop)
    scene.render.aa_samples = aa
    return scene


@pytest.mark.parametrize("aa", [1, 4])
def test_a_cropped_border_is_the_full_frames_pixels_in_it(aa):
    full = evaluate.evaluate(_scene(None, False, aa))
    x0, y0, x1, y1 = 9, 5, 41, 27
    got = evaluate.evaluate(_scene((x0, y0, x1, y1), True, aa))
    h = full.image.shape[0]
    rows, cols = slice(h - y1, h - y0), slice(x0, x1)
    assert got.image.shape == (y1 - y0, x1 - x0, 3)
    np.testing.assert_allclose(got.image, full.image[rows, cols], atol=1e-9)
    if aa == 1:
        np.testing.assert_array_equal(got.triangle, full.triangle[rows, cols])
        np.testing.assert_array_equal(got.edge, full.edge[rows, cols])


def test_an_uncropped_border_is_zero_outside():
    full = evaluate.evaluate(_scene(None, False))
    x0, y0, x1, y1 = 9, 5, 41, 27
    got = evaluate.evaluate(_scene((x0, y0, x1, y1), False))
    h = full.image.shape[0]
    inside = np.zeros(full.triangle.shape, bool)
    inside[h - y1:h - y0, x0:x1] = True
    assert got.image.shape == full.image.shape
    np.testing.assert_array_equal(got.image[inside], full.image[inside])
    assert not got.image[~inside].any() and not got.coverage[~inside].any()
    assert (got.triangle[~inside] == -1).all()
    assert inside.reshape(-1)[got.candidates.pixel].all()
    assert full.coverage[~inside].any()  # the scene does show something outside the border


def test_the_border_is_validated_and_round_trips(tmp_path):
    with pytest.raises(SceneError, match=r"camera.border: expected 0 <= x0 < x1 <= 64"):
        _scene((10, 0, 70, 20), False)
    with pytest.raises(SceneError, match=r"camera.border\[1\]: expected an integer"):
        _scene((1, 2.5, 3, 4), False)
    with pytest.raises(SceneError, match="crop_to_border: expected true or false"):
        _scene((1, 2, 3, 4), "yes")
    scene = _scene((3, 4, 30, 20), True)
    assert scene.camera.size == (27, 16)
    path = scene.save(tmp_path / "scene.json")
    camera = json.loads(path.read_text())["camera"]
    assert camera["border"] == [3, 4, 30, 20] and camera["crop_to_border"] is True
    assert Scene.load(path).camera.size == (27, 16)
    plain = _scene(None, False).save(tmp_path / "plain.json")
    assert "border" not in json.loads(plain.read_text())["camera"]
