"""Blender's own light controls drive the study, changed as a person changes them (run by
test_real_gui_light.py, docs/gui.md#the-lights-c_l-blenders-own-controls)::

    DISPLAY=:99 blender light.blend --python gui_light_session.py -- OUT_DIR

light.blend: one sphere with the study applied, one point light (Power P0, Color C0). With real
clicks and keys (gui_driver.py): N over the viewport and the Phong tab; Render Study (the
picture before); a click on the light in the viewport; the Properties editor's Object Data tab
(the light's), clicked in its tab column; a double-click on Power, Ctrl+A, a new value typed,
Enter; Backspace over Color (Blender resets a field to its default: white); a screenshot of the
Light properties beside the Phong tab; Render Study again (the picture after); Verify.

Everything measured goes to OUT_DIR/result.json, the pictures beside it.
"""

import os
import shutil
import subprocess
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gui_session as G  # noqa: E402 - the helpers of the triptych session (not run here)
import gui_tab_session as T  # noqa: E402 - the helpers of the tab session (not run here)
from gui_driver import HOVER_WAIT  # noqa: E402

D, R, OUT = G.D, G.R, G.OUT

#: The Power typed into the field (W).
NEW_POWER = "50"


def find_in(area, region, key, columns=(0.6, 0.8, 0.4), step=6):
    """Point down ``region`` until the control ``key`` answers (a generator returning its region
    coordinates, or None)."""
    for fx in columns:
        x = int(region.width * fx)
        for y in range(region.height - 4, 2, -step):
            D.move(region.x + x, region.y + y)
            yield HOVER_WAIT
            hit = D.probe(area, region)
            if hit is not None and hit[1] == key:
                return x, y
    return None


def fingerprint():
    """What changes with every new result: its kind and its files' modification times."""
    st = bpy.context.scene.phong_study
    files = [bpy.path.abspath(p) for p in (st.render_path, st.report_path) if p]
    return (st.result_kind, *[os.path.getmtime(f) if os.path.isfile(f) else None
                              for f in files])


def run(key, kind):
    """Click the operator button ``key`` and wait until Last Result holds a new run of
    ``kind`` (a generator): a small render can end between two looks at the progress, so the
    end is the new result, not the progress seen going."""
    st = bpy.context.scene.phong_study
    old = fingerprint()
    yield from T.click(key)
    for _ in range(3000):
        yield 0.1
        new = fingerprint()
        if not bpy.context.window_manager.phong_study.task and st.result_kind == kind and (
                new != old):
            break
    else:
        D.problem(f"{key} gave no new {kind} result in 300 s")
    yield 1.0


def render_study(name):
    """Click Render Study, wait for it, keep its picture as OUT/NAME.exr."""
    yield from run("bpy.ops.phong.render_study()", "Render Study")
    st = bpy.context.scene.phong_study
    render = bpy.path.abspath(st.render_path)
    R.setdefault("renders", {})[name] = {"kind": st.result_kind, "source": render,
                                         "exists": os.path.isfile(render)}
    if os.path.isfile(render):
        shutil.copy(render, os.path.join(OUT, f"{name}.exr"))


def light_state(light):
    data = light.data
    return {"energy": data.energy, "color": list(data.color), "type": data.type,
            "exposure": data.exposure}


def steps():
    scene = bpy.context.scene
    light = bpy.data.objects["Light"]
    R["out"] = OUT
    R["blender"] = bpy.app.version_string
    R["light_before"] = light_state(light)
    v3d = D.area("VIEW_3D")
    view = D.region(v3d, "WINDOW")
    yield 2.0
    D.move(view.x + view.width // 2, view.y + view.height // 2)
    yield 0.3
    D.key("n")
    yield 1.0
    ui = D.region(v3d, "UI")
    for y in range(ui.height - 30, 0, -20):
        yield from D.click(ui.x + ui.width - 10, ui.y + y)
        yield 0.3
        if D.region(v3d, "UI").active_panel_category == "Phong":
            break
    R["phong_tab"] = D.region(v3d, "UI").active_panel_category

    yield from render_study("before")

    # Click the light in the viewport, as a person selects it.
    from bpy_extras.view3d_utils import location_3d_to_region_2d
    view = D.region(v3d, "WINDOW")
    at = location_3d_to_region_2d(view, v3d.spaces.active.region_3d, light.location)
    R["light_on_screen"] = None if at is None else [at.x, at.y]
    if at is None or not (0 < at.x < view.width and 0 < at.y < view.height):
        D.problem(f"the light is not in the viewport (at {at})")
        return
    yield from D.click(view.x + int(at.x), view.y + int(at.y))
    yield 1.0
    R["active_after_click"] = getattr(bpy.context.view_layer.objects.active, "name", None)

    # The Properties editor's Object Data tab: the light's own controls.
    props = yield from G.properties_tab("DATA")
    R["properties_context"] = props.spaces.active.context
    window = D.region(props, "WINDOW")
    power_key = f"{type(light.data).__name__}:energy"
    power = yield from find_in(props, window, power_key)
    if power is None:
        D.problem(f"{power_key} is not in the Light properties")
        return
    x, y = window.x + power[0], window.y + power[1]
    D.move(x, y)
    yield 0.3
    D.xdo("click", "--repeat", "2", "--delay", "80", "1")  # a double-click: the field edits
    yield 0.5
    D.key("ctrl+a")
    yield 0.2
    D.xdo("type", "--delay", "60", NEW_POWER)
    yield 0.3
    D.key("Return")
    yield 1.0
    R["light_after_power"] = light_state(light)

    color = yield from find_in(props, window, f"{type(light.data).__name__}:color")
    if color is None:
        D.problem("the light's Color is not in the Light properties")
    else:
        D.move(window.x + color[0], window.y + color[1])
        yield 0.4
        D.key("BackSpace")  # Blender: reset the field under the pointer to its default
        yield 1.0
    R["light_after"] = light_state(light)

    D.move(window.x + 5, window.y + 5)  # out of the way: no tooltip, no highlight
    yield 1.0
    shot = D.shot("light-power.png")
    # For the docs: the Phong tab beside the Light properties, from the sidebar's left edge.
    left, _ = D.to_screen(D.region(v3d, "UI").x, 0)
    subprocess.run(["convert", shot, "-crop", f"{D.window.width - left + 8}x{D.window.height}+"
                    f"{left - 8}+0", "+repage", os.path.join(OUT, "light-power-panels.png")],
                   check=True)
    R["shots"].append("light-power-panels.png")
    R["study_intensity_shown"] = [G.addon("livelinks").study_intensity(light.data),
                                  list(G.addon("livelinks").study_color(light.data))]

    yield from render_study("after")
    yield from run("bpy.ops.phong.verify()", "Verify")
    yield from T.scroll(10)  # down to Last Result, as a person scrolls the tab
    yield from T.rest()
    D.shot("light-verify.png")
    st = scene.phong_study
    R["verify"] = {"kind": st.result_kind, "passed": st.passed, "summary": st.summary,
                   "report": bpy.path.abspath(st.report_path)}


if __name__ == "__main__":
    D.run(steps(), first_wait=4.0)
