"""The formula at one point of a study object, in all three shading modes (the probe's core).

``prepare(scene)`` does the per-scene work once (world triangles, world normals, packed lights:
linear in the triangle count); ``at_point(prepared, obj, triangle, bary=... | point=...)`` then
costs a few lighting evaluations: five shading points (the pixel's point, the centroid, the three
corners), each light alone. It returns a JSON-able dict:

- ``hit``: object, triangle (the object's loop-triangle index, as exported), global triangle,
  barycentrics, world point, corners, n_f, the interpolated normal and its renormalised unit;
- ``modes``: for ``flat``, ``gouraud`` and ``phong`` the value that mode gives at this point and
  the shading points it was lit at (flat: the centroid or provoking vertex; Gouraud: the three
  corners, with the barycentric weights that mix their colours; Phong: the point itself, with
  the interpolated, renormalised normal), each with every light's L, R (or H), e, n·L, R·e,
  (R·e)^p and the three terms c·k_a, c·k_d(n·L), c·k_s(R·e)^p;
- ``pixel``: the render pixel the point falls in (x from the left, y from the top) when it is
  inside the camera's image;
- ``reason``: one line on why the three values differ.

The terms come from ``lighting.shade`` (through ``explain.point_trace``, one light at a time);
the points, normals and eye vectors from ``shading`` (the same functions the evaluator uses). No
bpy, no OpenImageIO: this runs inside Blender's Python.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import hit_vectors, lighting, shading, transform
from .explain import point_trace

if TYPE_CHECKING:
    from .compare import Judgement
    from .evaluate import Candidates, Evaluation

MODES = ("flat", "gouraud", "phong")


@dataclass
class Prepared:
    """A scene made ready for probing: :func:`prepare`.

    scene : blender_phong.scene.Scene
    geom : shading.Geometry (world triangles, unit world normals, triangle materials)
    names : {object name: index into scene.objects}
    window : (4, 4) float64, world → window, D P C⁻¹ (``transform``'s chain); unwindow its
        inverse (inverted once here: a 4×4 LAPACK inverse costs milliseconds on a loaded
        machine, more than the formula itself)
    """

    scene: object
    geom: shading.Geometry
    names: dict
    window: np.ndarray
    unwindow: np.ndarray


def prepare(scene) -> Prepared:
    """Geometry of every triangle of ``scene``, built once (O(triangles), vectorised)."""
    cam = scene.camera
    window = transform.D_matrix(cam) @ transform.P_matrix(cam) @ \
        transform.camera_inverse(cam.matrix_world)
    return Prepared(scene, shading.prepare(scene),
                    {ob.name: i for i, ob in enumerate(scene.objects)}, window,
                    np.linalg.inv(window))


def _object_index(prepared, obj):
    if isinstance(obj, str):
        if obj not in prepared.names:
            raise ValueError(f"no object {obj!r} in the exported scene (it has "
                             f"{', '.join(prepared.names) or 'none'})")
        return prepared.names[obj]
    o = int(obj)
    if not 0 <= o < len(prepared.scene.objects):
        raise ValueError(f"object index {o} outside 0..{len(prepared.scene.objects) - 1}")
    return o


def barycentric(corners, point):
    """Barycentrics (3,) of ``point`` (3,) projected onto the plane of ``corners`` (3, 3),
    and that projected point's distance from the plane."""
    a, b, c = corners
    e1, e2, d = b - a, c - a, point - a
    d11, d12, d22 = e1 @ e1, e1 @ e2, e2 @ e2
    d1, d2 = d @ e1, d @ e2
    den = d11 * d22 - d12 * d12
    if den <= 0:
        raise ValueError("the triangle is degenerate (zero area): it covers no pixel")
    v = (d22 * d1 - d12 * d2) / den
    w = (d11 * d2 - d12 * d1) / den
    bary = np.array([1.0 - v - w, v, w])
    return bary, float(np.linalg.norm(point - bary @ corners))


def locate(prepared, obj, point, triangles=None):
    """The triangle of object ``obj`` (name or index) that holds world ``point`` (3,):
    searched among the object's local triangle indices ``triangles`` first (e.g. those of the
    polygon Blender's ray cast hit), then among all of them when none holds it.
    Returns (local triangle, barycentric (3,))."""
    o = _object_index(prepared, obj)
    lo, hi = (int(x) for x in prepared.geom.soup.offsets[o:o + 2])
    point = np.asarray(point, dtype=np.float64)
    world = prepared.geom.soup.world[lo:hi]
    tried = [np.asarray(triangles, np.int64)] if triangles is not None else []
    tried.append(np.arange(hi - lo))
    for cand in tried:
        cand = cand[(cand >= 0) & (cand < hi - lo)]
        if not len(cand):
            continue
        best, miss = _nearest(world[cand], point)
        size = float(np.abs(world[cand[best]] - world[cand[best]].mean(axis=0)).max())
        if miss <= 1e-4 * max(size, 1e-12):
            break
    t = int(cand[best])
    bary, _ = barycentric(world[t], point)
    return t, bary


def _nearest(world, point):
    """Index of the triangle in ``world`` (k, 3, 3) nearest ``point`` and that distance
    (plane distance plus how far outside the triangle the projection lies), vectorised."""
    a, b, c = world[:, 0], world[:, 1], world[:, 2]
    e1, e2, d = b - a, c - a, point - a
    dot = lighting.dot
    d11, d12, d22, d1, d2 = dot(e1, e1), dot(e1, e2), dot(e2, e2), dot(d, e1), dot(d, e2)
    den = d11 * d22 - d12 * d12
    ok = den > 0
    den = np.where(ok, den, 1.0)
    v = (d22 * d1 - d12 * d2) / den
    w = (d11 * d2 - d12 * d1) / den
    bary = np.stack([1.0 - v - w, v, w], axis=1)
    proj = a + v[:, None] * e1 + w[:, None] * e2
    plane = np.linalg.norm(point - proj, axis=1)
    scale = np.sqrt(np.maximum(d11, d22))
    outside = np.maximum(-bary.min(axis=1), 0.0) * scale
    miss = np.where(ok, plane + outside, np.inf)
    i = int(np.argmin(miss))
    return i, float(miss[i])


def at_point(prepared, obj, triangle, bary=None, point=None) -> dict:
    """The formula in all three modes at a point of triangle ``triangle`` (the object's local
    loop-triangle index) of object ``obj`` (name or index), given by its barycentrics ``bary``
    (3,) or as a world ``point`` (3,) (projected onto the triangle's plane)."""
    p = prepared
    scene, geom = p.scene, p.geom
    o = _object_index(p, obj)
    lo, hi = (int(x) for x in geom.soup.offsets[o:o + 2])
    if not 0 <= int(triangle) < hi - lo:
        raise ValueError(f"triangle {triangle} outside 0..{hi - lo - 1} of "
                         f"{scene.objects[o].name!r}")
    t = lo + int(triangle)
    corners = geom.soup.world[t]
    if bary is None:
        if point is None:
            raise ValueError("give the point's barycentrics or its world position")
        bary, _ = barycentric(corners, np.asarray(point, dtype=np.float64))
    bary = np.asarray(bary, dtype=np.float64).reshape(3)
    at = bary @ corners
    return _trace(p, o, t, bary, at)


def at_pixel(prepared, x: int, y: int, obj, triangle) -> dict:
    """:func:`at_point` where the ray through the centre of render pixel (x from the left,
    y from the top) meets the plane of ``triangle`` of ``obj`` (the point the evaluator shades
    for that pixel when that triangle is its hit)."""
    p = prepared
    w, h = transform.image_size(p.scene.camera)
    if not (0 <= x < w and 0 <= y < h):
        raise ValueError(f"pixel ({x}, {y}) outside the {w}x{h} image")
    o = _object_index(p, obj)
    t = int(p.geom.soup.offsets[o]) + int(triangle)
    corners = p.geom.soup.world[t]
    # the pixel centre's ray: its points at window depths 0 and 1, back in world space
    ends = transform.transform_points(p.unwindow, np.array([[x + 0.5, h - y - 0.5, 0.0],
                                                            [x + 0.5, h - y - 0.5, 1.0]]))
    n = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    d = ends[1] - ends[0]
    den = float(n @ d)
    if den == 0.0:
        raise ValueError(f"pixel ({x}, {y}) sees triangle {triangle} edge-on")
    at = ends[0] + float(n @ (corners[0] - ends[0])) / den * d
    bary, _ = barycentric(corners, at)
    return _trace(p, o, t, bary, bary @ corners)


def pixel_of(prepared, point):
    """(x, y) of the render pixel holding world ``point`` (x from the left, y from the top),
    or None when it lies outside the image or behind the camera."""
    cam = prepared.scene.camera
    window = transform.transform_points(prepared.window, np.asarray(point, float)[None])
    w, h = transform.image_size(cam)
    x, y, z = (float(c) for c in window[0])
    if not (0 <= x < w and 0 <= y < h and 0.0 <= z <= 1.0):   # z: 0 near, 1 far
        return None
    return {"x": int(x), "y": h - 1 - int(y), "window": [x, y]}


def _v(x):
    return [float(c) for c in np.asarray(x, dtype=np.float64).reshape(-1)]


def _trace(p, o, t, bary, at):
    scene, geom = p.scene, p.geom
    material = scene.materials[int(geom.material[t])]
    corners = geom.soup.world[t]
    cn, face = geom.corner_normal[t], geom.face_normal[t]
    mixed = bary @ cn
    n_pixel, e_pixel = hit_vectors.phong_normals(scene.camera, geom, np.array([t]), bary[None],
                                             at[None])
    lo = int(geom.soup.offsets[o])
    modes = {}
    phong, value = point_trace(scene, material, at, n_pixel[0], e_pixel[0], 1.0)
    modes["phong"] = {"value": _v(value), "where": "the point, with the interpolated normal "
                      "renormalised", "points": [phong]}
    if material.flat_at == "provoking":
        fp, fn, where = corners[2], cn[2], "the provoking (last) vertex"
    else:
        fp, fn, where = corners.mean(axis=0), face, "the centroid, with the face normal"
    fe = hit_vectors.eye_vectors(scene.camera, fp[None])[0]
    flat, value = point_trace(scene, material, fp, fn, fe, 1.0)
    modes["flat"] = {"value": _v(value), "where": where, "points": [flat]}
    points, value = [], np.zeros(3)
    for k in range(3):
        e = hit_vectors.eye_vectors(scene.camera, corners[k][None])[0]
        trace, colour = point_trace(scene, material, corners[k], cn[k], e, bary[k])
        points.append(dict(trace, where=f"corner {k}"))
        value = value + bary[k] * colour
    modes["gouraud"] = {"value": _v(value), "where": "the three corners, mixed by the "
                        "barycentric weights", "weights": _v(bary), "points": points}
    out = {
        "hit": {"object": scene.objects[o].name, "triangle": t - lo, "global_triangle": t,
                "material": material.name, "shading": material.shading,
                "specular_model": material.specular_model,
                "ka": _v(material.ambient), "kd": _v(material.diffuse),
                "ks": _v(material.specular), "p": float(material.exponent),
                "barycentric": _v(bary), "point": _v(at), "corners": [_v(c) for c in corners],
                "n_face": _v(face), "n_interpolated": _v(mixed),
                "n_unit": _v(n_pixel[0]), "e": _v(e_pixel[0])},
        "lights": [{"name": light.name, "type": light.type} for light in scene.lights],
        "modes": modes,
        "pixel": pixel_of(p, at),
    }
    out["reason"] = reason(out)
    return out


def _specular(mode):
    """The mode's specular term at the point: Σ over lights of k_s (R·e)^p times the light's
    colour (the mean of its RGB, as the table shows it), mixed by the weights in Gouraud."""
    pts = mode["points"]
    weights = mode.get("weights", [1.0] * len(pts))
    return sum(w * sum(float(np.mean(li["specular"])) for li in sp["lights"])
               for w, sp in zip(weights, pts))


def reason(result) -> str:
    """One line: why flat, Gouraud and Phong give different values at this point."""
    m = result["modes"]
    val = {k: float(np.mean(m[k]["value"])) for k in MODES}
    spec = {k: _specular(m[k]) for k in MODES}
    w = m["gouraud"]["weights"]
    mix = "Gouraud mixes the corner colours " + ", ".join(f"{x:.2f}" for x in w)
    if abs(val["phong"] - val["gouraud"]) < 0.01 and abs(val["phong"] - val["flat"]) < 0.01:
        return "the three modes agree here: the lighting varies little across this triangle"
    if spec["phong"] > spec["gouraud"] + 0.02:
        return (f"a highlight between the corners: Phong lights the point itself "
                f"(specular {spec['phong']:.3f}); {mix}, whose highlights are "
                f"{spec['gouraud']:.3f}; flat lights the centroid ({val['flat']:.3f})")
    if spec["gouraud"] > spec["phong"] + 0.02:
        return (f"a corner's highlight smeared inward: {mix} (specular {spec['gouraud']:.3f}); "
                f"Phong at the point has {spec['phong']:.3f}")
    return (f"the normal varies across the triangle: Phong uses the interpolated normal here "
            f"({val['phong']:.3f}), {mix} ({val['gouraud']:.3f}), flat the centroid's face "
            f"normal ({val['flat']:.3f})")


def table_rows(result, mode=None, wrap=64) -> list:
    """The probe's table as rows of cells (strings): the hit, then per light n·L, R·e (or n·H),
    (R·e)^p, and the terms k_a, k_d (n·L), k_s (R·e)^p (each the mean of its RGB, times the
    light's colour) at ``mode``'s shading point(s) (default: the material's mode), their sum, the
    three modes side by side and the reason. A row of one cell spans the table; the reason is
    wrapped at ``wrap`` characters."""
    def g(x):
        return f"{x:.4f}"

    def rgb(v):
        return "(" + " ".join(f"{c:.3f}" for c in v) + ")"

    hit = result["hit"]
    mode = mode or hit["shading"]
    rows = [[f"{hit['object']}, triangle {hit['triangle']}, b = "
             + " ".join(f"{b:.3f}" for b in hit["barycentric"])],
            ["p " + rgb(hit["point"]) + "   n " + rgb(hit["n_unit"])
             + "   n_f " + rgb(hit["n_face"])]]
    m = result["modes"][mode]
    base = "R·e" if hit["specular_model"] == "phong" else "n·H"
    rows.append([f"{mode}: at {m['where']}"])
    for sp in m["points"]:
        if len(m["points"]) > 1:
            rows.append([f"{sp['where']}, weight {sp['weight']:.3f}"])
        rows.append(["light", "n·L", base, f"{base}^p", "k_a", "k_d(n·L)", f"k_s({base})^p"])
        for li in sp["lights"]:
            b = li.get("R_dot_e", li.get("n_dot_H"))
            name = result["lights"][li["light"]]["name"] if "lights" in result else li["light"]
            rows.append([str(name), g(li["n_dot_L"]), g(b), g(li["specular_power"]),
                         g(np.mean(li["ambient"])), g(np.mean(li["diffuse"])),
                         g(np.mean(li["specular"]))])
        rows.append(["sum " + rgb(sp["sum"])])
    rows.append(["   ".join(f"{k} {rgb(result['modes'][k]['value'])}" for k in MODES)])
    rows += [[line] for line in textwrap.wrap(result["reason"], wrap)]
    return rows


def table_lines(result, mode=None, wrap=64) -> list:
    """:func:`table_rows` as text lines for a terminal."""
    rows = table_rows(result, mode, wrap)
    widths: dict[int, int] = {}
    for row in rows:
        if len(row) > 1:
            for i, cell in enumerate(row):
                widths[i] = max(widths.get(i, 0), len(cell))
    return [row[0] if len(row) == 1 else
            "  ".join(c.ljust(widths[i]) for i, c in enumerate(row)).rstrip() for row in rows]


# ---------------------------------------------------------------------------------------------
# a study render's pixel against the evaluator (the Image Editor's probe)


@dataclass
class RenderJudged:
    """A study render judged against its scene once (:func:`judge_render`), read pixel by pixel
    with :func:`render_pixel`.

    evaluation : evaluate.Evaluation of the render's scene
    render : (H, W, 3) float64, the render's combined pass, linear, top row first
    candidates : evaluate.Candidates the verdict used (float32 ranges added where needed)
    judgement : compare.Judgement (primary, best, matched, row), (H, W) each
    tolerance : max abs error allowed per channel
    """

    evaluation: Evaluation
    render: np.ndarray
    candidates: Candidates | None
    judgement: Judgement
    tolerance: float


def judge_render(scene, render, tolerance=None) -> RenderJudged:
    """Evaluate ``scene`` and judge ``render`` (H, W, 3) against it exactly as ``compare``
    judges it for the verdict (its candidates, and float32 ranges where none matches).
    tolerance : default the scene's engine's (``compare.default_tolerance``)."""
    from . import compare, evaluate
    ev = evaluate.evaluate(scene)
    render = np.asarray(render, dtype=np.float64)
    if render.shape != ev.image.shape:
        raise ValueError(f"the render is {render.shape[1]}x{render.shape[0]}, its scene "
                         f"{ev.image.shape[1]}x{ev.image.shape[0]}: not the scene of this "
                         "render")
    tol = compare.default_tolerance(scene.render.engine) if tolerance is None else tolerance
    cand, j = compare._with_float32_ranges(ev, render, ev.image, tol)
    if j is None:
        j = compare.judge(render, ev.image, *compare._candidate_values(cand, "image"))
    return RenderJudged(ev, render, cand, j, float(tol))


def render_pixel(judged: RenderJudged, x: int, y: int) -> dict:
    """Pixel (x from the left, y from the top) of a judged render: the expected value (the
    nearest hit's), the rendered value, the error to the nearest hit and to the best candidate,
    which candidate that is, and whether it is within the tolerance."""
    from .evaluate import KIND_NAMES
    ev, j = judged.evaluation, judged.judgement
    h, w = ev.image.shape[:2]
    if not (0 <= x < w and 0 <= y < h):
        raise ValueError(f"pixel ({x}, {y}) outside the {w}x{h} render")
    row = int(j.row[y, x])
    t = int(ev.triangle[y, x])
    if row < 0:
        matched = "nearest hit" if t >= 0 else "background"
    else:
        assert judged.candidates is not None  # a row >= 0 indexes the candidates
        matched = KIND_NAMES.get(int(judged.candidates.kind[row]), "candidate")
    best = float(j.best[y, x])
    out = {"pixel": {"x": int(x), "y": int(y)},
           "expected": _v(ev.image[y, x]), "rendered": _v(judged.render[y, x]),
           "error_to_nearest": float(j.primary[y, x]), "error": best,
           "matched": matched, "matched_colour": _v(j.matched[y, x]),
           "tolerance": judged.tolerance, "within": bool(best <= judged.tolerance),
           "candidates": int(np.count_nonzero(judged.candidates.pixel == y * w + x))
           if judged.candidates is not None else 0}
    if t >= 0:
        o = int(ev.object[y, x])
        assert ev.offsets is not None  # an evaluation with hits has its objects' offsets
        out["hit"] = {"object": ev.object_names[o], "triangle": t - int(ev.offsets[o]),
                      "global_triangle": t}
    return out


def pixel_at(image_size, render_size, u, v):
    """Render pixel (x from the left, y from the top) at image coordinates (u, v) in [0, 1]
    (v up), for an image of ``image_size`` (w, h) showing a render of ``render_size`` (W, H):
    the render itself, or the heat-map (k = h // H times enlarged, the colour bar to the right).
    None outside the render's pixels (the colour bar, or beyond the image)."""
    iw, ih = image_size
    rw, rh = render_size
    if iw <= 0 or ih <= 0:          # a multilayer EXR not yet drawn has no size: the render
        iw, ih = rw, rh
    k = max(1, ih // rh)
    if not (0.0 <= u < 1.0 and 0.0 <= v < 1.0):
        return None
    x = math.floor(u * iw) // k
    y = math.floor((1.0 - v) * ih) // k
    if x >= rw or y >= rh:
        return None
    return x, y


def render_lines(reading) -> list:
    """:func:`render_pixel`'s reading as text lines."""
    def rgb(v):
        return "(" + " ".join(f"{c:.5f}" for c in v) + ")"

    p = reading["pixel"]
    hit = reading.get("hit")
    where = f"{hit['object']}, triangle {hit['triangle']}" if hit else "background"
    verdict = "within" if reading["within"] else "BEYOND"
    return [f"pixel {p['x']}, {p['y']}: {where}",
            f"expected {rgb(reading['expected'])}",
            f"rendered {rgb(reading['rendered'])}",
            f"error {reading['error']:.3g} {verdict} tolerance {reading['tolerance']:.3g}, "
            f"matched {reading['matched']}"
            + (f" (nearest hit's error {reading['error_to_nearest']:.3g})"
               if reading["matched"] not in ("nearest hit", "background") else "")]
