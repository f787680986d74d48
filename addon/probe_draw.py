"""What the probe draws in the 3D Viewport: the triangle, the vectors at the point, the table.

In the viewport's own space (a POST_VIEW handler): the hit triangle's outline, and short arrows
at the point for n (the interpolated normal, renormalised), n_f (the face normal), e, and per
light L and R (or H for Blinn). Beside the pointer (POST_PIXEL): the arrows' names at their tips
and ``blender_phong.probe.table_rows`` on a dark box. Lines use the builtin
'POLYLINE_UNIFORM_COLOR' shader (the same name in Blender 4.5 and 5.x), the box 'UNIFORM_COLOR'.

``DRAWN`` counts what was drawn (frames, arrows, table rows) so a test can tell the overlay ran.
"""

import bpy

_handles = []

#: What the last frame drew (read by tests): {"frames", "arrows", "rows"}.
DRAWN = {"frames": 0, "arrows": [], "rows": 0}

#: Colours (linear RGBA) of the arrows, as the lecture's figures colour them.
COLOURS = {"n": (0.2, 0.9, 0.3, 1.0), "n_f": (0.1, 0.45, 0.15, 1.0), "e": (0.2, 0.8, 1.0, 1.0),
           "L": (1.0, 0.85, 0.1, 1.0), "R": (1.0, 0.3, 0.9, 1.0), "H": (1.0, 0.3, 0.9, 1.0),
           "triangle": (1.0, 1.0, 1.0, 0.9)}
#: Arrow length as a share of the distance from the eye to the point (constant on screen).
ARROW_SHARE = 0.12


def start(state):
    """Draw ``state`` (``probe.STATE``: its result, view and pinned flag) in every 3D Viewport
    frame until :func:`stop`."""
    if not _handles:
        space = bpy.types.SpaceView3D
        _handles.append((space.draw_handler_add(_draw_view, (state,), "WINDOW", "POST_VIEW"),
                         "WINDOW"))
        _handles.append((space.draw_handler_add(_draw_pixel, (state,), "WINDOW",
                                                "POST_PIXEL"), "WINDOW"))


def stop():
    while _handles:
        handle, region = _handles.pop()
        bpy.types.SpaceView3D.draw_handler_remove(handle, region)


def _current(state):
    """(result, view) when this area shows the probe's hit, else None."""
    r, v = state.result, state.view
    area = bpy.context.area
    if not r or "hit" not in r or v is None or area is None or area.as_pointer() != v["area"]:
        return None
    return r, v


def arrows(result, view):
    """[(name, colour key, start (3,), end (3,))] of the vectors drawn at the probed point."""
    from mathutils import Vector
    hit = result["hit"]
    p = Vector(hit["point"])
    size = view["distance"] if view["ortho"] else (Vector(view["eye"]) - p).length
    size *= ARROW_SHARE
    out = [("n", "n", p, p + size * Vector(hit["n_unit"])),
           ("n_f", "n_f", p, p + 0.7 * size * Vector(hit["n_face"])),
           ("e", "e", p, p + size * Vector(hit["e"]))]
    for li in result["modes"]["phong"]["points"][0]["lights"]:
        i = li["light"]
        out.append((f"L{i}", "L", p, p + size * Vector(li["L"])))
        key = "R" if "R" in li else "H"
        out.append((f"{key}{i}", key, p, p + size * Vector(li[key])))
    return out


def _lines(coords, colour, width=2.0):
    import gpu
    from gpu_extras.batch import batch_for_shader
    shader = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
    batch = batch_for_shader(shader, "LINES", {"pos": coords})
    shader.bind()
    region = bpy.context.region
    shader.uniform_float("viewportSize", (region.width, region.height))
    shader.uniform_float("lineWidth", width)
    shader.uniform_float("color", colour)
    batch.draw(shader)


def _draw_view(state):
    got = _current(state)
    if got is None:
        return
    import gpu
    from mathutils import Vector
    result, view = got
    corners = [Vector(c) for c in result["hit"]["corners"]]
    gpu.state.blend_set("ALPHA")
    gpu.state.depth_test_set("NONE")    # the arrows stay visible through the surface
    _lines([corners[0], corners[1], corners[1], corners[2], corners[2], corners[0]],
           COLOURS["triangle"], 1.5)
    drawn = arrows(result, view)
    for key in ("n", "n_f", "e", "L", "R", "H"):
        segs = [c for _, k, a, b in drawn if k == key for c in (a, b)]
        if segs:
            _lines(segs, COLOURS[key], 3.0 if key != "n_f" else 2.0)
    gpu.state.blend_set("NONE")
    DRAWN["arrows"] = [name for name, *_ in drawn]


def _box(x0, y0, x1, y1, colour):
    import gpu
    from gpu_extras.batch import batch_for_shader
    shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    batch = batch_for_shader(shader, "TRIS", {"pos": [(x0, y0), (x1, y0), (x1, y1),
                                                      (x0, y0), (x1, y1), (x0, y1)]})
    shader.bind()
    shader.uniform_float("color", colour)
    gpu.state.blend_set("ALPHA")
    batch.draw(shader)
    gpu.state.blend_set("NONE")


def _draw_pixel(state):
    import blf
    got = _current(state)
    if got is None:
        miss = (state.result or {}).get("miss")
        area = bpy.context.area
        if miss and state.view and area is not None and area.as_pointer() == state.view["area"]:
            # a mesh that is not in the study: say why there is no formula to show
            x, y = state.view["pointer"]
            blf.size(0, 11 * bpy.context.preferences.system.ui_scale)
            blf.color(0, 1.0, 0.8, 0.4, 1.0)
            blf.position(0, x + 20, y - 20, 0)
            blf.draw(0, miss)
        return
    from bpy_extras.view3d_utils import location_3d_to_region_2d

    from blender_phong.probe import table_rows
    result, view = got
    region, rv3d = bpy.context.region, bpy.context.region_data
    scale = bpy.context.preferences.system.ui_scale
    font = 0
    blf.size(font, 11 * scale)
    for name, key, _, tip in arrows(result, view):
        at = location_3d_to_region_2d(region, rv3d, tip)
        if at is not None:
            blf.color(font, *COLOURS[key])
            blf.position(font, at.x + 4, at.y + 2, 0)
            blf.draw(font, name)
    rows = table_rows(result)
    if state.pinned:
        rows.insert(0, ["pinned: click to release, Esc to end"])
    gap, line = 10 * scale, 15 * scale
    widths = {}
    for row in rows:
        if len(row) > 1:
            for i, cell in enumerate(row):
                widths[i] = max(widths.get(i, 0.0), blf.dimensions(font, cell)[0] + gap)
    spans = [blf.dimensions(font, row[0])[0] for row in rows if len(row) == 1]
    width = max([sum(widths.values())] + spans) + 2 * gap
    height = line * len(rows) + gap
    x, y = view["pointer"]
    # right of the pointer where it fits, else left of it; below it, kept inside the region
    x0 = x + 24 * scale
    if x0 + width > region.width:
        x0 = max(x - 24 * scale - width, 0)
    y1 = max(min(y - 16 * scale, region.height), height)
    _box(x0, y1 - height, x0 + width, y1, (0.0, 0.0, 0.0, 0.72))
    blf.color(font, 1.0, 1.0, 1.0, 1.0)
    for r, row in enumerate(rows):
        ty = y1 - gap / 2 - line * (r + 1) + 4 * scale
        cx = x0 + gap
        for i, cell in enumerate(row):
            blf.position(font, cx, ty, 0)
            blf.draw(font, cell)
            cx += widths.get(i, 0.0)
    DRAWN["frames"] += 1
    DRAWN["rows"] = len(rows)
