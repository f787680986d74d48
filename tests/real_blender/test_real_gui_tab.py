"""The Phong tab as a Blender user expects it
(docs/gui.md#the-phong-tab-as-a-blender-user-expects-it), judged from a real session on Blender's
default scene with real clicks (gui_tab_session.py drives it): one engine, '//' paths without a
false error, a Last Result of one run that says when it is out of date, the warning when the
viewport is not the formula, a message on Esc, and no text cut off at the default sidebar width.
Pictures go to out/test/real-blender/gui-tab/."""

import json
import os
import shutil

import pytest
from conftest import ARTEFACTS
from test_real_gui import _cut_off

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]


@pytest.fixture(scope="module")
def tab(real):
    out = real.folder("gui-tab")
    # A stand-in for the desktop's file manager: Blender's Open Folder runs `xdg-open FOLDER`.
    bin_dir = out / "bin"
    bin_dir.mkdir()
    opener = bin_dir / "xdg-open"
    opener.write_text(f'#!/bin/sh\necho "$1" >> {real.path(out / "opened.txt")}\n')
    opener.chmod(0o755)
    session = real.path(real.project / "tests" / "real_blender" / "gui_tab_session.py")
    proc = real.rb.gui([real.rb.blender, "--python", session, "--", real.path(out)],
                       env=real.env(PATH=f"{real.path(bin_dir)}:/usr/local/bin:/usr/bin:/bin"),
                       timeout=1800)
    result_path = out / "result.json"
    assert result_path.is_file(), (proc.returncode, proc.stdout[-3000:], proc.stderr[-3000:])
    result = json.loads(result_path.read_text())
    pictures = ARTEFACTS / "gui-tab"
    if pictures.exists():
        shutil.rmtree(pictures)
    pictures.mkdir(parents=True)
    for name in result["shots"]:
        shutil.copy(out / name, pictures / name)
    shutil.copy(result_path, pictures / "result.json")  # what was measured, for a person
    result["_dir"], result["_proc"], result["_real"] = out, proc, real
    return result


def _text(state):
    return " ".join(label["text"] for label in state["labels"])


def test_the_session_ran_to_its_end(tab):
    assert tab["problems"] == [], tab["problems"]
    assert "Traceback" not in tab["_proc"].stdout + tab["_proc"].stderr, (
        tab["_proc"].stderr[-3000:])
    assert tab["phong_tab"] == "Phong"


def test_the_hint_fits_the_default_scene(tab):
    """The cube is selected and active: the tab says to click Apply Study, not to select one."""
    assert tab["active"] == "Cube" and "Cube" in tab["selected"]
    text = _text(tab["states"]["default"])
    assert "Apply Study" in text and "'Cube'" in text and "Select a mesh" not in text, text


def test_one_engine_the_tabs_is_blenders(tab):
    default = tab["states"]["default"]
    assert default["render_engine"] == "BLENDER_EEVEE" and default["engine"] == "EEVEE"
    # Ctrl+Wheel over the tab's Engine dropdown changed Blender's engine.
    assert tab["engine_after_wheel"] == ["CYCLES", "CYCLES"]
    # Where the study's picture is: F12 is Blender's own render.
    text = _text(default)
    assert "F12" in text and "The study's picture: Render Study." in text, text


def test_the_output_folder_takes_the_blend_relative_path(tab):
    """Unsaved, the tab says what '//' needs; saved, the renders land next to the file."""
    assert "save the file first" in _text(tab["states"]["default"])
    assert "save the file first" not in _text(tab["states"]["saved"])
    render = tab["states"]["rendered"]["render"]
    assert render == os.path.join(tab["out"], "phong_study", "render", "render.exr"), render
    assert tab["_real"].rb.host(render).is_file()


def test_last_result_belongs_to_one_run(tab):
    rendered = tab["states"]["rendered"]
    assert rendered["kind"] == "Render Study" and rendered["stale"] is None, rendered
    assert rendered["run"] == "Render Study · Phong · Nodes · Cycles", rendered
    assert rendered["summary"] == "" and rendered["when"], rendered
    flat = tab["states"]["flat"]
    assert flat["stale"] == "The mode is Flat now", flat
    assert "Out of date: The mode is Flat now." in _text(flat)
    verified = tab["states"]["verified"]
    assert verified["kind"] == "Verify" and verified["passed"], verified
    assert verified["run"] == "Verify · Flat · Nodes · Cycles" and verified["stale"] is None
    assert verified["summary"].startswith("PASS") and verified["render"] == ""
    restored = tab["states"]["restored"]
    assert restored["stale"] == "No study object now", restored
    assert "Out of date: No study object now." in _text(restored)


def test_the_reports_path_is_one_click_away(tab):
    report = tab["report"]
    assert report.startswith(os.path.join(tab["out"], "phong_study", "verify", "")), report
    assert report.endswith("report.json"), report
    # The whole path is shown, over as many lines as it needs, and nothing else is left out.
    lines = [lab["text"] for lab in tab["states"]["verified"]["labels"]]
    start = next(k for k, line in enumerate(lines) if report.startswith(line))
    shown = ""
    for line in lines[start:]:
        shown += line
        if shown == report:
            break
    assert shown == report, lines
    assert tab["clipboard"] == report  # Copy Path, clicked
    assert tab["opened"][0] == os.path.dirname(report)  # Open Folder, clicked: wm.path_open
    assert tab["_real"].rb.host(report).is_file()


def test_the_tab_says_when_the_viewport_is_not_the_formula(tab):
    assert tab["states"]["applied"]["view"] == "Standard"
    assert "not the formula" not in _text(tab["states"]["applied"])
    agx = _text(tab["states"]["agx"])
    assert "The viewport is not the formula." in agx and "view transform" in agx, agx
    assert "bpy.ops.phong.study_view()" in tab["sidebar"]["controls"]
    assert tab["view_after_click"] == "Standard"  # Study View, clicked
    assert "not the formula" not in _text(tab["states"]["study_view"])


def test_esc_says_what_it_cancelled(tab):
    assert tab["esc_during"], tab.get("esc_during")
    cancelled = [r for r in tab["reports"] if "Render Comparison cancelled" in r]
    assert cancelled and "nothing was written" in cancelled[-1], tab["reports"]
    assert not tab["comparison_folder"]  # nothing was written, as it says
    # And under the buttons that were clicked, until the next run starts.
    assert "Render Comparison cancelled" in _text(tab["states"]["esc"]), _text(
        tab["states"]["esc"])
    assert "tab-08-esc.png" in tab["shots"]


def test_no_text_is_cut_off_at_the_default_width(tab):
    """Every control and every label of the tab in each state of the session, and of the
    Material tab's panel, fits the room it has on screen (the rule of test_real_gui)."""
    widths, scale = tab["text_widths"], tab["ui_scale"]
    problems = []
    for region in ("sidebar", "material_tab"):
        controls = tab[region]["controls"]
        content_left = min(c["rect"][0] for c in controls.values())
        for key, control in controls.items():
            if "phong" in key:
                problems += [(region, key, *p) for p in
                             _cut_off(control, widths, content_left, scale)]
    # The Material tab's shading mode: three buttons in one row, each short name in its third.
    mode = tab["material_tab"]["controls"]["Material:phong_study.shading_mode"]
    third = (mode["rect"][1] - mode["rect"][0]) / 3
    for name in ("Flat", "Gouraud", "Phong"):
        if widths[name] + 8 * scale > third:
            problems.append(("material_tab", "shading_mode", name, widths[name], third))
    sidebar = tab["sidebar"]["controls"]
    full = max(c["rect"][1] - c["rect"][0] for c in sidebar.values())
    split_left = min(c["rect"][0] for c in sidebar.values() if c["kind"] == "prop") - min(
        c["rect"][0] for c in sidebar.values())
    for name, state in tab["states"].items():
        for label in state["labels"]:
            room = full if label["place"] == "full" else split_left
            need = widths[label["text"]] + (20 * scale if label["icon"] else 0) + 8 * scale
            if need > room:
                problems.append((name, label["text"], need, room))
    assert problems == [], problems
