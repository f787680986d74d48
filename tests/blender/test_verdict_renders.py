"""The verdict rule (docs/verdict.md) in real Blender: correct study renders pass at every size
users pick, and wrong ones
fail with the right reason.

The scenes (tests/verdict_scenes.py) are the ones that make edge pixels plentiful: a low-poly
torus, dense meshes with sub-pixel triangles, slivers, overlapping objects, objects cut by the
frame, and a grid whose edges run through every pixel centre. Each is rendered by the add-on
(tests/blender/verdict_runner.py, one Blender process per engine) and verified on the scene
files the add-on exported, with the engine's tolerance (Cycles 1e-4, EEVEE 2e-3) and nothing
excused. The matrix keeps CI time in mind: every size from 32×24 to 1920×1080 for the Cycles
node variants, a spread of sizes for OSL and EEVEE, and anti-aliased renders on both engines.
On a failure the render, the reference and the heat-map are written beside the render
(``verify/``), and the summary line says which rule failed where.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np
import pytest
import verdict_scenes

from blender_phong import compare, imageio
from blender_phong.evaluate import evaluate
from blender_phong.scene import Scene
from phong_cli import blender_runner

pytestmark = [pytest.mark.slow, pytest.mark.blender]

RUNNER = Path(__file__).resolve().parent / "verdict_runner.py"
OUT = Path(__file__).resolve().parents[2] / "out" / "test" / \
    f"verdict_{platform.python_version_tuple()[0]}{platform.python_version_tuple()[1]}"

ALL_SIZES = [(32, 24), (64, 48), (160, 120), (320, 240), (640, 480), (1280, 720), (1920, 1080)]
#: The grid has one vertex per 2 pixels: 1M triangles at 1080p is a benchmark, not a test.
GRID_SIZES = [(32, 24), (64, 48), (160, 120), (320, 240)]
MODES = verdict_scenes.MODES


def _jobs():
    """(engine, backend, scene, size, mode, aa_samples) for every render."""
    jobs = []
    for name in verdict_scenes.NAMES:
        sizes = GRID_SIZES if name == "grid" else ALL_SIZES
        for size in sizes:
            jobs += [("cycles", "nodes", name, size, m, 1) for m in MODES]
        for size in ((32, 24), (320, 240)):
            jobs += [("cycles", "osl", name, size, m, 1) for m in MODES]
        for size in ((32, 24), (160, 120)):
            jobs += [("eevee", "nodes", name, size, m, 1) for m in MODES]
    for name in ("torus", "overlap"):
        jobs += [("cycles", "nodes", name, (160, 120), m, 16) for m in ("flat", "phong")]
        jobs.append(("eevee", "nodes", name, (160, 120), "phong", 16))
    return jobs


def _key(job):
    engine, backend, name, (w, h), mode, aa = job
    return f"{name}-{w}x{h}-{engine}-{backend}-{mode}" + (f"-aa{aa}" if aa > 1 else "")


_DONE = {}


def _render_all(engine):
    """Render every job of ``engine`` in one Blender process (once per run); returns
    key → manifest entry."""
    if engine in _DONE:
        return _DONE[engine]
    root = OUT / engine
    root.mkdir(parents=True, exist_ok=True)
    jobs = []
    for job in _jobs():
        if job[0] != engine:
            continue
        _, backend, name, size, mode, aa = job
        folder = root / _key(job)
        folder.mkdir(parents=True, exist_ok=True)
        verdict_scenes.scene(name, size, mode).save(folder / "input.json")
        jobs.append({"key": _key(job), "scene": str(folder / "input.json"),
                     "dir": str(folder / "render"), "engine": engine.upper(),
                     "backend": backend.upper(), "aa_samples": aa})
    (root / "jobs.json").write_text(json.dumps(jobs, indent=1))
    proc = blender_runner.run_script(RUNNER, [str(root / "jobs.json")], capture=True,
                                     timeout=2400)
    manifest = root / "manifest.json"
    assert proc.returncode == 0 and manifest.exists(), \
        f"the Blender runner failed (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n" \
        f"{proc.stderr[-3000:]}"
    runs = {r["key"]: r for r in json.loads(manifest.read_text())["runs"]}
    _DONE[engine] = runs
    return runs


def _run(job):
    run = _render_all(job[0])[_key(job)]
    assert "error" not in run, run.get("traceback", run["error"])
    return Path(run["dir"])


def _verify(folder, render=None):
    """(metrics, evaluation, rgb) of the render in ``folder`` (or ``render``) against the
    exported scene, with the engine's tolerance."""
    scene = Scene.load(folder / "scene.json")
    ev = evaluate(scene)
    image = imageio.read_render(folder / "render.exr")
    rgb = np.asarray(image.rgb, np.float64) if render is None else render
    tol = compare.default_tolerance(scene.render.engine)
    return compare.compare(rgb, ev, tol, aovs=image.aovs if render is None else None), ev, rgb


def _report(folder, metrics, ev, rgb):
    """On a failure: the render, the reference and the heat-map beside the render."""
    doc = compare.report(metrics, render_path=folder / "render.exr",
                         scene_path=folder / "scene.json", evaluation=ev)
    compare.write_report(folder / "verify", rgb, ev, metrics, doc, images=True)


@pytest.mark.parametrize("job", _jobs(), ids=_key)
def test_correct_render_passes(job):
    folder = _run(job)
    metrics, ev, rgb = _verify(folder)
    if not metrics.passed():
        _report(folder, metrics, ev, rgb)
    assert metrics.nonfinite == 0
    assert metrics.passed(), f"{metrics.summary()} (report in {folder / 'verify'})"
    assert metrics.summary().startswith("PASS: ")
    # every pixel was judged: nothing excused, object and background together the whole image
    assert metrics.object_pixels + metrics.background_pixels == ev.image.shape[0] * \
        ev.image.shape[1]
    assert metrics.object_pixels > 0


def test_the_suite_has_the_edge_heavy_renders_issue_8_asks_for():
    """The renders above are not sized for their edges: at the small sizes most object pixels
    have a second candidate, far above the 1 % the old rule excused."""
    shares = {}
    for name in ("dense", "slivers", "grid"):
        ev = evaluate(verdict_scenes.scene(name, (32, 24), "phong"))
        shares[name] = (ev.edge & ev.coverage).sum() / ev.coverage.sum()
    assert min(shares.values()) > 0.15, shares
    assert shares["grid"] == 1.0


def test_a_grid_through_pixel_centres_is_judged_against_both_sides_in_blender():
    """Where an edge runs exactly through a pixel centre Cycles picks one side: the render
    matches a second candidate there, and passes."""
    for mode in MODES:
        metrics, _, _ = _verify(_run(("cycles", "nodes", "grid", (160, 120), mode, 1)))
        assert metrics.passed(), metrics.summary()
        if mode == "flat":
            assert metrics.second_candidate_pixels > 100, metrics.summary()
            assert "edge band" in metrics.summary()


# --- wrong renders fail, with the reason ------------------------------------------------------

TORUS = ("cycles", "nodes", "torus", (160, 120))


def _interior(ev, away=2):
    """An object pixel whose (2·away+1)² block shows one triangle and has no second candidate."""
    t = ev.triangle
    for y in range(away, t.shape[0] - away):
        for x in range(away, t.shape[1] - away):
            block = t[y - away:y + away + 1, x - away:x + away + 1]
            if block[0, 0] >= 0 and (block == block[0, 0]).all() and \
                    not ev.edge[y - away:y + away + 1, x - away:x + away + 1].any():
                return x, y
    raise AssertionError("no interior pixel")


def test_one_pixel_off_by_twice_the_tolerance_mid_face_fails_there():
    folder = _run(TORUS + ("phong", 1))
    _, ev, rgb = _verify(folder)
    x, y = _interior(ev)
    bad = rgb.copy()
    bad[y, x, 2] += 2 * compare.CYCLES_MAX_ABS
    metrics, ev, _ = _verify(folder, bad)
    tri = int(ev.triangle[y, x])
    assert metrics.rule() == "beyond_tolerance" and metrics.counts()[0] == 1
    assert metrics.worst == (x, y)
    assert metrics.summary().startswith("FAIL: 1 pixel beyond 1e-4 (worst ")
    assert f"at x={x} y={y}, triangle {tri} of 'Torus')" in metrics.summary()


@pytest.mark.parametrize("render_mode,scene_mode", [("flat", "phong"), ("phong", "gouraud"),
                                                    ("gouraud", "flat")])
def test_a_render_of_the_wrong_mode_fails(render_mode, scene_mode):
    render = imageio.read_render(_run(TORUS + (render_mode, 1)) / "render.exr").rgb
    metrics, _, _ = _verify(_run(TORUS + (scene_mode, 1)), np.asarray(render, np.float64))
    assert metrics.rule() == "beyond_tolerance", metrics.summary()
    assert metrics.counts()[0] > 0.1 * metrics.object_pixels


@pytest.mark.parametrize("axis", [0, 1])
def test_a_render_shifted_by_one_pixel_fails(axis):
    folder = _run(TORUS + ("phong", 1))
    _, _, rgb = _verify(folder)
    metrics, _, _ = _verify(folder, np.roll(rgb, 1, axis=axis))
    assert metrics.rule() == "beyond_tolerance", metrics.summary()
    obj, bg, _ = metrics.counts()
    assert obj > 100 and bg > 0          # the silhouette moved: background pixels fail too


def test_a_triangle_coloured_like_its_neighbour_away_from_the_band_fails_and_is_named():
    folder = _run(TORUS + ("flat", 1))
    _, ev, rgb = _verify(folder)
    x, y = _interior(ev)
    tri = int(ev.triangle[y, x])
    neighbour = next(int(t) for t in ev.triangle[y, x:] if t >= 0 and t != tri)
    mine = (ev.triangle == tri) & ~ev.edge
    bad = rgb.copy()
    bad[mine] = rgb[(ev.triangle == neighbour) & ~ev.edge][0]
    assert np.abs(bad[y, x] - rgb[y, x]).max() > compare.CYCLES_MAX_ABS
    metrics, _, _ = _verify(folder, bad)
    assert metrics.rule() == "beyond_tolerance"
    assert metrics.counts()[0] == int(mine.sum())
    assert f"triangle {tri} of 'Torus'" in metrics.summary()
