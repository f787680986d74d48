"""One pixel's trace: how the formula arrives at its colour, term by term, light by light.

``explain_pixel(handout, x, y, image)`` (x the column from the left, y the row from the top)
returns a JSON-able dict: the triangle the pixel centre sees, its barycentrics and world
point, the normals (interpolated and face), for every shading point of the mode (the pixel's
point in Phong mode, the centroid or first vertex in flat, the three corners in Gouraud) and
every light L, R (or h), e, n·L, R·e, (R·e)^p and the three terms, their sum, the evaluator's
colour against the image's, and which candidate the image matched. The terms come from
``lighting.shade`` one light at a time (the formula lives there); the vectors beside them are
recomputed here only to be shown.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import compare, hit_vectors, lighting, raster
from .evaluate import KIND_NAMES
from .submission import encoder, evaluation_of, read_submission


def _v(x):
    return [float(c) for c in np.asarray(x, dtype=np.float64).reshape(-1)]


def _unit(v):
    n = float(np.linalg.norm(v))
    return np.asarray(v, float) / n if n > 0 else np.zeros(3)


def point_trace(scene, material, point: np.ndarray, normal: np.ndarray, eye: np.ndarray,
                weight: float) -> tuple[dict[str, Any], np.ndarray]:
    """The formula at one shading point, light by light.

    ``point`` (3,) world position (BU), ``normal`` (3,) and ``eye`` (3,) unit vectors (the
    normal as the mode shades with it, the eye vector towards the camera), ``weight`` the
    point's share of the pixel (1, or a Gouraud corner's barycentric). Returns the JSON-able
    trace (per light: L, R or h, n·L, R·e, the three terms and their sum) and the colour (3,),
    the terms summed over lights, unweighted. The terms are ``lighting.shade_material``'s.
    """
    lights = []
    total = np.zeros(3)
    for i, light in enumerate(scene.lights):
        terms = lighting.shade_material(point[None], normal[None], eye[None], material,
                                        lighting.pack_lights([light]), unit=True)
        if light.type == "SUN":
            L = light.direction
        else:
            L = _unit(light.position - point)
        ndl = float(normal @ L)
        entry = {"light": i, "type": "directional" if light.type == "SUN" else "point",
                 "L": _v(L), "n_dot_L": ndl, "lit": ndl > 0}
        if material.specular_model == "blinn":
            hvec = _unit(L + eye)
            base = float(normal @ hvec)
            entry.update({"H": _v(hvec), "n_dot_H": base})
        else:
            R = 2 * ndl * normal - L
            base = float(R @ eye)
            entry.update({"R": _v(R), "R_dot_e": base})
        entry["specular_power"] = float(max(base, 0.0) ** material.exponent) if ndl > 0 else 0.0
        parts = {"ambient": terms.ambient[0], "diffuse": terms.diffuse[0],
                 "specular": terms.specular[0]}
        entry.update({k: _v(v) for k, v in parts.items()})
        entry["sum"] = _v(sum(parts.values()))
        total += sum(parts.values())
        lights.append(entry)
    return {"point": _v(point), "n": _v(normal), "e": _v(eye), "weight": float(weight),
            "lights": lights, "sum": _v(total)}, total


def explain_pixel(handout, x: int, y: int, image_path=None, *, encoding=None) -> dict:
    """The trace of pixel (x, y) of ``handout`` (x column from the left, y row from the top),
    against the image at ``image_path`` when given. Raises ValueError outside the image."""
    w, h = handout.width, handout.height
    if not (0 <= x < w and 0 <= y < h):
        raise ValueError(f"--pixel {x} {y}: outside the {w}x{h} image (x 0..{w - 1} from the "
                         f"left, y 0..{h - 1} from the top)")
    ev = evaluation_of(handout)
    scene, geom, _ = ev.context
    flat = y * w + x
    out: dict[str, Any] = {"pixel": {"x": x, "y": y},
                           "window": {"x": x + 0.5, "y": h - y - 0.5}}
    t = int(ev.triangle[y, x])
    expected = np.asarray(ev.image[y, x], np.float64)
    if t < 0:
        out.update({"hit": None, "background": _v(scene.render.background)})
    else:
        o = int(np.searchsorted(geom.soup.offsets, t, side="right") - 1)
        ob = scene.objects[o]
        material = scene.materials[int(geom.material[t])]
        bary, point = raster.hits_at(scene.camera, geom.soup, np.array([t]), np.array([flat]),
                                     (0.5, 0.5))
        bary, point = bary[0], point[0]
        corners = geom.soup.world[t]
        cn = geom.corner_normal[t]
        face = geom.face_normal[t]
        mixed = bary @ cn
        n_pixel, e_pixel = hit_vectors.phong_normals(scene.camera, geom, np.array([t]), bary[None],
                                                 point[None])
        local = t - int(geom.soup.offsets[o])
        # handout corner k is scene corner order[k] (a first-vertex mesh was rotated on loading)
        order = [2, 0, 1] if material.flat_at == "provoking" else [0, 1, 2]
        out["hit"] = {
            "object": ob.name, "triangle": local, "shading": material.shading,
            "specular_model": material.specular_model,
            "corners": [_v(corners[k]) for k in order],
            "barycentric": _v(bary[order]), "point": _v(point),
            "n_interpolated": _v(mixed), "n_interpolated_unit": _v(n_pixel[0]),
            "n_face": _v(face), "e": _v(e_pixel[0]),
            "material": {"ka": _v(material.ambient), "kd": _v(material.diffuse),
                         "ks": _v(material.specular), "p": material.exponent}}
        points = []
        if material.shading == "phong":
            trace, _ = point_trace(scene, material, point, n_pixel[0], e_pixel[0], 1.0)
            points.append(dict(trace, where="the pixel's point"))
        elif material.shading == "flat":
            if material.flat_at == "provoking":
                p, n, where = corners[2], cn[2], "the first vertex"
            else:
                p, n, where = corners.mean(axis=0), face, "the centroid"
            e = hit_vectors.eye_vectors(scene.camera, p[None])[0]
            trace, _ = point_trace(scene, material, p, n, e, 1.0)
            points.append(dict(trace, where=where))
        else:
            for k in order:
                e = hit_vectors.eye_vectors(scene.camera, corners[k][None])[0]
                trace, _ = point_trace(scene, material, corners[k], cn[k], e, bary[k])
                points.append(dict(trace, where=f"corner {order.index(k)}"))
        out["shading_points"] = points
        out["sum"] = _v(sum(np.asarray(p["sum"]) * p["weight"] for p in points))
    out["expected"] = _v(expected)
    cand = ev.candidates
    rows = np.flatnonzero(cand.pixel == flat)
    out["candidates"] = [{"kind": KIND_NAMES.get(int(cand.kind[r]), str(int(cand.kind[r]))),
                          "triangle": int(cand.triangle[r]), "color": _v(cand.image[r])}
                         for r in rows]
    if image_path is not None:
        sub = read_submission(image_path, encoding)
        enc = encoder(sub.space)
        got = np.asarray(sub.rgb[y, x], np.float64)
        values = [expected] + [cand.image[r] for r in rows]
        errors = [float(np.abs(got - enc(v[None])[0]).max()) for v in values]
        best = int(np.argmin(errors))
        j = compare.judge(sub.rgb[y:y + 1, x:x + 1], enc(expected[None, None]))
        out["image"] = {"path": str(sub.path), "space": sub.space, "got": _v(got),
                        "expected_display": _v(enc(expected[None])[0]),
                        "error": errors[best], "tolerance": sub.tolerance,
                        "within": errors[best] <= sub.tolerance,
                        "matched": "nearest hit" if best == 0 else
                        out["candidates"][best - 1]["kind"],
                        "error_to_nearest_hit": float(j.primary[0, 0])}
    return out


def format_trace(trace):
    """The trace as text lines for the terminal."""
    def f(v):
        return "(" + ", ".join(f"{c:.6g}" for c in v) + ")"

    p = trace["pixel"]
    lines = [f"pixel x={p['x']} y={p['y']} (window {trace['window']['x']}, "
             f"{trace['window']['y']})"]
    hit = trace.get("hit")
    if hit is None:
        lines.append(f"  background {f(trace['background'])}")
    else:
        lines += [f"  triangle {hit['triangle']} of {hit['object']!r}, {hit['shading']} "
                  f"shading, {hit['specular_model']} specular",
                  f"  barycentric {f(hit['barycentric'])}, point {f(hit['point'])}",
                  f"  n interpolated {f(hit['n_interpolated'])} -> unit "
                  f"{f(hit['n_interpolated_unit'])}; face n {f(hit['n_face'])}",
                  f"  e {f(hit['e'])}"]
        for sp in trace["shading_points"]:
            lines.append(f"  at {sp['where']} {f(sp['point'])} (weight {sp['weight']:.6g}): "
                         f"n {f(sp['n'])}, e {f(sp['e'])}")
            for li in sp["lights"]:
                spec = (f"R {f(li['R'])}, R.e {li['R_dot_e']:.6g}" if "R" in li
                        else f"H {f(li['H'])}, n.H {li['n_dot_H']:.6g}")
                lines.append(f"    light {li['light']} ({li['type']}): L {f(li['L'])}, "
                             f"n.L {li['n_dot_L']:.6g}, {spec}, pow {li['specular_power']:.6g}")
                lines.append(f"      ambient {f(li['ambient'])} + diffuse {f(li['diffuse'])} "
                             f"+ specular {f(li['specular'])} = {f(li['sum'])}")
            lines.append(f"    sum {f(sp['sum'])}")
        lines.append(f"  sum {f(trace['sum'])}")
    lines.append(f"  expected {f(trace['expected'])} (linear)")
    for c in trace["candidates"]:
        lines.append(f"  candidate: {c['kind']}, triangle {c['triangle']}, {f(c['color'])}")
    img = trace.get("image")
    if img is not None:
        verdict = "within" if img["within"] else "BEYOND"
        lines.append(f"  got {f(img['got'])} ({img['space']}), expected "
                     f"{f(img['expected_display'])}: error {img['error']:.3g} {verdict} "
                     f"{img['tolerance']:.3g}, matched {img['matched']}")
    return lines
