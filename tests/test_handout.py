"""The handout: its scene.json keys as docs/handout-format.md lists them, matrices checked
against hand-computed values, the round trip (the grader judges what the students read), the
instructor's folder kept apart, refusals; and one pixel's trace (explain)."""

import json

import numpy as np
import pytest

from blender_phong import demo, handout
from blender_phong.evaluate import evaluate
from blender_phong.explain import explain_pixel
from blender_phong.handout import HandoutError
from blender_phong.submission import evaluation_of

SIZE = (96, 54)


@pytest.fixture(scope="module", params=demo.NAMES)
def written(request, tmp_path_factory):
    scene = demo.build(request.param, SIZE)
    folder = tmp_path_factory.mktemp(request.param) / "hw"
    handout.write_handout(scene, folder)
    return scene, folder


def test_scene_json_keys_to_the_letter(written):
    _, folder = written
    doc = json.loads((folder / "scene.json").read_text())
    assert list(doc) == ["format", "version", "image", "background", "camera", "lights",
                         "model", "objects"]
    assert doc["format"] == "phong-study-handout" and doc["version"] == 1
    assert doc["image"] == {"width": SIZE[0], "height": SIZE[1]}
    assert set(doc["camera"]) == {"C", "P", "D", "position"}
    assert doc["model"]["ambient"] == "per_light" and doc["model"]["specular"] == "phong"
    for light in doc["lights"]:
        assert light["type"] in ("point", "directional")
        assert set(light) == {"type", "color", "position" if light["type"] == "point"
                              else "direction"}
    for ob in doc["objects"]:
        assert set(ob) == {"name", "mesh", "M", "shading", "flat_point", "material"}
        assert set(ob["material"]) == {"ka", "kd", "ks", "p"}
        assert ob["flat_point"] in ("centroid", "first_vertex")
        assert (folder / ob["mesh"]).is_file()
        assert np.array(ob["M"]).shape == (4, 4)


def test_matrices_by_hand(written):
    """D maps NDC (−1, −1) to (0, 0) and (1, 1) to (W, H); the camera position goes to the
    camera-space origin; P sends a point on the near plane's centre line to z_ndc = −1."""
    scene, folder = written
    doc = json.loads((folder / "scene.json").read_text())
    C, P, D = (np.array(doc["camera"][k]) for k in "CPD")
    W, H = SIZE
    assert D @ [-1, -1, -1, 1] == pytest.approx([0, 0, 0, 1])
    assert D @ [1, 1, 1, 1] == pytest.approx([W, H, 1, 1])
    assert np.linalg.inv(C) @ [*doc["camera"]["position"], 1] == pytest.approx([0, 0, 0, 1])
    near = scene.camera.clip_start
    clip = P @ [0, 0, -near, 1]
    assert clip[2] / clip[3] == pytest.approx(-1.0)
    # the image centre's ray is the camera's −z axis (no lens shift in the demos)
    centre = D @ (P @ [0, 0, -2.0, 1] / (P @ [0, 0, -2.0, 1])[3])
    assert centre[:2] == pytest.approx([W / 2, H / 2])


def test_round_trip_is_the_same_image(written):
    scene, folder = written
    h = handout.load_handout(folder)
    a, b = evaluate(scene), evaluation_of(h)
    assert np.abs(a.image - b.image).max() < 1e-12
    assert (a.coverage == b.coverage).all()


def test_instructor_folder_apart(written):
    _, folder = written
    inst = folder.parent / "hw-instructor"
    assert {p.name for p in inst.iterdir()} >= {"reference.exr", "reference.png",
                                                "reference.pfm", "reference-linear.png"}
    assert not any("reference" in p.name for p in folder.rglob("*"))
    text = (folder / "README.md").read_text()
    for phrase in ("(M⁻¹)ᵀ", "renormalise", "n·L ≤ 0", "bottom row first", "top** row",
                   f"(i + 0.5, {SIZE[1]} − j − 0.5)"):
        assert phrase in text


def test_flat_first_vertex_round_trip(tmp_path):
    """A provoking-corner flat material becomes flat_point first_vertex with that corner first
    in the OBJ, and the handout's image is the study's."""
    scene = demo.build("modes", SIZE)
    scene.materials[0].flat_at = "provoking"
    handout.write_handout(scene, tmp_path / "hw", reference=False)
    doc = json.loads((tmp_path / "hw" / "scene.json").read_text())
    assert doc["objects"][0]["flat_point"] == "first_vertex"
    h = handout.load_handout(tmp_path / "hw")
    assert np.abs(evaluate(scene).image - evaluation_of(h).image).max() < 1e-12


def test_refusals(tmp_path):
    scene = demo.build("modes", SIZE)
    scene.lights[0].attenuation = np.array([1.0, 0.1, 0.0])
    with pytest.raises(HandoutError, match="attenuation"):
        handout.write_handout(scene, tmp_path / "a")
    scene = demo.build("modes", SIZE)
    scene.materials[1].specular_model = "blinn"
    with pytest.raises(HandoutError, match="Phong and the Blinn"):
        handout.write_handout(scene, tmp_path / "b")


@pytest.mark.parametrize("edit,match", [
    (lambda d: d.update(format="x"), "format"),
    (lambda d: d.update(extra=1), "unknown key"),
    (lambda d: d["camera"]["D"][0].__setitem__(0, 1.0), "camera.D"),
    (lambda d: d["camera"]["P"][0].__setitem__(1, 0.3), "camera.P"),
    (lambda d: d["objects"][0].__setitem__("shading", "toon"), "shading"),
    (lambda d: d["objects"][0].__setitem__("mesh", "../x.obj"), "mesh"),
])
def test_bad_handouts_are_refused(tmp_path, edit, match):
    handout.write_handout(demo.build("modes", SIZE), tmp_path / "hw", reference=False)
    path = tmp_path / "hw" / "scene.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(HandoutError, match=match):
        handout.load_handout(tmp_path / "hw")


def test_explain_sums_to_the_evaluation(written):
    """Every pixel's trace: the per-light terms of its shading points, weighted, sum to the
    evaluator's colour; x is the column, y the row from the top."""
    _, folder = written
    h = handout.load_handout(folder)
    ev = evaluation_of(h)
    ys, xs = np.nonzero(ev.coverage)
    for k in range(0, len(ys), max(1, len(ys) // 40)):
        x, y = int(xs[k]), int(ys[k])
        t = explain_pixel(h, x, y)
        assert t["pixel"] == {"x": x, "y": y}
        assert t["window"] == {"x": x + 0.5, "y": SIZE[1] - y - 0.5}
        assert np.allclose(t["expected"], ev.image[y, x], atol=0)
        total = sum(np.sum([li["sum"] for li in sp["lights"]], axis=0) * sp["weight"]
                    for sp in t["shading_points"])
        assert np.allclose(total, ev.image[y, x], atol=1e-12)
        json.dumps(t, allow_nan=False)
    bg = np.argwhere(~ev.coverage)[0]
    t = explain_pixel(h, int(bg[1]), int(bg[0]))
    assert t["hit"] is None and t["expected"] == list(map(float, h.scene.render.background))
