"""The probe in the real Blender's GUI: a real pointer (xdotool) over the triptych sphere's
highlight and over the middle of gouraud_miss's triangle; what the probe read there is checked
against the evaluator at that pixel (re-evaluated here, outside Blender, from the scene the
session exported). probe_session.py drives Blender; the screenshots go to
out/test/real-blender/probe/ (the README's and docs/gui.md's pictures)."""

import dataclasses
import json
import shutil

import numpy as np
import pytest
from conftest import ARTEFACTS

from blender_phong import evaluate
from blender_phong.scene import Scene

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]

CASES = {"highlight": ("triptych", "Sphere"), "miss": ("gouraud_miss", "Triangle")}


@pytest.fixture(scope="module", params=sorted(CASES))
def probed(real, request):
    target = request.param
    demo_name, obj = CASES[target]
    demo = real.folder(f"probe-{demo_name}")
    made = real.blender(["--background", "--python",
                         real.path(real.project / "demo_scenes" / f"{demo_name}.py"), "--",
                         "--out", real.path(demo), "--resolution", "320", "240"], timeout=900)
    assert made.returncode == 0, made.stderr[-3000:]
    out = real.folder(f"probe-{target}")
    session = real.path(real.project / "tests" / "real_blender" / "probe_session.py")
    proc = real.rb.gui([real.rb.blender, real.path(demo / f"{demo_name}.blend"), "--python",
                        session, "--", real.path(out), target, obj], env=real.env(),
                       timeout=900)
    path = out / "result.json"
    assert path.is_file(), (proc.returncode, proc.stdout[-3000:], proc.stderr[-3000:])
    result = json.loads(path.read_text())
    pictures = ARTEFACTS / "probe"
    pictures.mkdir(parents=True, exist_ok=True)
    for name in result["shots"]:
        shutil.copy(out / name, pictures / name)
    scene = Scene.load(out / "scene.json")
    evs = {m: evaluate.evaluate(dataclasses.replace(scene, materials=[
        dataclasses.replace(mat, shading=m) for mat in scene.materials]))
        for m in ("flat", "gouraud", "phong")}
    result.update(_target=target, _object=obj, _proc=proc, _evs=evs)
    return result


def test_the_probe_session_ran(probed):
    assert probed["problems"] == [], probed["problems"]
    out = probed["_proc"].stdout + probed["_proc"].stderr
    assert "Traceback" not in out, out[-3000:]
    assert probed["running"] is True
    assert probed["hover"] is not None and "hit" in probed["hover"], probed["hover"]


def test_the_probe_reads_the_evaluators_pixel(probed):
    """The pixel under the pointer: the probe's triangle is the evaluator's there, and each
    mode's value at that pixel's centre is the evaluator's image, to 1e-9."""
    hover, evs = probed["hover"], probed["_evs"]
    hit = hover["hit"]
    assert hit["object"] == probed["_object"]
    px = hover["pixel"]
    x, y = px["x"], px["y"]
    target = probed["target"]
    # the pointer landed on the target pixel (or its neighbour: the view's zoom is not 1:1)
    assert abs(x - target["x"]) <= 1 and abs(y - target["y"]) <= 1, (px, target)
    ev = evs["phong"]
    assert int(ev.triangle[y, x]) == hit["global_triangle"]
    for mode, e in evs.items():
        want = e.image[y, x]
        assert hover["pixel_centre"][mode] == pytest.approx(want.tolist(), abs=1e-9), mode
        # At the pointer's own point: within how much the image changes to a neighbour pixel.
        near = e.image[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3)
        spread = float(np.abs(near - want).max()) + 1e-6
        got = np.array(hover["modes"][mode]["value"])
        assert float(np.abs(got - want).max()) <= spread, (mode, got, want, spread)


def test_the_probe_explains_the_highlight(probed):
    modes = probed["hover"]["modes"]
    lights = modes["phong"]["points"][0]["lights"]
    # at a highlight, one light's (R·e)^p is near 1
    assert max(li["specular_power"] for li in lights) > 0.5
    assert np.mean(modes["phong"]["value"]) > np.mean(modes["gouraud"]["value"])
    assert len(modes["gouraud"]["points"]) == 3
    assert sum(modes["gouraud"]["weights"]) == pytest.approx(1.0)
    if probed["_target"] == "miss":
        # the corners see no highlight: Gouraud has lost it
        assert max(max(li["specular"]) for sp in modes["gouraud"]["points"]
                   for li in sp["lights"]) < 0.05
        assert probed["hover"]["reason"].startswith("a highlight between the corners")


def test_the_overlay_was_drawn(probed):
    drawn = probed["drawn"]
    assert drawn["frames"] > 0 and drawn["rows"] > 5
    assert {"n", "n_f", "e", "L0", "R0"} <= set(drawn["arrows"]), drawn


def test_pin_esc_and_nothing_changed(probed):
    assert probed["pinned"]["pinned"] is True
    pinned = {k: v for k, v in probed["pinned"].items() if k != "pointer"}
    after = {k: v for k, v in probed["after_move_pinned"].items() if k != "pointer"}
    assert after == pinned                          # a pinned probe stays where it was
    assert probed["running_after_esc"] is False and probed["handlers_after_esc"] == 0
    # one export for every pointer move (the cache), and the file was not changed
    assert probed["exports_after_hover"] == probed["exports_at_start"]
    assert probed["dirty_after"] == probed["dirty_before"]


@pytest.fixture(scope="module")
def probed_render(real):
    demo = real.folder("probe-render-triptych")
    made = real.blender(["--background", "--python",
                         real.path(real.project / "demo_scenes" / "triptych.py"), "--",
                         "--out", real.path(demo), "--resolution", "320", "240"], timeout=900)
    assert made.returncode == 0, made.stderr[-3000:]
    out = real.folder("probe-render")
    session = real.path(real.project / "tests" / "real_blender" / "probe_session.py")
    proc = real.rb.gui([real.rb.blender, real.path(demo / "triptych.blend"), "--python",
                        session, "--", real.path(out), "render", "Sphere"], env=real.env(),
                       timeout=900)
    path = out / "result.json"
    assert path.is_file(), (proc.returncode, proc.stdout[-3000:], proc.stderr[-3000:])
    result = json.loads(path.read_text())
    pictures = ARTEFACTS / "probe"
    pictures.mkdir(parents=True, exist_ok=True)
    for name in result["shots"]:
        shutil.copy(out / name, pictures / name)
    result.update(_proc=proc, _demo=demo)
    return result


def test_the_render_probe_reads_the_clicked_pixel(probed_render):
    """A click on the highlight's pixel of the demo's Phong render in the Image Editor: the
    reading is that pixel, judged as the verdict judges it, recomputed here outside Blender
    (OpenImageIO reads the EXR, the evaluator evaluates scene.json)."""
    from blender_phong import imageio, probe
    r = probed_render
    assert r["problems"] == [], r["problems"]
    assert "Traceback" not in r["_proc"].stdout + r["_proc"].stderr
    assert r["running"] is True and r["running_after_esc"] is False
    reading = r["reading"]["render"]
    target = r["target"]
    assert (reading["pixel"]["x"], reading["pixel"]["y"]) == (target["x"], target["y"])
    folder = r["_demo"] / "phong"
    judged = probe.judge_render(Scene.load(folder / "scene.json"),
                                imageio.read_render(folder / "render.exr").rgb)
    here = probe.render_pixel(judged, target["x"], target["y"])
    assert reading["expected"] == pytest.approx(here["expected"], abs=1e-9)
    assert reading["rendered"] == here["rendered"]
    assert reading["error"] == pytest.approx(here["error"], abs=1e-9)
    assert reading["matched"] == here["matched"] and reading["within"] is True
    assert reading["hit"]["object"] == "Sphere"
