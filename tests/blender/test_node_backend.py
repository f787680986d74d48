"""The node backend in real Blender, against numbers computed here by hand.

Each test runs ``node_cases.py`` in a bpy process (render + export), then reads the EXR in this
process (PyPI OpenImageIO; never in the bpy process). Expected colours are closed forms written
out below, not the evaluator; the last tests add the evaluator's whole-image check.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from blender_phong.tolerances import CYCLES_MAX_ABS, EEVEE_MAX_ABS
from phong_cli import blender_runner

CASES = Path(__file__).with_name("node_cases.py")
MODES = ("PHONG", "FLAT", "GOURAUD")

pytestmark = [pytest.mark.slow, pytest.mark.blender]


def run_case(case, mode, engine, out_dir):
    proc = blender_runner.run_script(CASES, [case, mode, engine, str(out_dir)], capture=True,
                                     timeout=600)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("PHONG_RESULT ")]
    assert proc.returncode == 0 and lines, proc.stderr[-3000:] + proc.stdout[-3000:]
    return json.loads(lines[-1][len("PHONG_RESULT "):])


def read(path):
    from blender_phong.imageio import read_render

    img = read_render(path)
    return img.rgb.astype(np.float64), {k: v.astype(np.float64) for k, v in img.aovs.items()}


def tol(engine):
    return EEVEE_MAX_ABS if engine == "EEVEE" else CYCLES_MAX_ABS


@pytest.mark.parametrize("mode", MODES)
def test_sun_over_plane_is_the_closed_form_everywhere(tmp_path, mode):
    res = run_case("sun_plane", mode, "CYCLES", tmp_path)
    rgb, aovs = read(res["first"]["render"])
    # Sun rotated X 30° then Z 40°: L = Rz Rx (0,0,1) = (sin30 sin40, −sin30 cos40, cos30).
    # On the plane n = e = (0,0,1), so n·L = cos30 and R = 2(n·L)n − L gives R·e = cos30.
    c = np.array([1.0, 0.8, 0.6]) * 1.5
    cos30 = math.cos(math.radians(30.0))
    ambient = c * [0.1, 0.05, 0.0]
    diffuse = c * [0.5, 0.6, 0.7] * cos30
    specular = c * [0.3, 0.3, 0.4] * cos30 ** 4
    assert rgb.shape == (8, 8, 3)
    np.testing.assert_allclose(aovs["ambient"], np.broadcast_to(ambient, rgb.shape), atol=1e-6)
    np.testing.assert_allclose(aovs["diffuse"], np.broadcast_to(diffuse, rgb.shape), atol=1e-5)
    np.testing.assert_allclose(aovs["specular"], np.broadcast_to(specular, rgb.shape),
                               atol=1e-5)
    np.testing.assert_allclose(rgb, np.broadcast_to(ambient + diffuse + specular, rgb.shape),
                               atol=1e-5)
    info = json.loads(Path(res["first"]["info"]).read_text())
    settings = {name: value for name, value, _ in info["settings"]}
    assert settings["cycles.samples"] == 1 and settings["cycles.use_denoising"] is False
    assert settings["cycles.filter_width"] == pytest.approx(0.01)


def _point_light_expected(x, light, k_a, k_d, k_s, p, att):
    """The formula by hand on the plane z = 0 at (x, 0, 0), n = e = +Z, one point light."""
    d_vec = np.array(light) - np.array([x, 0.0, 0.0])
    d = np.linalg.norm(d_vec)
    L = d_vec / d
    ndl = L[2]
    R = 2 * ndl * np.array([0.0, 0.0, 1.0]) - L
    w = 1.0 / (att[0] + att[1] * d + att[2] * d * d)
    return w * (np.array(k_a) + np.array(k_d) * max(ndl, 0.0)
                + np.array(k_s) * max(R[2], 0.0) ** p)


def test_point_light_follows_the_light_live_with_attenuation(tmp_path):
    res = run_case("point_plane", "PHONG", "CYCLES", tmp_path)
    k = dict(k_a=(0.1, 0.1, 0.1), k_d=(0.6, 0.5, 0.4), k_s=(0.2, 0.3, 0.4), p=8.0,
             att=(1.0, 0.5, 0.25))
    rgb, _ = read(res["first"]["render"])
    # Under the light (d = 2): 1/(1 + 0.5·2 + 0.25·4) = 1/3 of k_a + k_d + k_s.
    np.testing.assert_allclose(rgb[4, 4], (np.array([0.9, 0.9, 0.9])) / 3.0, atol=1e-5)
    # Pixel centres are at x = (i + 0.5)·2/9 − 1 (columns left to right, row 4 is y = 0).
    xs = (np.arange(9) + 0.5) * 2.0 / 9.0 - 1.0
    for i in (0, 2, 6, 8):
        np.testing.assert_allclose(rgb[4, i], _point_light_expected(xs[i], (0, 0, 2), **k),
                                   atol=1e-5)
    moved, _ = read(res["moved"]["render"])
    for i in range(9):
        np.testing.assert_allclose(moved[4, i], _point_light_expected(xs[i], (0.5, 0, 1), **k),
                                   atol=1e-5)


def test_flat_triangle_is_one_constant_the_formula_at_its_centroid(tmp_path):
    res = run_case("triangle", "FLAT", "CYCLES", tmp_path)
    rgb, _ = read(res["first"]["render"])
    M = np.array(res["matrix_world"])
    p = np.array([(-0.8, -0.6, 0.0), (0.9, -0.4, 0.1), (0.1, 0.9, -0.2)])
    world = p @ M[:3, :3].T + M[:3, 3]
    centroid = world.mean(axis=0)
    # docs/scene-format.md: n_f = normalise((M⁻¹)ᵀ ((p1 − p0) × (p2 − p0))), object space.
    n = np.linalg.inv(M[:3, :3]).T @ np.cross(p[1] - p[0], p[2] - p[0])
    n /= np.linalg.norm(n)
    L = np.array([0.7, -0.5, 1.6]) - centroid
    L /= np.linalg.norm(L)
    e = np.array(res["camera"]) - centroid
    e /= np.linalg.norm(e)
    c = np.array([0.9, 1.0, 0.8])
    ndl = n @ L
    R = 2 * ndl * n - L
    expected = c * (0.05 + np.array([0.7, 0.4, 0.3]) * max(ndl, 0)
                    + 0.5 * max(R @ e, 0) ** 6 * (ndl > 0))
    covered = rgb.sum(axis=2) > 0
    assert covered.sum() > 100  # the triangle covers a good part of the 48×32 image
    np.testing.assert_allclose(rgb[covered], np.broadcast_to(expected, rgb[covered].shape),
                               atol=1e-5)


def _evaluate_and_compare(out_dir, engine):
    from blender_phong import compare, evaluate
    from blender_phong.imageio import read_render
    from blender_phong.scene import Scene

    scene = Scene.load(out_dir / "scene.json")
    evaluation = evaluate.evaluate(scene)
    render = read_render(out_dir / "render.exr")
    return compare.compare(render.rgb, evaluation, tol(engine), aovs=render.aovs)


def _run_demo(out_dir, mode, engine):
    proc = blender_runner.run_module(
        "phong_study.headless",
        ["--demo", "sphere", "--mode", mode.lower(), "--engine", engine.lower(),
         "-o", str(out_dir)], capture=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]


@pytest.mark.parametrize("engine,mode", [("CYCLES", m) for m in MODES] + [("EEVEE", "PHONG")])
def test_demo_scene_matches_the_evaluator(tmp_path, engine, mode):
    _run_demo(tmp_path, mode, engine)
    metrics = _evaluate_and_compare(tmp_path, engine)
    assert metrics.max_abs <= tol(engine), metrics
    assert metrics.passed(), metrics.summary()
    assert not metrics.unwritten_aovs        # the node backend writes every AOV
    for name, m in metrics.aovs.items():
        assert m.max_abs <= tol(engine), (name, m)


@pytest.mark.parametrize("mode", MODES)
def test_zero_specular_leaves_its_nodes_out(tmp_path, mode):
    res = run_case("structure", mode, "CYCLES", tmp_path)
    assert "POWER" not in res["ops"] and "REFLECT" not in res["vops"]
    assert res["aovs"] == ["ambient", "diffuse", "specular"]  # the AOV stays, written black
    assert res["modifier"]
    if mode == "PHONG":
        assert res["groups"] == 2  # one light block per light
        # point: location 3 + colour 3 + intensity 1; sun: rotation 3 + colour 3 + intensity 1
        assert res["drivers"] == 14
        # the float32 corner normals (Cycles 5.x keeps its own N at reduced precision)
        assert res["stored"] == ["phong_study_normal"]
        assert res["attributes"] == ["phong_study_normal"]
    else:
        assert res["groups"] == 0
        names = [f"phong_study_{mode.lower()}_{t}" for t in ("ambient", "diffuse")]
        assert res["stored"] == names
        assert res["attributes"] == names


def test_three_modes_on_one_object_each_face_its_own_material(tmp_path):
    """Flat, Gouraud and per-pixel materials on one object: each face lit with its own
    material's coefficients and mode; editing one material keeps the others right, and a
    value-only edit (k_d, k_s, p) sets sockets: the same nodes render the new values."""
    res = run_case("mixed", "FLAT", "CYCLES", tmp_path)
    assert res["stored"] == sorted(
        [f"phong_study_flat_{t}" for t in ("ambient", "diffuse", "specular")]
        + [f"phong_study_gouraud_{t}" for t in ("ambient", "diffuse", "specular")]
        + ["phong_study_normal"])
    from blender_phong.scene import Scene

    # k_d and p edits set socket values: the same nodes (names and pointers) before and after
    assert res["nodes_after"] == res["nodes_before"]
    # k_s = 0 drops the specular term: that material is rebuilt
    assert res["nodes_rebuilt"] != res["nodes_after"]
    for key in ("first", "edited", "rebuilt"):
        out = Path(res[key]["render"]).parent
        scene = Scene.load(out / "scene.json")
        assert [m.shading for m in scene.materials] == ["flat", "gouraud", "phong"]
        expected_kd = [0.7, 0.2, 0.2] if key == "first" else [0.9, 0.6, 0.1]
        assert np.allclose(scene.materials[0].diffuse, expected_kd)
        expected_p = [12.0, 12.0, 12.0] if key == "first" else [12.0, 3.5, 40.0]
        assert [m.exponent for m in scene.materials] == expected_p
        metrics = _evaluate_and_compare(out, "CYCLES")
        assert metrics.max_abs <= CYCLES_MAX_ABS, (key, metrics)
        assert metrics.passed(), (key, metrics.summary())


def test_headless_bad_input_is_one_line_and_exit_2(tmp_path):
    proc = blender_runner.run_module("phong_study.headless",
                                     [str(tmp_path / "missing.blend"), "-o", str(tmp_path)],
                                     capture=True, timeout=300)
    assert proc.returncode == 2
    errors = [ln for ln in proc.stderr.splitlines() if "missing.blend: no such .blend file" in ln]
    assert len(errors) == 1
    assert "Traceback" not in proc.stderr
