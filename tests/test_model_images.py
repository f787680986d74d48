"""tools/model_images.py, the pictures of docs/model.md: its switchable formula and pipeline are
a second implementation of the model, so with every switch right they must give the
evaluator's pixels; with one switch wrong the picture must show a difference."""

import re
from pathlib import Path

import numpy as np
import pytest

from blender_phong import lighting
from blender_phong.evaluate import evaluate
from blender_phong.imageio import srgb_encode
from tools import model_images

ROOT = Path(__file__).resolve().parents[1]
SCENES = model_images.scenes()


def test_formula_with_every_switch_right_is_the_evaluators():
    rng = np.random.default_rng(7)
    points = rng.uniform(-2, 2, (500, 3))
    n = lighting.normalize(rng.normal(size=(500, 3)))
    e = lighting.normalize(rng.normal(size=(500, 3)))
    for name, (scene, _) in SCENES.items():
        material = scene.materials[0]
        got = model_images.formula(points, n, e, material, scene.lights)
        want = lighting.shade_material(points, n, e, material, scene.lights)
        for term in ("ambient", "diffuse", "specular"):
            np.testing.assert_allclose(getattr(got, term), getattr(want, term), rtol=0,
                                       atol=1e-12, err_msg=f"{name}: {term}")


@pytest.mark.parametrize("name", list(SCENES))
def test_the_right_tile_is_the_evaluators_image(name):
    scene, _ = SCENES[name]
    ev = evaluate(scene)
    mine = model_images.render(scene)
    inside = ev.coverage & ~ev.edge
    assert inside.sum() > 1000
    np.testing.assert_allclose(mine[inside], ev.image[inside], rtol=0, atol=1e-9)
    # and the background (no object) is black in both
    assert not mine[~ev.coverage].any()


@pytest.mark.parametrize("name", list(SCENES))
def test_the_wrong_tile_shows_the_mistake(name):
    scene, wrong = SCENES[name]
    right = srgb_encode(model_images.render(scene))
    bad = model_images.picture(scene, wrong)[:, right.shape[1] + model_images.GAP:]
    # at least 2 % of the tile is off by more than 8 steps of an 8-bit display
    off = np.abs(bad - right).max(axis=-1) > 8 / 255
    assert off.mean() > 0.02, f"{name}: {off.mean():.3%} of the pixels differ"


def test_every_picture_is_in_the_model_page_and_on_disk():
    text = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    shown = set(re.findall(r"img/model/([\w-]+)\.png", text))
    assert shown == set(SCENES)
    for name in SCENES:
        assert (ROOT / "docs" / "img" / "model" / f"{name}.png").is_file()
