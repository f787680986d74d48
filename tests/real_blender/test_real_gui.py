"""Blender's GUI used as a person uses it, in a real session on a virtual screen (Xvfb), with
true screenshots and real clicks (gui_session.py drives it; this file judges what it saw).

The study opened is the triptych demo's .blend (the README's "open the comparison in Blender"),
made by the demo in this same Blender. Pictures go to out/test/real-blender/gui/.

The viewport is checked against the formula at a *display* tolerance: the frame is an 8-bit
sRGB picture of what Blender draws, so it can only match the evaluator's value after the same
encoding, to within what that encoding and Blender's viewport add (see DISPLAY_TOL)."""

import json
import shutil

import numpy as np
import pytest
from conftest import ARTEFACTS, keep

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]

#: Largest difference, in 8-bit display steps, between a viewport frame and the sRGB encoding
#: of the evaluator's value, on object pixels away from discontinuities (EDGE_MARGIN). The budget:
#: 0.5 step for rounding the frame to 8 bits and 0.5 for rounding the expected value; 1 step of
#: the noise Blender dithers 8-bit output with (scene.render.dither_intensity, 1 by default; the
#: demo's study file has 0); 2 steps for the viewport's anti-aliasing on the smooth shading
#: (jittered samples through a 1.5-px filter average a highlight's curvature: measured up to 3
#: steps in all, at the Phong highlight, p = 40). EEVEE's half-float film adds under 0.2 step.
#: Measured on Blender 5.2.2 (docs/gui.md): max 1-3 steps, 99.9th percentile 1 step; AgX 56.
DISPLAY_TOL = 4.0
#: The 99.9th percentile of the same difference: only the rounding and the dither are left there,
#: so a systematic error (a tone curve, a wrong light) cannot hide under DISPLAY_TOL.
DISPLAY_P999 = 1.5
#: Object pixels within this many pixels of a silhouette (or, in flat mode, of a triangle's
#: border) are left out: the viewport's anti-aliasing (a 1.5-px filter over jittered samples)
#: mixes the neighbour's colour in there.
EDGE_MARGIN = 2

SIDEBAR = {
    "bpy.ops.phong.apply_study()", "bpy.ops.phong.restore()",
    "bpy.ops.phong.set_mode(mode='FLAT')", "bpy.ops.phong.set_mode(mode='GOURAUD')",
    "bpy.ops.phong.set_mode(mode='PHONG')", "bpy.ops.phong.render_study()",
    "bpy.ops.phong.render_comparison()", "bpy.ops.phong.verify()",
    "bpy.ops.phong.export_handout()", "Material:phong_study.backend",
    "Material:phong_study.specular_model",
    "Material:phong_study.ambient", "Material:phong_study.diffuse",
    "Material:phong_study.specular", "Material:phong_study.exponent",
    "Scene:phong_study.engine", "Scene:phong_study.aa_samples", "Scene:phong_study.output_dir",
    "Scene:phong_study.use_engine_tolerance", "Scene:phong_study.tolerance",
}
MATERIAL_TAB = {
    "Material:phong_study.shading_mode", "Material:phong_study.backend",
    "Material:phong_study.specular_model", "Material:phong_study.ambient",
    "Material:phong_study.diffuse", "Material:phong_study.specular",
    "Material:phong_study.exponent", "bpy.ops.phong.restore()",
}


@pytest.fixture(scope="module")
def gui(real):
    demo = real.folder("gui-study")
    made = real.blender(["--background", "--python",
                         real.path(real.project / "demo_scenes" / "triptych.py"), "--",
                         "--out", real.path(demo), "--resolution", "320", "240"], timeout=900)
    assert made.returncode == 0, made.stderr[-3000:]
    out = real.folder("gui")
    session = real.path(real.project / "tests" / "real_blender" / "gui_session.py")
    proc = real.rb.gui([real.rb.blender, real.path(demo / "triptych.blend"), "--python",
                        session, "--", real.path(out)], env=real.env(), timeout=1800)
    result_path = out / "result.json"
    assert result_path.is_file(), (proc.returncode, proc.stdout[-3000:], proc.stderr[-3000:])
    result = json.loads(result_path.read_text())
    pictures = ARTEFACTS / "gui"
    if pictures.exists():
        shutil.rmtree(pictures)
    pictures.mkdir(parents=True)
    for name in result["shots"]:
        shutil.copy(out / name, pictures / name)
    result["_dir"], result["_proc"] = out, proc
    return result


def test_the_session_ran_to_its_end(gui):
    assert gui["problems"] == [], gui["problems"]
    assert "Traceback" not in gui["_proc"].stdout + gui["_proc"].stderr, (
        gui["_proc"].stderr[-3000:])


def test_the_phong_tab_opens_and_a_click_selects_the_sphere(gui):
    assert gui["phong_tab"] == "Phong"
    assert gui["active_after_click"] == "Sphere"
    assert gui["view_on_open"] == "Standard"  # Apply Study set it; see test_agx_...


def test_every_control_is_visible_without_scrolling(gui):
    """Found by pointing at the sidebar and at the Material tab as they open: nothing needs a
    scroll to be reached (a 1600x1000 window, Blender's default layout)."""
    assert SIDEBAR <= set(gui["sidebar"]["controls"]), SIDEBAR - set(gui["sidebar"]["controls"])
    assert gui["properties_context"] == "MATERIAL"
    found = set(gui["material_tab"]["controls"])
    assert MATERIAL_TAB <= found, MATERIAL_TAB - found


def _cut_off(control, widths, content_left, scale):
    """The texts of a control that do not fit its place: [(text, needed px, room px)]."""
    unit = 20 * scale  # Blender's widget unit: an icon, a checkbox, a dropdown arrow
    pad = 8 * scale    # text margins inside a button / right of a split label
    x0, x1 = control["rect"][:2]
    found = []
    if control["label"]:  # the property-split label, right-aligned left of the widget
        need, room = widths[control["label"]] + pad, x0 - content_left
        if need > room:
            found.append((control["label"], need, room))
    if control["text"]:  # inside: beside an icon, a checkbox or a dropdown arrow
        need, room = widths[control["text"]] + unit + pad, x1 - x0
        if need > room:
            found.append((control["text"], need, room))
    return found


def test_no_label_is_cut_off(gui):
    widths, scale = gui["text_widths"], gui["ui_scale"]
    problems = []
    for region in ("sidebar", "material_tab"):
        controls = gui[region]["controls"]
        content_left = min(c["rect"][0] for c in controls.values())
        for key, control in controls.items():
            if "phong" in key:
                problems += [(region, key, *p) for p in
                             _cut_off(control, widths, content_left, scale)]
    # The labels the panels draw (not controls: found from the panels' own draw calls).
    sidebar = gui["sidebar"]["controls"]
    full = max(c["rect"][1] - c["rect"][0] for c in sidebar.values())
    split_left = min(c["rect"][0] for c in sidebar.values() if c["kind"] == "prop") - min(
        c["rect"][0] for c in sidebar.values())
    running = gui["labels_while_running"]
    assert any(lab["text"].startswith("Rendering") for lab in running), running  # the bar
    for label in gui["labels"] + gui["labels_after_verify"] + running:
        room = full if label["place"] == "full" else split_left
        need = widths[label["text"]] + (20 * scale if label["icon"] else 0) + 8 * scale
        if need > room:
            problems.append(("sidebar label", label["text"], need, room))
    assert problems == [], problems


def test_the_cut_off_rule_catches_blenders_own_cut_label(gui):
    """The rule above is not blind: at this width Blender's Scene tab shows "Background
    Scene" as "Background ..." (see 01-opened.png), and the rule says so; "Camera" fits."""
    controls = gui["scene_tab"]["controls"]
    content_left = min(c["rect"][0] for c in gui["material_tab"]["controls"].values())
    cut = {p[0] for key in ("Scene:background_set", "Scene:camera")
           for p in _cut_off(controls[key], gui["text_widths"], content_left, gui["ui_scale"])}
    assert cut == {"Background Scene"}, cut


def test_every_control_has_a_tooltip(gui):
    for region in ("sidebar", "material_tab"):
        for key, control in gui[region]["controls"].items():
            if "phong" not in key:
                continue
            assert control["tooltip"], f"{key} has no tooltip"
            if control["kind"] == "op":  # the operator's docstring is its tooltip
                tip = " ".join(control["tooltip"].split())
                assert tip == control["doc"] or tip.endswith(control["doc"]), (key, tip)


def test_the_tooltip_shows_when_the_pointer_rests_on_verify(gui):
    from blender_phong import imageio
    before = imageio.read_render(gui["_dir"] / "04-before-tooltip.png").rgb
    after = imageio.read_render(gui["_dir"] / "04-tooltip.png").rgb
    x, y = gui["tooltip_at"]
    box = (slice(y + 5, y + 120), slice(max(0, x - 300), x + 300))
    changed = (np.abs(after[box] - before[box]).max(axis=-1) > 0.05).mean()
    assert changed > 0.05, changed  # a tooltip box of text appeared under the pointer


def _near(labels, radius):
    """(H, W) bool: pixels with a different label within ``radius`` pixels (Chebyshev)."""
    near = np.zeros(labels.shape, dtype=bool)
    h, w = labels.shape
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            ys, yd = slice(max(0, dy), h + min(0, dy)), slice(max(0, -dy), h + min(0, -dy))
            xs, xd = slice(max(0, dx), w + min(0, dx)), slice(max(0, -dx), w + min(0, -dx))
            near[yd, xd] |= labels[ys, xs] != labels[yd, xd]
    return near


def _display_error(png, scene_json, flat, frame=None):
    """(max, 99.9th percentile, judged pixels, evaluation) of |viewport - sRGB(evaluator)| in
    8-bit steps on object pixels EDGE_MARGIN px or more from a discontinuity (flat: the mode
    is flat shading, whose every triangle border is one).

    frame: for a screenshot cut around the camera frame (gui_session.capture), the frame's
    top-left corner on screen. Its fractional part is where the render's pixels sit on the
    screen's: a screen pixel straddling two render pixels shows their average (Cycles' viewport
    averages jittered samples in linear light), so the evaluator's image is interpolated there
    before the sRGB encoding.
    """
    from blender_phong import imageio
    from blender_phong.evaluate import evaluate
    from blender_phong.scene import Scene

    shown = imageio.srgb_encode(imageio.read_render(png).rgb) * 255.0
    ev = evaluate(Scene.load(scene_json))
    # Pixels near a discontinuity of what is drawn: the silhouette (object or background),
    # and in flat mode every triangle's border (each face its own colour).
    bad = ~ev.coverage | _near(ev.triangle if flat else ev.object, EDGE_MARGIN)
    linear = ev.image
    if frame is not None:
        h, w = ev.image.shape[:2]
        ox = frame[0] - (int(frame[0]) - 1)  # the frame's corner in the cut-out, in [1, 2)
        oy = frame[1] - (int(frame[1]) - 1)
        rows, cols = np.arange(shown.shape[0]) - oy, np.arange(shown.shape[1]) - ox
        r0 = np.clip(np.floor(rows).astype(int), 0, h - 2)
        c0 = np.clip(np.floor(cols).astype(int), 0, w - 2)
        fr = np.clip(rows - r0, 0.0, 1.0)[:, None, None]
        fc = np.clip(cols - c0, 0.0, 1.0)[None, :, None]
        grid = np.ix_(r0, c0)
        linear = ((1 - fr) * (1 - fc) * ev.image[grid] + (1 - fr) * fc * ev.image[r0][:, c0 + 1]
                  + fr * (1 - fc) * ev.image[r0 + 1][:, c0] + fr * fc * ev.image[r0 + 1][:, c0 + 1])
        bad = (bad[grid] | bad[r0][:, c0 + 1] | bad[r0 + 1][:, c0] | bad[r0 + 1][:, c0 + 1])
        inside = ((rows >= 0) & (rows <= h - 1))[:, None] & ((cols >= 0) & (cols <= w - 1))[None]
        bad |= ~inside
    expected = np.round(imageio.srgb_encode(linear) * 255.0)
    judged = ~bad
    err = np.abs(shown - expected).max(axis=-1)[judged]
    return float(err.max()), float(np.percentile(err, 99.9)), int(judged.sum()), ev


def test_the_viewport_follows_and_is_the_formula(gui):
    """Flat, Gouraud and Phong clicked, the light moved, in Material Preview and Rendered view:
    every frame is the sRGB encoding of the formula to within DISPLAY_TOL, and a moved light
    changes the frame as the formula says it must."""
    shown = {}
    for name, cap in gui["captures"].items():
        if name.endswith("-agx"):
            continue
        shading, mode = name.split("-")[1:3]
        assert cap["shading"] == shading.upper() and cap["mode"] == mode.upper(), (name, cap)
        png, scene = gui["_dir"] / f"{name}.png", gui["_dir"] / name / "scene.json"
        worst, p999, judged, _ = _display_error(png, scene, flat=mode == "flat",
                                                frame=gui.get("frames", {}).get(name))
        shown[name] = (round(worst, 2), round(p999, 2), judged)
        keep(png, f"gui/{name}.png")
    print(json.dumps(shown, indent=1))
    assert len(shown) == 12, sorted(shown)
    for name, (worst, p999, judged) in shown.items():
        assert judged > 5000, (name, judged)
        assert worst <= DISPLAY_TOL and p999 <= DISPLAY_P999, (name, shown[name])
    # The light moved: the frame changed (by far more than the tolerance).
    from blender_phong import imageio
    for name in (n for n in shown if not n.endswith("-moved")):
        a = imageio.read_render(gui["_dir"] / f"{name}.png").rgb
        b = imageio.read_render(gui["_dir"] / f"{name}-moved.png").rgb
        assert np.abs(a - b).max() * 255 > 10 * DISPLAY_TOL, name


def test_agx_the_default_view_transform_is_not_the_formula(gui):
    """Why Apply Study sets Standard: under AgX the same frame is far from sRGB(formula)."""
    worst, p999, _, _ = _display_error(gui["_dir"] / "viewport-material-phong-agx.png",
                                       gui["_dir"] / "viewport-material-phong-agx" / "scene.json",
                                       flat=False)
    print(f"AgX: max {worst:.1f}, 99.9 % {p999:.1f} display steps")
    assert p999 > 10 * DISPLAY_P999 and worst > 5 * DISPLAY_TOL


def test_render_comparison_clicked_shows_progress_and_writes_the_image(gui, real):
    steps = gui["comparison_steps"]
    assert any("Rendering Flat" in s for s in steps) and any("Gouraud" in s for s in steps)
    assert any("Rendering Phong" in s for s in steps) and any("Composing" in s for s in steps)
    assert "06-comparison-progress.png" in gui["shots"]
    path = real.rb.host(gui["comparison_path"])
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(head[16:20], "big") == 8 + 3 * (320 + 8)
    keep(path, "gui/comparison.png")


def test_verify_clicked_shows_the_verdict_in_the_panel(gui, real):
    assert any("Rendering" in s for s in gui["verify_steps"])
    assert any("Evaluating" in s for s in gui["verify_steps"])
    last = gui["last_result"]
    assert last["has"] and last["passed"] and last["summary"].startswith("PASS"), last
    assert real.rb.host(last["report"]).is_file()
    assert any(lab["text"].startswith("PASS") for lab in gui["labels_after_verify"])
    assert "07-verify-done.png" in gui["shots"]

