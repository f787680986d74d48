"""A first-time user's session with the Phong tab on Blender's default scene (the cube), run by
test_real_gui_tab.py (docs/gui.md#the-phong-tab-as-a-blender-user-expects-it)::

    DISPLAY=:99 blender --python gui_tab_session.py -- OUT_DIR

What a person does, with real clicks and keys (gui_driver.py): N over the viewport and the Phong
tab; look at the tab before saving; save; Apply Study; Ctrl+Wheel over the Engine dropdown (the
tab's engine is Blender's); Render Study; Flat (Last Result goes out of date); Verify (its
verdict, the report's path, Copy Path, Open Folder); the view transform set to AgX (the tab
says the viewport is not the formula; Study View puts it back); Render Comparison and Esc
(a message says so); Restore (Last Result out of date: no study object). The Timeline at the
bottom is switched to Blender's Info editor, which lists every report, so the screenshots show
them and the session reads them back.

Everything measured goes to OUT_DIR/result.json, the pictures beside it.
"""

import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gui_session as G  # noqa: E402 - the helpers of the triptych session (not run here)
from gui_driver import HOVER_WAIT  # noqa: E402

D, R, OUT = G.D, G.R, G.OUT


def sidebar():
    v3d = D.area("VIEW_3D")
    return v3d, D.region(v3d, "UI")


def find(key, columns=(0.5, 0.2, 0.8), step=6):
    """Point down the sidebar until the control ``key`` answers (a generator returning its
    region coordinates, or None). key: the control's key, or the start of it ending in "("
    (an operator with any arguments)."""
    v3d, ui = sidebar()
    for fx in columns:
        x = int(ui.width * fx)
        for y in range(ui.height - 4, 2, -step):
            D.move(ui.x + x, ui.y + y)
            yield HOVER_WAIT
            hit = D.probe(v3d, ui)
            if hit is not None and (hit[1] == key or key.endswith("(")
                                    and hit[1].startswith(key)):
                return x, y
    return None


def scroll(notches):
    """Turn the mouse wheel over the sidebar: > 0 scrolls down, < 0 up (a generator)."""
    v3d, ui = sidebar()
    D.move(ui.x + ui.width // 2, ui.y + ui.height // 2)
    yield 0.2
    for _ in range(abs(notches)):
        D.xdo("click", 5 if notches > 0 else 4)
        yield 0.05
    yield 0.5


#: The step text a click leaves until an operator's progress replaces it.
CLICKED = "(clicked)"


def click(key, **where):
    """Find ``key`` in the sidebar and click it, as a person does (a generator): looked for
    in what the tab shows, then further down (the wheel scrolls it), then from the top."""
    v3d, ui = sidebar()
    at = yield from find(key, **where)
    if at is None:
        yield from scroll(10)
        at = yield from find(key, **where)
    if at is None:
        yield from scroll(-20)
        at = yield from find(key, **where)
    if at is None:
        D.problem(f"{key} is not in the Phong tab")
        return False
    # What a stepped operator's start replaces ("Starting"), so wait_for_run can tell a run
    # that began and ended between two of its looks from one that has not begun.
    bpy.context.window_manager.phong_study.step = CLICKED
    yield from D.click(ui.x + at[0], ui.y + at[1])
    D.note(f"clicked {key}")
    return True


def rest():
    """The pointer out of the way (no tooltip, no highlight), then a moment to redraw."""
    v3d, ui = sidebar()
    D.move(ui.x + 10, ui.y + 10)
    yield 0.8


def panel_state(name):
    """What the tab draws now (its labels, where they sit) and the Last Result fields."""
    v3d, _ = sidebar()
    st = bpy.context.scene.phong_study
    from importlib import import_module
    last_result = import_module(G.addon("ui").__name__.rsplit(".", 1)[0] + ".last_result")
    R.setdefault("states", {})[name] = {
        "labels": G.drawn_labels(v3d),
        "has": st.has_result, "kind": st.result_kind, "run": st.last_mode,
        "when": st.result_when, "summary": st.summary, "passed": st.passed,
        "report": st.report_path, "render": st.render_path,
        "stale": last_result.stale_reason(bpy.context.scene),
        "engine": st.engine, "render_engine": bpy.context.scene.render.engine,
        "view": bpy.context.scene.view_settings.view_transform}


def wait_for_run(running_shot=None, press_esc=False):
    """Wait while a stepped operator runs (a generator); with ``press_esc``, press Esc once it
    is a quarter done, as a person who changed their mind."""
    wm = bpy.context.window_manager
    started = False
    for _ in range(9000):
        yield 0.05
        task = wm.phong_study.task
        if task:
            started = True
            if press_esc and wm.phong_study.progress >= 0.25:
                if running_shot:
                    D.shot(running_shot)
                R["esc_during"] = wm.phong_study.step
                D.key("Escape")
                press_esc = False
        elif started or wm.phong_study.step != CLICKED:
            break  # ended, or began and ended between two looks (its start set the step)
    yield 1.0


def info_reports():
    """The reports Blender's Info editor lists (what the status bar showed, one by one)."""
    info = next(a for a in D.window.screen.areas if a.type == "INFO")
    wm = bpy.context.window_manager
    with bpy.context.temp_override(window=D.window, area=info, region=D.region(info, "WINDOW")):
        bpy.ops.info.select_all(action="SELECT")
        wm.clipboard = ""
        bpy.ops.info.report_copy()
        bpy.ops.info.select_all(action="DESELECT")
    return [line for line in wm.clipboard.splitlines() if line.strip()]


def steps():
    scene = bpy.context.scene
    R["out"] = OUT
    R["ui_scale"] = bpy.context.preferences.system.ui_scale
    R["blender"] = bpy.app.version_string
    # The Timeline becomes Blender's Info editor: every report listed, on screen.
    timeline = min((a for a in D.window.screen.areas if a.type == "DOPESHEET_EDITOR"),
                   key=lambda a: a.y)
    timeline.type = "INFO"
    v3d = D.area("VIEW_3D")
    view = D.region(v3d, "WINDOW")
    yield 2.0
    D.move(view.x + view.width // 2, view.y + view.height // 2)
    yield 0.3
    D.shot("tab-00-splash.png")
    D.key("Escape")  # Blender opens with its splash screen: Esc closes it, as a person does
    yield 1.0
    D.key("n")
    yield 1.0
    ui = D.region(v3d, "UI")
    for y in range(ui.height - 30, 0, -20):
        yield from D.click(ui.x + ui.width - 10, ui.y + y)
        yield 0.3
        if D.region(v3d, "UI").active_panel_category == "Phong":
            break
    R["phong_tab"] = D.region(v3d, "UI").active_panel_category
    R["sidebar_width"] = D.region(v3d, "UI").width
    R["active"] = getattr(bpy.context.view_layer.objects.active, "name", None)
    R["selected"] = [ob.name for ob in bpy.context.selected_objects]
    yield from rest()
    D.shot("tab-01-default-scene.png")
    panel_state("default")

    # Saved, as a person saves their work: '//' is then the file's folder.
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(OUT, "cube.blend"))
    yield from rest()
    panel_state("saved")
    yield from click("bpy.ops.phong.apply_study()")
    yield 1.5
    yield from rest()
    D.shot("tab-02-applied.png")
    panel_state("applied")

    # The engine: Ctrl+Wheel over the dropdown, as Blender's own dropdowns are stepped.
    at = yield from find("Scene:phong_study.engine")
    if at is not None:
        for button in (4, 5):
            D.move(ui.x + at[0], ui.y + at[1])
            yield 0.2
            D.xdo("keydown", "ctrl")
            D.xdo("click", button)
            D.xdo("keyup", "ctrl")
            yield 0.5
            if scene.render.engine == "CYCLES":
                break
    R["engine_after_wheel"] = [scene.phong_study.engine, scene.render.engine]

    yield from click("bpy.ops.phong.render_study()")
    yield from wait_for_run()
    yield from rest()
    D.shot("tab-03-render-study.png")
    panel_state("rendered")

    yield from click("bpy.ops.phong.set_mode(mode='FLAT')")
    yield 1.0
    yield from rest()
    D.shot("tab-04-flat-out-of-date.png")
    panel_state("flat")

    yield from click("bpy.ops.phong.verify()")
    yield from wait_for_run()
    yield from scroll(10)  # down to Last Result, as a person scrolls the tab
    yield from rest()
    D.shot("tab-05-verify.png")
    panel_state("verified")
    report = bpy.path.abspath(scene.phong_study.report_path)
    bpy.context.window_manager.clipboard = ""
    yield from click("bpy.ops.phong.copy_path(", columns=(0.75, 0.8, 0.9))
    yield 0.5
    R["clipboard"] = bpy.context.window_manager.clipboard
    R["report"] = report
    yield from click("bpy.ops.phong.open_folder(", columns=(0.25, 0.2, 0.1))
    yield 1.5
    opened = os.path.join(OUT, "opened.txt")
    R["opened"] = open(opened).read().split("\n") if os.path.exists(opened) else []

    # The user switches the view transform back to Blender's default.
    yield from scroll(-20)
    scene.view_settings.view_transform = "AgX"
    yield 1.0
    yield from rest()
    D.shot("tab-06-agx-warning.png")
    panel_state("agx")
    # Every control the tab shows now, with its rectangle, for the cut-off rule.
    v3d, ui = sidebar()
    controls = yield from D.scan(v3d, ui, columns=(0.2, 0.5, 0.8), step=8)
    R["sidebar"] = {"region": [ui.x, ui.y, ui.width, ui.height], "controls": {}}
    for key in controls:
        rect = yield from D.extent(v3d, ui, key)
        R["sidebar"]["controls"][key] = {"rect": rect, **G.describe(key, G.BUTTON_TEXTS)}
    yield from click("bpy.ops.phong.study_view()")
    yield 1.0
    yield from rest()
    panel_state("study_view")
    R["view_after_click"] = scene.view_settings.view_transform

    yield from click("bpy.ops.phong.render_comparison()")
    yield from wait_for_run(running_shot="tab-07-comparison-running.png", press_esc=True)
    yield from rest()
    D.shot("tab-08-esc.png")
    panel_state("esc")
    R["comparison_folder"] = os.path.isdir(os.path.join(OUT, "phong_study", "comparison"))

    yield from click("bpy.ops.phong.restore()")
    yield 1.5
    yield from scroll(10)
    yield from rest()
    D.shot("tab-09-restored.png")
    panel_state("restored")
    R["reports"] = info_reports()

    # The Material tab of the Properties editor, with a study material: applied again (up
    # to the top of the tab first, where Apply Study is, as a person scrolls back to it:
    # searching a scrolled-down tab for it cost 73 s of failed searches).
    yield from scroll(-20)
    yield from click("bpy.ops.phong.apply_study()")
    yield 1.5
    yield from G.material_tab()
    texts = {c[k] for region in ("sidebar", "material_tab")
             for c in R[region]["controls"].values() for k in ("label", "text")}
    texts |= {lab["text"] for state in R["states"].values() for lab in state["labels"]}
    texts |= {"Flat", "Gouraud", "Phong"}
    R["text_widths"] = G.text_widths(texts)


if __name__ == "__main__":  # run by Blender; gui_light_session.py imports the helpers
    D.run(steps(), first_wait=4.0)
