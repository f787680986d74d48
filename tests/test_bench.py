"""``blender-phong bench``: the analytic ground truth against closed forms and the transform
chain, the error metrics on hand-made images, and the quick sweep's output for shape and sanity
(error falls with tessellation for flat and Gouraud, Phong beats Gouraud at equal tessellation,
every time is positive)."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import time

import numpy as np
import pytest
from console import console_script

from phong_bench import metrics, plan, plots, report, scenes


def _run_bench(args, timeout):
    return subprocess.run([console_script(), "bench", *args], capture_output=True, text=True,
                          timeout=timeout)


# --- ground truth ------------------------------------------------------------------------------


def test_truth_covers_the_sphere_disc_of_the_closed_form():
    # A sphere of radius r at distance d on the optical axis projects to a disc of radius
    # f · tan(asin(r / d)) pixels, f = lens / sensor_width · W.
    res = 256
    truth = metrics.analytic_sphere(scenes.sphere_scene(0, res))
    cam = scenes.sphere_camera(res)
    f_px = cam.lens / cam.sensor_width * res
    r_px = f_px * math.tan(math.asin(scenes.SPHERE_RADIUS / 5.0))
    assert truth.coverage.sum() == pytest.approx(math.pi * r_px ** 2, rel=0.01)


def test_truth_at_the_sphere_point_facing_the_camera():
    # With an odd resolution the centre pixel's ray is the optical axis: it hits (0, -1, 0)
    # with normal (0, -1, 0) and e = (0, -1, 0); shade it by hand from the formula.
    res = 33
    scene = scenes.sphere_scene(0, res, "phong", 8.0)
    truth = metrics.analytic_sphere(scene)
    mat = scene.materials[0]
    p = np.array([0.0, -1.0, 0.0])
    n = e = np.array([0.0, -1.0, 0.0])
    expected = np.zeros(3)
    for light in scene.lights:
        L = light.direction if light.type == "SUN" else light.position - p
        L = L / np.linalg.norm(L)
        ndl = max(float(n @ L), 0.0)
        R = 2 * ndl * n - L
        spec = max(float(R @ e), 0.0) ** mat.exponent if ndl > 0 else 0.0
        expected += light.radiance * (mat.ambient + mat.diffuse * ndl + mat.specular * spec)
    assert truth.coverage[16, 16]
    assert np.allclose(truth.image[16, 16], expected, atol=1e-12)


def test_truth_is_black_off_the_sphere():
    truth = metrics.analytic_sphere(scenes.sphere_scene(0, 64))
    assert not truth.coverage[0, 0] and np.all(truth.image[~truth.coverage] == 0)


# --- metrics -----------------------------------------------------------------------------------


def test_error_metrics_on_a_hand_made_image():
    ref = np.zeros((2, 2, 3))
    truth = metrics.Truth(image=ref, coverage=np.array([[True, True], [True, False]]), seconds=0)
    img = np.zeros((2, 2, 3))
    img[0, 0] = [0.03, 0.0, 0.0]      # off by more than 1/255
    img[0, 1] = [0.001, 0.0, 0.0]     # within one 8-bit step
    img[1, 1] = [9.0, 9.0, 9.0]       # only the image covers it: not judged
    cov = np.array([[True, True], [False, True]])
    m = metrics.error_metrics(img, cov, truth)
    # judged: (0,0) and (0,1), 6 channel values
    assert m["pixels"] == 2
    assert m["rmse"] == pytest.approx(math.sqrt((0.03 ** 2 + 0.001 ** 2) / 6))
    assert m["max"] == pytest.approx(0.03)
    assert m["share_off"] == pytest.approx(0.5)
    assert m["silhouette_px"] == 2


def test_pareto_front_keeps_only_faster_or_better_points():
    pts = [(1.0, 0.5), (2.0, 0.6), (3.0, 0.1), (0.5, 0.9), (4.0, 0.1)]
    assert plots._front(pts) == [(0.5, 0.9), (1.0, 0.5), (3.0, 0.1)]


def test_lighting_evaluations_by_mode():
    assert metrics.mode_evaluations("flat", 80, 1000) == 80
    assert metrics.mode_evaluations("gouraud", 80, 1000) == 240
    assert metrics.mode_evaluations("phong", 80, 1000) == 1000
    # OSL lights every shading point: once for flat, once per corner for Gouraud
    assert metrics.mode_evaluations("flat", 80, 1000, "osl") == 1000
    assert metrics.mode_evaluations("gouraud", 80, 1000, "osl") == 3000


# --- the command -------------------------------------------------------------------------------


def test_bad_arguments_are_one_line_and_exit_2(tmp_path):
    for args in (["--levels", "9"], ["--configs", "osl/eevee"], ["--resolution", "0"]):
        proc = _run_bench(args + ["-o", str(tmp_path / "x")], timeout=60)
        assert proc.returncode == 2, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1
        assert "Traceback" not in proc.stderr


def test_evaluator_only_sweep_is_sane(tmp_path):
    proc = _run_bench(["--quick", "--no-blender", "-o", str(tmp_path)], timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((tmp_path / "cells.json").read_text())
    assert len(rows) == len(plan.QUICK_LEVELS) * 3 * len(plan.EXPONENTS)
    checks = metrics.sanity(rows, config="evaluator")
    assert all(ok for ok, _ in checks.values()), checks


def _ok_rows(rows, config):
    return [r for r in rows if r["config"] == config]


@pytest.mark.slow
@pytest.mark.blender
def test_quick_bench_shape_and_sanity(tmp_path):
    start = time.perf_counter()
    proc = _run_bench(["--quick", "--no-progress", "-o", str(tmp_path)], timeout=300)
    elapsed = time.perf_counter() - start
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert elapsed < 120, f"--quick took {elapsed:.0f} s, promised under two minutes"

    with open(tmp_path / "cells.csv", newline="") as f:
        table = list(csv.DictReader(f))
    rows = json.loads((tmp_path / "cells.json").read_text())
    per_config = len(plan.QUICK_LEVELS) * 3 * len(plan.EXPONENTS)
    assert len(table) == len(rows) == 2 * per_config       # evaluator + nodes/cycles
    assert {r["config"] for r in rows} == {"evaluator", "nodes/cycles"}
    assert set(report.CSV_FIELDS) <= set(table[0])
    assert not [r for r in rows if r.get("error")]

    blender = _ok_rows(rows, "nodes/cycles")
    for mode in ("flat", "gouraud"):
        for p in plan.EXPONENTS:
            errs = [r["rmse"] for r in sorted(blender, key=lambda r: r["triangles"])
                    if r["mode"] == mode and r["exponent"] == p]
            assert len(errs) == len(plan.QUICK_LEVELS)
            assert all(b < a for a, b in zip(errs, errs[1:])), (mode, p, errs)
    for r in blender:
        if r["mode"] == "phong":
            g = [x for x in blender if x["mode"] == "gouraud" and x["level"] == r["level"]
                 and x["exponent"] == r["exponent"]][0]
            assert r["rmse"] < g["rmse"], (r["level"], r["exponent"])
        for key in ("render_s", "build_s", "sync_s", "first_render_s", "evaluator_s"):
            assert r[key] > 0, (key, r)
        assert len(r["render_runs"]) == plan.QUICK_REPEATS
        assert 0 <= r["share_off"] <= 1 and r["max"] >= r["rmse"] > 0

    summary = json.loads((tmp_path / "summary.json").read_text())
    assert all(v["ok"] for v in summary["sanity"].values()), summary["sanity"]
    extras = summary["extras"]
    assert len(extras["default"]) == len(plan.EXPONENTS)
    for d in extras["default"]:
        assert d["default_render_s"] > 0 and d["study_render_s"] > 0
        assert d["ratio_study_over_default"] == pytest.approx(
            d["study_render_s"] / d["default_render_s"])
    gi = extras["gi"]
    assert gi["gi_render_s"] > 0 and gi["local_render_s"] > 0
    # colour bleeds onto the white surfaces only with bounces
    assert gi["bleeding_gi"] > 2 * gi["bleeding_local"]
    assert "study render / default render" in proc.stdout
    for name in ("table.md", "pareto.png", "error_vs_triangles.png", "time_vs_triangles.png"):
        assert (tmp_path / name).stat().st_size > 0, name


def test_the_bench_is_not_shipped_with_the_extension(tmp_path):
    # tools/build_extension.py packs addon/ and a wheel of blender_phong/: the bench (its
    # Blender worker included) stays in the repository.
    import zipfile

    from tools import build_extension

    zip_path = build_extension.build_extension(tmp_path)
    with zipfile.ZipFile(zip_path) as zf:
        names = zf.namelist()
        wheels = [n for n in names if n.endswith(".whl")]
        assert len(wheels) == 1
        wheel = tmp_path / "core.whl"
        wheel.write_bytes(zf.read(wheels[0]))
    with zipfile.ZipFile(wheel) as zf:
        core = zf.namelist()
    assert "blender_phong/rays.py" in core and "blender_phong/cli.py" in core
    assert "__init__.py" in names and "blender_manifest.toml" in names
    assert [n for n in names + core if "bench" in n] == []
