"""A person pointing at a pixel with the probe (run by test_real_probe.py)::

    DISPLAY=:99 blender STUDY.blend --python probe_session.py -- OUT_DIR TARGET OBJECT

TARGET is ``highlight`` (the pixel of OBJECT where Phong's specular term peaks: the triptych
sphere's highlight), ``miss`` (where Phong − Gouraud is largest: the highlight Gouraud misses in
the middle of gouraud_miss's triangle) or ``render`` (the Image Editor on the demo's Phong study
render, ``phong/render.exr`` beside the .blend: Shift+Alt+P, a click on the highlight's pixel).
The target pixel comes from the evaluator on the scene exported at that moment (also written
to OUT_DIR/scene.json for the test to re-evaluate).

What a person does: look through the camera in Material Preview; press Shift+Alt+P over the
viewport (the probe starts); move the pointer onto the target (xdotool); read what the probe
says (screenshot); click to pin it and move away (it stays); Esc (it ends). The probe's readings
(``window_manager.phong_probe``), what its overlay drew and the file's dirty flag go to
OUT_DIR/result.json.
"""

import json
import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from gui_driver import Driver  # noqa: E402

OUT, TARGET, OBJECT = sys.argv[sys.argv.index("--") + 1:][:3]
D = Driver(OUT)
R = D.result


def addon(submodule):
    import importlib
    name = next(m for m in sys.modules if m.startswith("bl_ext.") and m.endswith(".phong_study"))
    return importlib.import_module(f"{name}.{submodule}")


def target_pixel():
    """(x, y, world point at its centre) of the TARGET pixel, from the evaluator."""
    import dataclasses

    import numpy as np

    from blender_phong import evaluate, raster
    from blender_phong import probe as core
    export = addon("export")
    scene = export.scene_for_evaluator(bpy.context.evaluated_depsgraph_get(), bpy.context.scene,
                                       study_only=True)  # as the probe exports it
    scene.save(os.path.join(OUT, "scene.json"))
    evs = {m: evaluate.evaluate(dataclasses.replace(scene, materials=[
        dataclasses.replace(mat, shading=m) for mat in scene.materials]))
        for m in ("gouraud", "phong")}
    ev = evs["phong"]
    o = [ob.name for ob in scene.objects].index(OBJECT)
    # away from edges, so the pointer's pixel and its neighbours see the same triangle
    ok = (ev.object == o) & ~ev.edge
    inner = ok.copy()
    for dy in (-2, 0, 2):
        for dx in (-2, 0, 2):
            inner &= np.roll(np.roll(ok, dy, 0), dx, 1)
    score = ev.specular.sum(axis=2) if TARGET == "highlight" else \
        (evs["phong"].image - evs["gouraud"].image).sum(axis=2)
    score = np.where(inner, score, -np.inf)
    y, x = np.unravel_index(int(np.argmax(score)), score.shape)
    w = ev.image.shape[1]
    geom = core.prepare(scene).geom
    _, point = raster.hits_at(scene.camera, geom.soup, np.array([int(ev.triangle[y, x])]),
                              np.array([y * w + x]), (0.5, 0.5))
    return int(x), int(y), point[0]


def reading():
    text = bpy.context.window_manager.phong_probe
    return json.loads(text) if text else None


def steps():
    from bpy_extras.view3d_utils import location_3d_to_region_2d
    v3d = D.area("VIEW_3D")
    space = v3d.spaces.active
    R["blender"] = bpy.app.version_string
    yield 2.0
    space.shading.type = "MATERIAL"
    space.overlay.show_overlays = True
    space.region_3d.view_perspective = "CAMERA"
    view = D.region(v3d, "WINDOW")
    with bpy.context.temp_override(window=D.window, area=v3d, region=view):
        bpy.ops.view3d.view_center_camera()
    yield 3.0                      # EEVEE compiles the study material's shaders
    R["dirty_before"] = bpy.data.is_dirty
    x, y, point = target_pixel()
    R["target"] = {"x": x, "y": y, "point": [float(c) for c in point]}
    view = D.region(v3d, "WINDOW")
    at = location_3d_to_region_2d(view, space.region_3d, point)
    rx, ry = int(round(at.x)), int(round(at.y))
    R["pointer_target"] = [rx, ry]

    # The probe, started from the keyboard with the pointer over the viewport.
    D.move(view.x + view.width // 4, view.y + view.height // 4)
    yield 0.3
    D.key("shift+alt+p")
    yield 0.8
    probe = addon("probe")
    R["running"] = probe.STATE.running
    R["exports_at_start"] = probe.STATE.exports
    # Towards the target in a few steps, as a hand moves (each step a MOUSEMOVE).
    for i in range(1, 6):
        D.move(view.x + view.width // 4 + (rx - view.width // 4) * i // 5,
               view.y + view.height // 4 + (ry - view.height // 4) * i // 5)
        yield 0.25
    yield 0.8
    R["hover"] = reading()
    R["exports_after_hover"] = probe.STATE.exports
    R["drawn"] = dict(addon("probe_draw").DRAWN)
    D.shot(f"probe-{TARGET}.png")

    # A click pins it; the pointer moves away and the reading stays.
    D.xdo("click", 1)
    yield 0.6
    R["pinned"] = reading()
    D.move(view.x + rx + 60, view.y + ry - 40)
    yield 0.6
    R["after_move_pinned"] = reading()
    D.shot(f"probe-{TARGET}-pinned.png")
    D.key("Escape")
    yield 0.6
    R["running_after_esc"] = probe.STATE.running
    R["handlers_after_esc"] = len(addon("probe_draw")._handles)
    R["dirty_after"] = bpy.data.is_dirty


def render_steps():
    """The Image Editor on the demo's Phong study render: click the highlight's pixel."""
    import numpy as np

    from blender_phong import evaluate
    from blender_phong.scene import Scene
    folder = os.path.join(os.path.dirname(bpy.data.filepath), "phong")
    R["blender"] = bpy.app.version_string
    yield 2.0
    area = D.area("VIEW_3D")
    area.type = "IMAGE_EDITOR"
    yield 1.0
    space = area.spaces.active
    space.image = bpy.data.images.load(os.path.join(folder, "render.exr"))
    yield 1.0
    view = D.region(area, "WINDOW")
    with bpy.context.temp_override(window=D.window, area=area, region=view):
        bpy.ops.image.view_all(fit_view=True)
    yield 1.5
    ev = evaluate.evaluate(Scene.load(os.path.join(folder, "scene.json")))
    inner = ev.coverage & ~ev.edge
    score = np.where(inner, ev.specular.sum(axis=2), -np.inf)
    y, x = np.unravel_index(int(np.argmax(score)), score.shape)
    h, w = ev.image.shape[:2]
    R["target"] = {"x": int(x), "y": int(y), "folder": folder}
    view = D.region(area, "WINDOW")
    rx, ry = view.view2d.view_to_region((x + 0.5) / w, 1.0 - (y + 0.5) / h, clip=False)
    D.move(view.x + rx, view.y + ry)
    yield 0.4
    D.key("shift+alt+p")
    yield 1.0
    probe = addon("probe_render")
    R["running"] = probe.STATE.running
    yield from D.click(view.x + rx, view.y + ry)
    yield 0.8
    text = bpy.context.window_manager.phong_probe
    R["reading"] = json.loads(text) if text else None
    R["image_size"] = list(space.image.size)
    D.shot("probe-render.png")
    D.key("Escape")
    yield 0.6
    R["running_after_esc"] = probe.STATE.running


D.run(render_steps() if TARGET == "render" else steps())
