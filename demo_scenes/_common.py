"""Shared by the classroom demos: command line, scene building, study renders, verification
against the evaluator, and labelled PNG sheets. Runs inside Blender (``blender --background
--python demo_scenes/NAME.py -- --out DIR``) or the bpy wheel (``blender-phong demo NAME -o
DIR``).

What never happens here: importing PyPI's OpenImageIO or ``blender_phong.imageio`` / ``compare``
/ ``cli`` (ABI-incompatible with bpy in one process). Renders are read with the OpenImageIO that
Blender bundles; the evaluator's verdict comes from a plain Python child process
(``phong_study.verify.run_verify``).

Every demo writes ``OUT/demo.json``: the images it made (path, size, grid), each verification
(max abs error, tolerance, share of object pixels judged, pass) and whether all passed. The
tests read that file.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import json
import math
import os
import sys

import bpy
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Exit codes: every verification passed / one failed / bad command line.
OK, NOT_VERIFIED, BAD_INPUT = 0, 1, 2
#: How sheets are labelled (set by :func:`parse_args` from ``--slides`` / ``--no-labels``).
STYLE = {"labels": True, "slides": False}
#: ``--slides``: each render this many times the demo's default size, labels for a projector.
SLIDE_SCALE = 2


# --- command line -------------------------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        finish(BAD_INPUT)


def parse_args(name, description, resolution=(480, 360), extra=()):
    """The demo's options, read after ``--`` (Blender's own options come before it).

    resolution : default (W, H) of each render (one tile of the sheet).
    extra : the demo's own options, as (flags, keyword arguments) for ``add_argument``.
    Returns a namespace with ``out`` (absolute folder, created) and ``resolution`` (W, H).
    """
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    p = _Parser(prog=f"demo {name}", description=description)
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--resolution", nargs=2, type=int, default=None,
                   metavar=("W", "H"), help=f"size of each render (default {resolution[0]} "
                   f"{resolution[1]}; with --slides {SLIDE_SCALE}x that)")
    p.add_argument("--slides", action="store_true",
                   help=f"slide-ready: renders {SLIDE_SCALE}x the default size and labels "
                   "large enough to read from the back of a room")
    p.add_argument("--no-labels", dest="labels", action="store_false",
                   help="no text on the sheet (no title, no tile labels): for your own slides")
    for flags, kwargs in extra:
        p.add_argument(*flags, **kwargs)
    args = p.parse_args(argv)
    if args.resolution is None:
        scale = SLIDE_SCALE if args.slides else 1
        args.resolution = [scale * resolution[0], scale * resolution[1]]
    STYLE.update(labels=args.labels, slides=args.slides)
    if min(args.resolution) < 16:
        p.error(f"--resolution: expected two whole numbers >= 16, got {args.resolution}")
    args.out = os.path.abspath(args.out)
    try:
        os.makedirs(args.out, exist_ok=True)
    except OSError as exc:
        p.error(f"{args.out}: cannot create the output folder ({exc.strerror or exc})")
    if not os.access(args.out, os.W_OK):
        p.error(f"{args.out}: the output folder is not writable")
    args.resolution = tuple(args.resolution)
    return args


def finish(code):
    """Leave the process (``headless.finish``: bpy 4.5 can hang in its exit handlers after a
    render)."""
    addon("headless").finish(code)


# --- the add-on ---------------------------------------------------------------------------------

def _import_addon():
    """The add-on package: ``phong_study`` (pip install), an installed extension
    (``bl_ext.<repo>.phong_study``), or, failing both, this checkout's ``addon/`` folder."""
    try:
        return importlib.import_module("phong_study")
    except ImportError:
        pass
    for name, module in list(sys.modules.items()):
        if name.startswith("bl_ext.") and name.endswith(".phong_study"):
            return module
    if importlib.util.find_spec("blender_phong") is None:
        sys.path.insert(0, REPO)
    init = os.path.join(REPO, "addon", "__init__.py")
    spec = importlib.util.spec_from_file_location(
        "phong_study", init, submodule_search_locations=[os.path.dirname(init)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["phong_study"] = module
    spec.loader.exec_module(module)
    return module


ADDON = _import_addon()


def addon(submodule):
    """A submodule of the add-on (``study``, ``render``, ``verify``, ``builders``...)."""
    return importlib.import_module(f"{ADDON.__name__}.{submodule}")


def new_scene():
    """An empty file with the add-on registered. Add-ons and preferences stay as they are
    (read_factory_settings would switch a real Blender's installed extensions off)."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    if not hasattr(bpy.types.Material, "phong_study"):
        ADDON.register()
    scene = bpy.context.scene
    scene.render.resolution_percentage = 100
    return scene


# --- scene building -----------------------------------------------------------------------------

def link(scene, ob):
    scene.collection.objects.link(ob)
    return ob


def look_at(ob, target):
    from mathutils import Vector

    direction = Vector(target) - ob.location
    ob.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()


def camera(scene, location, target, lens=50.0, resolution=(480, 360)):
    cam = link(scene, bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera")))
    cam.location = location
    cam.data.lens = lens
    look_at(cam, target)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = resolution
    return cam


def point_light(scene, name, location, colour=(1.0, 1.0, 1.0), intensity=1.0,
                attenuation=None):
    """A point light of c_l = colour × intensity (its Power is set to give that intensity,
    ``livelinks.set_study_intensity``); attenuation (k_c, k_l, k_q) is the study's own."""
    ob = link(scene, bpy.data.objects.new(name, bpy.data.lights.new(name, "POINT")))
    ob.location = location
    ob.data.color = colour
    addon("livelinks").set_study_intensity(ob.data, intensity)
    addon("scene_fields").set_light_attenuation(ob.data, attenuation)
    return ob


def sun_light(scene, name, rotation, colour=(1.0, 1.0, 1.0), intensity=1.0):
    ob = link(scene, bpy.data.objects.new(name, bpy.data.lights.new(name, "SUN")))
    ob.rotation_euler = rotation
    ob.data.color = colour
    addon("livelinks").set_study_intensity(ob.data, intensity)
    return ob


def mesh_object(scene, name, positions, faces, smooth=True):
    """A mesh object from vertex positions (n, 3) and faces (lists of vertex indices)."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(map(float, p)) for p in positions], [], [list(f) for f in faces])
    mesh.polygons.foreach_set("use_smooth", [smooth] * len(mesh.polygons))
    mesh.update()
    return link(scene, bpy.data.objects.new(name, mesh))


def uv_sphere(scene, name, segments, rings, radius=1.0, location=(0.0, 0.0, 0.0),
              smooth=True):
    """A UV sphere built with bmesh (no operator, so no context is needed)."""
    import bmesh

    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=segments, v_segments=rings, radius=radius)
    bm.to_mesh(mesh)
    bm.free()
    mesh.polygons.foreach_set("use_smooth", [smooth] * len(mesh.polygons))
    mesh.update()
    ob = link(scene, bpy.data.objects.new(name, mesh))
    ob.location = location
    return ob


def material(name, colour):
    """A plain Principled material with base colour ``colour``: what the study starts from
    (its k_d) and what a path tracer renders."""
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:  # 4.5 makes materials without nodes; 5.x warns on use_nodes
        mat.use_nodes = True
    mat.diffuse_color = (*colour, 1.0)
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
    return mat


def give_material(ob, mat):
    ob.data.materials.clear()
    ob.data.materials.append(mat)
    return ob


def apply_study(scene, objects, mode="PHONG", backend="NODES", **values):
    """Apply the study to ``objects`` with these values, each material built once.

    values : ambient, diffuse, specular (linear RGB), exponent, specular_model. A value left
    out keeps the add-on's default (k_d from the base colour).
    Returns the study materials.
    """
    study = addon("study")
    settings = _settings(mode=mode, backend=backend, **values)
    for level, text in study.apply_study(objects, scene, settings):
        if level != "INFO":
            print(f"{level.lower()}: {text}", file=sys.stderr)
    return addon("preflight").study_materials(objects)


def set_study(scene, objects, **values):
    """Give every study material of ``objects`` these values (``mode`` for the shading mode),
    then build each of them once: a builder error is raised here rather than printed by
    Blender's property-update machinery."""
    materials = addon("preflight").study_materials(objects)
    with addon("properties").deferred_rebuilds():
        for mat in materials:
            for key, value in _settings(**values).items():
                setattr(mat.phong_study, key, value)
    build_study = addon("builders").build_study
    for ob in objects:
        for mat in addon("preflight").study_materials([ob]):
            build_study(ob, mat, scene)
    return materials


def _settings(**values):
    """``material.phong_study`` attributes from the demos' keywords."""
    out = {}
    for key, value in values.items():
        if key == "mode":
            out["shading_mode"] = value.upper()
        elif key == "backend":
            out["backend"] = value.upper()
        else:
            out[key] = value
    return out


# --- renders, verification ----------------------------------------------------------------------

def study_render(scene, out_dir, label, log, warm=0):
    """One study render (Cycles, one sample at each pixel centre) into ``out_dir``, verified
    against the evaluator (:func:`verify`, recorded in ``log``); with ``warm`` renders more,
    timed (``render.render_study``: the first render of a mode compiles, so only these say what
    it costs).

    Returns the add-on's result dict (paths, 'render_seconds', 'warm_seconds', ...).
    """
    preflight = addon("preflight")
    checked = preflight.preflight(scene, preflight.study_objects(scene), "CYCLES")
    for warning in checked.check():
        print(f"warning: {warning}", file=sys.stderr)
    os.makedirs(out_dir, exist_ok=True)
    with quiet(os.path.join(out_dir, "blender.log")):
        result = addon("render").render_study(scene, out_dir, "CYCLES", 1, warm=warm)
    verify(out_dir, label, log)
    return result


def triangles(objects):
    """Triangles the mesh objects draw (their own meshes: the demos add no modifiers)."""
    total = 0
    for ob in objects:
        ob.data.calc_loop_triangles()
        total += len(ob.data.loop_triangles)
    return total


def cost_lines(title, mode, result, rgb, n_triangles):
    """A mode tile's label: its lighting evaluations and its warm render time
    (``blender_phong.cost.mode_label``, the labels of Render Comparison too)."""
    from blender_phong import cost

    return list(cost.mode_label(title, mode, n_triangles, cost.covered_pixels(rgb),
                                result["warm_seconds"]))


@contextlib.contextmanager
def quiet(log_path):
    """Send Blender's per-render progress lines (written by C code to file descriptor 1) to
    ``log_path``, so a demo's own output stays readable."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(log_path, "ab") as log:
            os.dup2(log.fileno(), 1)
            try:
                yield
            finally:
                sys.stdout.flush()
                os.dup2(saved, 1)
    finally:
        os.close(saved)


def verify(out_dir, label, log):
    """Compare ``out_dir``'s render with the evaluator (a plain Python child process), print
    one line saying so, and record it in ``log`` (a list). Returns True when it passed."""
    from blender_phong.tolerances import CYCLES_MAX_ABS

    run_verify = addon("verify").run_verify
    try:
        res = run_verify(out_dir, CYCLES_MAX_ABS)
    except Exception as exc:  # noqa: BLE001 - a demo reports what it could not check and goes on
        print(f"NOT verified ({label}): {exc}")
        log.append({"label": label, "dir": out_dir, "passed": False, "error": str(exc)})
        return False
    raw = res.raw
    entry = {"label": label, "dir": out_dir, "passed": bool(res.passed),
             "max_abs": res.max_error, "tolerance": CYCLES_MAX_ABS,
             "share_within": res.within_share, "summary": raw.get("summary"),
             "second_candidate_pixels": raw.get("second_candidate_pixels"),
             "object_pixels": raw.get("object_pixels")}
    log.append(entry)
    word = "verified" if res.passed else "NOT verified"
    # the evaluator's own one-line verdict: PASS with counts, or FAIL naming the rule and where
    print(f"{word} ({label}): {raw.get('summary') or f'max abs {res.max_error:.1e}'}")
    return bool(res.passed)


def read_layers(path):
    """A study render.exr's passes: {'Combined': (H, W, 4), 'ambient': (H, W, 3), ...}
    (the add-on's reader, which handles 4.5's one-part and 5.x's multi-part files)."""
    return addon("comparison").read_layers(path)


def covered(rgb):
    """Object pixels of a study render: (H, W) bool.

    The study film is opaque (alpha is 1 everywhere) over a black world, so coverage is read
    from the colour: every demo material has k_a > 0, which makes each object pixel > 0 while
    the background is exactly 0.
    """
    return rgb[..., :3].max(axis=-1) > 0.0


# --- sheets: tiles with labels ------------------------------------------------------------------

def font_size(tile_width):
    """Label font size (px) for a tile: legible at 96 px, not shouting at 480; with ``--slides``
    a twentieth of the tile's width (at least 24 px), so a 640-px tile shown on a third of a
    projected slide still has letters a back row can read."""
    if STYLE["slides"]:
        return int(max(24, tile_width // 20))
    return int(min(18, max(9, tile_width // 16)))


def write_sheet(path, rows, title=None, log=None):
    """Write a grid of labelled tiles as one PNG.

    rows : list of rows, each a list of (image, lines): image a top-down (H, W, 3) linear
        array (all tiles the same size), lines the label text above the tile (1-3 strings).
    title : optional line across the top of the sheet.
    With ``--no-labels`` (``STYLE["labels"]`` false) neither is drawn and no band is kept.
    log : optional list; receives {'path', 'width', 'height', 'rows', 'columns', 'tile'}.
    """
    tile_h, tile_w = rows[0][0][0].shape[:2]
    if any(img.shape[:2] != (tile_h, tile_w) for row in rows for img, _ in row):
        raise ValueError("write_sheet: every tile must have the same size")
    if not STYLE["labels"]:
        title = None
        rows = [[(img, []) for img, _ in row] for row in rows]
    size = font_size(tile_w)
    line = size + 4
    title_band = (line + 4) if title else 0
    band = max(len(lines) for row in rows for _, lines in row) * line
    band += 2 if band else 0
    columns = max(len(row) for row in rows)
    comparison = addon("comparison")
    gap = comparison.GAP
    sheet, origins = comparison.grid([[img for img, _ in row] for row in rows], band,
                                     title_band)
    height, width = sheet.shape[:2]
    texts = []
    if title:
        texts.append((title, gap, gap, width - 2 * gap, size + 2))
    for row, row_origins in zip(rows, origins):
        for (_, lines), (x, y) in zip(row, row_origins):
            for i, text in enumerate(lines):
                texts.append((text, x, y - band + i * line, tile_w, size))
    comparison.save_png(sheet, path)
    if texts:
        _draw_texts(path, texts, height)
    if log is not None:
        log.append({"path": os.path.basename(path), "width": width, "height": height,
                    "rows": len(rows), "columns": columns, "tile": [tile_w, tile_h]})
    print(f"wrote {path} ({width}x{height})")
    return path


def _draw_texts(path, texts, sheet_height):
    """Draw (text, x, y_top, max_width, size) onto the PNG with the add-on's label drawing
    (Blender's font engine), shrinking a line until it fits its width."""
    del sheet_height  # the add-on reads the height from the image itself
    addon("comparison").draw_texts(
        path, [(text, x + 1, y_top, max_width - 2, size) for text, x, y_top, max_width, size
               in texts])


def mark(image, x, y, colour=(1.0, 0.1, 0.9), radius=6):
    """A copy of top-down ``image`` with an open square ring around pixel (x, y) (column, row
    from the top) and the pixel itself set, leaving its neighbours visible."""
    out = image.copy()
    h, w = out.shape[:2]
    for r in (radius, radius + 1):
        for dx in range(-r, r + 1):
            for px, py in ((x + dx, y - r), (x + dx, y + r), (x - r, y + dx), (x + r, y + dx)):
                if 0 <= px < w and 0 <= py < h:
                    out[py, px, :3] = colour
    if 0 <= x < w and 0 <= y < h:
        out[y, x, :3] = colour
    return out


# --- the record ---------------------------------------------------------------------------------

def write_record(out_dir, name, images, checks, facts=None):
    """Write ``out_dir/demo.json`` and return the exit code (0 when every check passed)."""
    passed = bool(checks) and all(c["passed"] for c in checks)
    doc = {"demo": name, "blender": bpy.app.version_string, "images": images,
           "checks": checks, "passed": passed, "facts": facts or {}}
    with open(os.path.join(out_dir, "demo.json"), "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, default=_jsonable)
    n_ok = sum(c["passed"] for c in checks)
    print(f"demo {name}: {n_ok}/{len(checks)} checks passed"
          + ("" if passed else " — NOT all verified"))
    return OK if passed else NOT_VERIFIED


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return str(value)


def check(label, passed, log, **numbers):
    """Record a numerical check of the demo's own (not the evaluator's) and print it."""
    log.append({"label": label, "passed": bool(passed), **numbers})
    shown = ", ".join(f"{k} {_fmt(v)}" for k, v in numbers.items())
    print(f"{'check ok' if passed else 'CHECK FAILED'} ({label}): {shown}")
    return bool(passed)


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.3g}" if math.isfinite(v) else str(v)
    return str(v)


def run(main):
    """Run a demo's ``main()`` (returns an exit code) and leave the process with it. Bad
    input the add-on reports (StudyError, ValueError) is one stderr line and exit 2."""
    from blender_phong.arguments import one_line

    try:
        code = main()
    except (addon("preflight").StudyError, ValueError, OSError) as exc:
        print(f"demo: error: {one_line(exc)}", file=sys.stderr)
        code = BAD_INPUT
    except Exception:  # noqa: BLE001 - a bug: show it, then still leave without hanging
        import traceback

        traceback.print_exc()
        code = 3
    finish(code)
