"""How good a cell is: the exact-sphere ground truth, the error metrics against it, the
lighting evaluations a mode costs, the equal-error comparison and the sanity checks a run
should bear out.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from blender_phong import rays
from blender_phong.cost import lighting_evaluations

from .plan import MODES
from .scenes import SPHERE_CENTRE, SPHERE_RADIUS

#: One step of an 8-bit display value.
ONE_STEP = 1.0 / 255.0


@dataclass
class Truth:
    """The analytic reference: image (H, W, 3) linear RGB, coverage (H, W) bool."""

    image: np.ndarray
    coverage: np.ndarray
    seconds: float


def analytic_sphere(scene, centre=SPHERE_CENTRE, radius=SPHERE_RADIUS):
    """The exact sphere (centre, radius) shaded per pixel with ``scene``'s camera, lights and
    first material (:func:`blender_phong.rays.shade_sphere`), timed."""
    t0 = time.perf_counter()
    image, coverage = rays.shade_sphere(scene.camera, scene.lights, scene.materials[0], centre,
                                        radius)
    return Truth(image=image, coverage=coverage, seconds=time.perf_counter() - t0)


def error_metrics(image, coverage, truth):
    """Error of ``image`` (H, W, 3) against the :class:`Truth` over pixels both cover.

    Returns rmse and max over every channel of those pixels, share_off (pixels whose largest
    channel error exceeds 1/255), pixels (how many were judged) and silhouette_px (pixels
    covered by exactly one of the two: the outline the mesh gets wrong).
    """
    both = coverage & truth.coverage
    n = int(both.sum())
    if n == 0:
        return {"rmse": None, "max": None, "share_off": None, "pixels": 0,
                "silhouette_px": int((coverage ^ truth.coverage).sum())}
    err = np.abs(np.asarray(image, dtype=np.float64)[both] - truth.image[both])
    return {"rmse": float(np.sqrt(np.mean(err * err))), "max": float(err.max()),
            "share_off": float(np.mean(err.max(axis=-1) > ONE_STEP)), "pixels": n,
            "silhouette_px": int((coverage ^ truth.coverage).sum())}


def render_coverage(render):
    """Object pixels of a render read by :func:`blender_phong.imageio.read_render`: the
    non-black ones. Alpha cannot tell (the film is opaque: alpha is 1 on the world too), but
    the world is black and the sweep's material has k_a > 0, so every object pixel is lit."""
    return np.any(render.rgb > 0, axis=-1)


def bleeding(image, mask):
    """How much colour the white surfaces show: mean |R − G| / (R + G + B) over ``mask`` (a
    white surface under white-ish light shows nearly none without bounces)."""
    px = np.asarray(image, dtype=np.float64)[mask]
    s = px.sum(axis=-1)
    ok = s > 1e-6
    if not ok.any():
        return None
    return float(np.mean(np.abs(px[ok, 0] - px[ok, 1]) / s[ok]))


def mode_evaluations(mode, triangles, pixels, backend="nodes"):
    """Lighting evaluations a cell costs: :func:`blender_phong.cost.lighting_evaluations`, the one
    home of the cost model (the comparison sheets label their tiles with it too)."""
    return lighting_evaluations(mode, triangles, pixels, backend)


def pixel_material(scene, ev):
    """Scene material index of the triangle every pixel shows (−1 for none)."""
    mats = np.concatenate([ob.triangle_materials for ob in scene.objects])
    out = np.full(ev.triangle.shape, -1, dtype=np.int64)
    hit = ev.triangle >= 0
    out[hit] = mats[ev.triangle[hit]]
    return out


def _loglog(x0, y0, x1, y1, y):
    """x where the log-log segment (x0, y0)–(x1, y1) reaches y."""
    t = (math.log(y) - math.log(y0)) / (math.log(y1) - math.log(y0))
    return math.exp(math.log(x0) + t * (math.log(x1) - math.log(x0)))


def _at(points, x):
    """The log-log interpolation of sorted (x, y) points at x (None outside them)."""
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        if x0 <= x <= x1:
            if x1 == x0:
                return y0
            t = (math.log(x) - math.log(x0)) / (math.log(x1) - math.log(x0))
            return math.exp(math.log(y0) + t * (math.log(y1) - math.log(y0)))
    return None


def equal_error(rows, config="nodes/cycles", against=("gouraud", "flat")):
    """For every Phong cell of ``config``: the triangle count at which each mode in ``against``
    first reaches the same RMSE (log-log interpolation between the sweep's levels; None when it
    does not within the sweep), and the render times there. Returns a list of dicts."""
    ok = [r for r in rows if r["config"] == config and r.get("rmse") and r.get("render_s")]
    out = []
    for p in sorted({r["exponent"] for r in ok}):
        curves = {m: sorted((r["triangles"], r["rmse"], r["render_s"]) for r in ok
                            if r["mode"] == m and r["exponent"] == p) for m in MODES}
        for tris, err, secs in curves["phong"]:
            entry = {"exponent": p, "phong_triangles": tris, "phong_rmse": err,
                     "phong_render_s": secs,
                     "largest_triangles": max(t for c in curves.values() for t, _, _ in c)}
            for mode in against:
                c = curves[mode]
                need = None
                if c and c[0][1] <= err:
                    need = c[0][0]
                for (t0, e0, _), (t1, e1, _) in zip(c, c[1:]):
                    if need is None and e0 > err >= e1:
                        need = _loglog(t0, e0, t1, e1, err)
                entry[f"{mode}_triangles"] = need
                entry[f"{mode}_render_s"] = (None if need is None else
                                             _at([(t, s_) for t, _, s_ in c], need))
                entry[f"{mode}_over_phong_triangles"] = None if need is None else need / tris
            out.append(entry)
    return out


def sanity(rows, config="nodes/cycles"):
    """The claims the sweep should bear out, as {claim: (ok, detail)}: error decreases with
    tessellation for flat and Gouraud, Phong beats Gouraud at every level, all times > 0."""
    checks = {}
    ok_rows = [r for r in rows if r["config"] == config and r.get("rmse") is not None]
    for mode in ("flat", "gouraud"):
        bad = []
        for p in sorted({r["exponent"] for r in ok_rows}):
            seq = sorted((r["triangles"], r["rmse"]) for r in ok_rows
                         if r["mode"] == mode and r["exponent"] == p)
            bad += [f"p={p:g}: {a[0]}→{b[0]} triangles {a[1]:.3g}→{b[1]:.3g}"
                    for a, b in zip(seq, seq[1:]) if not b[1] < a[1]]
        checks[f"{mode} error decreases with tessellation"] = (not bad, "; ".join(bad))
    bad = []
    for r in ok_rows:
        if r["mode"] != "phong":
            continue
        g = [x for x in ok_rows if x["mode"] == "gouraud" and x["exponent"] == r["exponent"]
             and x["level"] == r["level"]]
        if g and not r["rmse"] < g[0]["rmse"]:
            bad.append(f"p={r['exponent']:g}, {r['triangles']} triangles: phong "
                       f"{r['rmse']:.3g} >= gouraud {g[0]['rmse']:.3g}")
    checks["phong error below gouraud at equal tessellation"] = (not bad, "; ".join(bad))
    failed = [f"{r['config']} {r['mode']} p={r['exponent']:g} L{r['level']}" for r in rows
              if r.get("error")]
    checks["every cell rendered"] = (not failed, "; ".join(failed[:5]))
    times = [(r["config"], k, r.get(k)) for r in rows for k in ("render_s", "evaluator_s")
             if k in r and r.get("error") is None]
    bad = [f"{c} {k}={v}" for c, k, v in times if not (v is not None and v > 0)]
    checks["every time positive"] = (not bad, "; ".join(bad[:5]))
    return checks


def main_config(rows):
    """The configuration the checks and the equal-error table are about: nodes/cycles when it
    ran, else the evaluator."""
    return "nodes/cycles" if any(r["config"] == "nodes/cycles" for r in rows) else "evaluator"


def add_checks(rows, summary):
    config = main_config(rows)
    summary["checked_config"] = config
    summary["sanity"] = {k: {"ok": v[0], "detail": v[1]}
                         for k, v in sanity(rows, config).items()}
    summary["equal_error"] = equal_error(rows, config)

