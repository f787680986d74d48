"""What every hard case must show on the evaluator side (docs/hard-cases.md), as reusable functions.

Used on the pure scenes (tests/test_hard_cases.py) and on the scenes the add-on exported from
Blender (tests/blender/test_hard_cases_blender.py).
"""

from __future__ import annotations

import numpy as np

from blender_phong.tolerances import HIGH_PRECISION_AGREEMENT

from .reference import Reference

#: Sampled pixels per evaluation for the high-precision comparison.
OBJECT_SAMPLES = 240
BACKGROUND_SAMPLES = 40


def term_bounds(scene):
    """(materials, 3 terms, 3) upper bounds: Σ_l c_l / k_c · k for k = k_a, k_d, k_s (the
    attenuation and the spot cone never exceed 1/k_c, and max(·, 0)^p ≤ 1)."""
    c = np.zeros(3)
    for light in scene.lights:
        kc = 1.0 if light.attenuation is None else float(light.attenuation[0])
        c = c + light.radiance / kc
    return np.array([[c * m.ambient, c * m.diffuse, c * m.specular] for m in scene.materials])


def check_finite_and_bounds(scene, ev):
    """No NaN or inf anywhere; every term in [0, its bound] on every covered pixel."""
    for name in ("image", "ambient", "diffuse", "specular"):
        arr = getattr(ev, name)
        assert np.isfinite(arr).all(), f"{name} has NaN or inf"
    bounds = term_bounds(scene)
    mats = np.concatenate([np.asarray(ob.materials)[ob.material_index] for ob in scene.objects]) \
        if scene.objects else np.zeros(0, int)
    cov = ev.coverage & (ev.triangle >= 0)
    m = mats[ev.triangle[cov]]
    for k, name in enumerate(("ambient", "diffuse", "specular")):
        arr = getattr(ev, name)[cov]
        assert (arr >= 0).all(), f"{name} < 0"
        limit = bounds[m, k] * (1 + 1e-12)
        assert (arr <= limit).all(), f"{name} above its bound Σ c_l k: {(arr - limit).max():.3g}"


def sample_pixels(ev, probes=(), seed=0):
    """(x, y) pixels for the reference: non-edge object pixels, non-edge background pixels and
    the case's probe pixels."""
    rng = np.random.default_rng(seed)
    picks = []
    for mask, k in ((ev.coverage & ~ev.edge, OBJECT_SAMPLES),
                    (~ev.coverage & ~ev.edge, BACKGROUND_SAMPLES)):
        ys, xs = np.nonzero(mask)
        take = rng.choice(len(xs), size=min(k, len(xs)), replace=False) if len(xs) else []
        picks += [(int(xs[i]), int(ys[i])) for i in take]
    return list(dict.fromkeys(list(probes) + picks))


def compare_with_reference(scene, ev, pixels):
    """Max abs difference (over the three terms) between the evaluation and the longdouble
    reference on ``pixels``; asserts the hit triangle agrees. Returns (max_diff, n_object,
    n_background)."""
    ref = Reference(scene)
    worst, n_obj, n_bg = 0.0, 0, 0
    for x, y in pixels:
        s = ref.pixel(x, y)
        if s is None:
            assert ev.triangle[y, x] == -1, f"pixel {(x, y)}: the evaluator hits triangle " \
                f"{ev.triangle[y, x]}, the reference nothing"
            n_bg += 1
            continue
        assert ev.triangle[y, x] == s.triangle, f"pixel {(x, y)}: evaluator triangle " \
            f"{ev.triangle[y, x]}, reference {s.triangle}"
        n_obj += 1
        for name in ("ambient", "diffuse", "specular"):
            d = np.abs(getattr(ev, name)[y, x].astype(np.longdouble) - getattr(s, name)).max()
            worst = max(worst, float(d))
            assert d <= HIGH_PRECISION_AGREEMENT, f"pixel {(x, y)} {name}: evaluator " \
                f"{getattr(ev, name)[y, x]}, reference {getattr(s, name)} (|d| = {float(d):.3g})"
    return worst, n_obj, n_bg
