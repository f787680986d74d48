"""The bounds on what an input may ask for, each derived or measured, in one place.

Every entry point checks an input against these before any work starts (a render, an
allocation, a file written), so a refusal is one line naming the field, the value and the
bound (docs/bad-input.md lists them with their messages and tests):

- image size: at most :data:`MAX_SIDE` pixels a side, at least :data:`MIN_RENDER_SIDE` for a
  Blender render;
- memory: one fixed cap, :data:`MEMORY_CAP`, on what one evaluation, one Verify or compare,
  and one read of an image or NPZ may need (estimated before anything is allocated), never
  the memory that happens to be free;
- anti-aliasing samples: a square number (the evaluator supersamples a √N × √N grid) up to
  :data:`MAX_SAMPLES`;
- values that keep the formula finite: :func:`formula_bound` ≤ :data:`FORMULA_MAX` (float64, the
  evaluator) or the render's own float format (:data:`RENDER_FORMULA_MAX`), and world
  coordinates up to :data:`MAX_COORDINATE`;
- memory read from headers before allocating (NPZ members, EXR windows): at most
  :data:`MEMORY_CAP` (:func:`memory_refusal`).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

#: Blender's largest render size, pixels a side (``RenderSettings.resolution_x`` hard maximum);
#: it silently clamps anything larger, so the study refuses it instead. The evaluator takes the
#: same bound for scene files, which also keeps every pixel count well inside int64.
MAX_SIDE = 65536

#: The most memory one evaluation, one Verify or compare (the evaluation, the render's rows,
#: the verdict and the report's images, band by band), and one read of an image or NPZ may
#: need: a fixed bound, the same on every machine and at every moment, so no input can make
#: a process (a test, Blender's own behind the Verify button, a user's shell beside their other
#: work) grow past it. The command line evaluates, judges and writes band by band, so its
#: memory does not grow with the image (docs/performance.md: 10000 x 10000 in about what
#: 1920 x 1080 needs); what still grows is the per-triangle set-up (~1 kB a triangle), an
#: anti-aliased evaluation (whole sample passes, ~540 B a pixel) and a whole-image read.
#: 4 GiB holds the largest study measured (3840 x 2160 with a million triangles: 1.5 GB) with
#: room for three times its triangles, and fits beside Blender on an 8 GB machine.
MEMORY_CAP = 4 * 2**30

#: What :data:`MEMORY_CAP` bounds, for the messages that name it.
CAP_SCOPE = "one evaluation, Verify or file read may use (blender_phong.limits.MEMORY_CAP)"

#: Bytes of memory one image pixel costs when the whole image is held (``evaluate.evaluate``,
#: and every anti-aliased evaluation): the outputs (image and three terms, float64; ids;
#: masks) are ~120 B/pixel. Evaluated band by band (``evaluate.bands``) a pixel costs nothing
#: that stays: everything else is bounded by a strip (``raster.STRIP_PIXELS``) per thread.
#: Measured (benchmarks/bench_evaluator.py, benchmarks/memory_peak.py, peak RSS):
#: docs/performance.md.
BYTES_PER_PIXEL = 160

#: Fixed overhead: the interpreter with numpy, and per worker thread one strip's temporaries.
BYTES_FIXED = 200 * 2**20
BYTES_PER_THREAD = 200 * 2**20


def estimate_bytes(scene, whole=False):
    """Estimated peak memory (bytes) of evaluating ``scene`` (its camera's resolution, objects'
    triangles and render's aa_samples are read): band by band (``evaluate.bands``, what the
    command line does), or with ``whole`` the whole image at once (``evaluate.evaluate``).
    Anti-aliased, both hold the whole image."""
    from . import raster, transform

    w, h = transform.image_size(scene.camera)
    tris = sum(len(ob.triangles) for ob in scene.objects)
    # per triangle: world/camera corners, coefficients, normals (~ 1 kB with temporaries);
    # anti-aliased, the four terms' sums and envelopes (16 more (H, W, 3) float64 arrays)
    aa = scene.render.aa_samples > 1
    per_pixel = (BYTES_PER_PIXEL if whole or aa else 0) + (16 * 24 if aa else 0)
    # each busy thread holds one strip's temporaries; an image smaller than a strip, less
    rows = max(1, raster.STRIP_PIXELS // max(w, 1))
    busy = min(raster.threads(), -(-h // rows))
    per_thread = BYTES_PER_THREAD * min(1.0, w * h / raster.STRIP_PIXELS)
    return int(BYTES_FIXED + busy * per_thread + w * h * per_pixel + tris * 1024)

#: Blender's smallest render size, pixels a side (the same property's hard minimum): it silently
#: raises anything smaller.
MIN_RENDER_SIDE = 4

#: The most anti-aliasing samples a study asks for: 64 × 64 per pixel. The evaluator's work grows
#: with N (it shades every sample), so a million samples would run for days.
MAX_SAMPLES = 64 * 64

FLOAT64_MAX = float(np.finfo(np.float64).max)
FLOAT32_MAX = float(np.finfo(np.float32).max)

#: The largest Verify/compare tolerance: no two finite float32 images differ by more than twice
#: this, so a larger one would judge nothing (and the heat-map's log scale spans decades around
#: it, which must stay finite).
MAX_TOLERANCE = FLOAT32_MAX

#: Blender's largest pixel aspect ratio (``RenderSettings.pixel_aspect_x`` hard maximum).
MAX_PIXEL_ASPECT = 200.0

#: Largest finite value of each image format: Cycles writes float32; EEVEE accumulates in half
#: float (docs/architecture.md, blender-facts), so above 65504 its pixels overflow to inf; the
#: evaluator computes in float64 and writes its EXR in float32.
FILM_MAX = {"cycles": FLOAT32_MAX, "eevee": float(np.finfo(np.float16).max),
            "evaluator": FLOAT64_MAX, "exr": FLOAT32_MAX}

_FILM_NAMES = {"cycles": "a Cycles render (float32)", "eevee": "EEVEE's half-float film",
               "evaluator": "float64", "exr": "an EXR image (float32)"}

#: The formula's bound must stay under half the format's largest value: each of the at most
#: 3 · (lights) additions rounds up by at most 2⁻⁵³ (2⁻²⁴ in float32) relative, which can never
#: double a sum.
HEADROOM = 0.5

#: :func:`formula_bound` must not exceed this for the evaluator (float64).
FORMULA_MAX = HEADROOM * FLOAT64_MAX

#: ... nor this for a render in each engine.
RENDER_FORMULA_MAX = {engine: HEADROOM * top for engine, top in FILM_MAX.items()}

#: Largest world coordinate (|x|, |y|, |z| of vertices after M, of lights and of the camera).
#: Derived from the deepest product the evaluator forms: the rasteriser's N · v0 with
#: N = (v1 − v0) × (v2 − v0) for camera-space corners v_i. With world coordinates ≤ X the camera
#: sits within √3 X of the origin and so does a vertex, so |v_i| ≤ 2√3 X (the camera's scale is
#: dropped: C⁻¹ is a rotation and a translation), |v_j − v_i| ≤ 4√3 X, |N| ≤ 48 X² and
#: |N · v0| ≤ 96√3 X³; keeping that under HEADROOM · max gives X ≈ 8.1e101. Every other product
#: is of lower degree (distances squared, 12 X², in the attenuation), so it stays finite too.
MAX_COORDINATE = (HEADROOM * FLOAT64_MAX / (96.0 * math.sqrt(3.0))) ** (1.0 / 3.0)


def formula_bound(lights, materials):
    """The largest value any channel of the formula can take in a scene.

    I = Σ_l c_l · a_l · (k_a + k_d · max(n·L, 0) + k_s · max(R·e, 0)^p) with max(n·L, 0) ≤ 1,
    max(R·e, 0)^p ≤ 1 (the base is clamped to [0, 1]) and a_l = 1 / (k_c + k_l d + k_q d²)
    ≤ 1 / k_c, so every channel is at most Σ_l max(colour_l · intensity_l) / k_c,l ·
    max over materials of max(k_a + k_d + k_s); every partial result the evaluator forms
    (c_l, c_l · a_l, a term, a running sum) is at most that as well.

    lights : objects with ``color`` (3,), ``intensity`` and ``attenuation`` ((3,) or None:
        k_c = 1); materials : objects with ``ambient``, ``diffuse``, ``specular`` (3,).
    Computed in float64 in the evaluator's order, so an overflow on the way gives inf.
    """
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        radiance = 0.0
        for light in lights:
            c = np.asarray(light.color, dtype=np.float64) * float(light.intensity)
            kc = 1.0 if light.attenuation is None else float(light.attenuation[0])
            # k_c = 0: the light is infinite at its own position
            radiance += float(np.max(c)) / kc if kc > 0.0 else math.inf
        k = 0.0
        for m in materials:
            s = (np.asarray(m.ambient, dtype=np.float64) + np.asarray(m.diffuse, dtype=np.float64)
                 + np.asarray(m.specular, dtype=np.float64))
            k = max(k, float(np.max(s)))
        bound = radiance * k
    # inf · 0 (an infinite light on black materials) is NaN here and in the evaluator alike
    return math.inf if math.isnan(bound) else bound


def formula_refusal(lights, materials, engine="evaluator"):
    """Why the formula could overflow in ``engine``'s number format, or None."""
    bound = formula_bound(lights, materials)
    top = RENDER_FORMULA_MAX[engine]
    if bound <= top:
        return None
    film = _FILM_NAMES[engine]
    return (f"light intensities and colours times the material coefficients can reach "
            f"{bound:.3g}, more than {film} holds ({top:.3g}, half its largest value): lower "
            f"the light intensity or colour, or the material's coefficients, or raise the "
            f"attenuation's k_c")


def image_refusal(scene, engine):
    """Why an image of ``scene`` could hold a value ``engine``'s format cannot (the formula on
    the objects, the background elsewhere), or None."""
    top = RENDER_FORMULA_MAX[engine]
    background = float(np.max(scene.render.background))
    if background > top:
        return (f"render.background reaches {background:.3g}, more than "
                f"{_FILM_NAMES[engine]} holds ({top:.3g}, half its largest value): lower it")
    return formula_refusal(scene.lights, scene.materials, engine)


def projection_refusal(camera):
    """Why ``camera``'s projection cannot be computed (axes that are not independent once
    normalised, a view plane of zero or infinite size, a P or D with an entry that is not
    finite), or None. The fields are each within bounds by then; this catches the
    combinations (a huge lens on a tiny sensor, a sheared camera...)."""
    from . import transform

    with np.errstate(all="ignore"):
        try:
            C_inv = transform.camera_inverse(camera.matrix_world)
        except np.linalg.LinAlgError:
            C_inv = None
        if C_inv is None or not np.isfinite(C_inv).all():
            return ("matrix_world: its axes, each scaled to unit length as Blender does for a "
                    "camera, are not independent (a shear or an overflowing axis): give the "
                    "camera a rotation and a position")
        try:
            xmin, xmax, ymin, ymax = transform.viewplane(camera)
            P, D = transform.P_matrix(camera), transform.D_matrix(camera)
        except (ZeroDivisionError, OverflowError):
            return ("its lens, sensor, clip distances, shift and pixel aspect give no view "
                    "plane float64 can hold: use values nearer to a real camera's")
        sizes = (xmax - xmin, ymax - ymin)
        if not (all(math.isfinite(s) and s > 0 for s in sizes) and np.isfinite(P).all()
                and np.isfinite(D).all() and P[0, 0] != 0 and P[1, 1] != 0):
            return (f"its lens, sensor, clip distances, shift and pixel aspect give a view plane "
                    f"of {sizes[0]:.3g} x {sizes[1]:.3g} BU, a projection float64 cannot "
                    f"hold: use values nearer to a real camera's")
    return None


def coordinate_refusal(what, values):
    """Why world coordinates ``values`` ((..., 3), float64) are out of bounds, or None.

    what : what they are, for the message (e.g. ``objects['Sphere'] (world positions)``).
    """
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return None
    with np.errstate(invalid="ignore"):
        top = float(np.max(np.abs(values)))
    if not math.isfinite(top):
        return f"{what}: a coordinate is not finite (NaN or inf)"
    if top > MAX_COORDINATE:
        return (f"{what}: a coordinate reaches {top:.3g}, more than the {MAX_COORDINATE:.2g} the "
                f"evaluator can rasterise in float64: scale the scene down")
    return None


def samples_refusal(name, n):
    """Why ``n`` anti-aliasing samples cannot be studied, or None (``name``: the field)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        return f"{name}: expected a whole number >= 1, got {n!r}"
    if n > MAX_SAMPLES:
        return (f"{name}: {n} samples is more than the {MAX_SAMPLES} (64 × 64) a study takes: "
                f"use a square number up to {MAX_SAMPLES}")
    if math.isqrt(n) ** 2 != n:
        return (f"{name}: expected a square number (1, 4, 9, 16, ...) so the evaluator can "
                f"supersample a grid, got {n}")
    return None


def side_refusal(name, n, minimum=1):
    """Why an image side of ``n`` pixels is out of bounds, or None."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        return f"{name}: expected a whole number of pixels, got {n!r}"
    if n < minimum:
        why = " (Blender renders at least that)" if minimum == MIN_RENDER_SIDE else ""
        return f"{name}: expected at least {minimum} pixels{why}, got {n}"
    if n > MAX_SIDE:
        return (f"{name}: {n} pixels is more than Blender renders ({MAX_SIDE} a side): lower it "
                f"to {MAX_SIDE} or less")
    return None


def memory_refusal(what, need, cap=None):
    """Why ``need`` bytes for ``what`` are more than :data:`MEMORY_CAP` (or ``cap``), or
    None."""
    cap = MEMORY_CAP if cap is None else cap
    if need <= cap:
        return None
    return f"{what} needs {need / 2**30:.3g} GiB, more than the {cap / 2**30:g} GiB {CAP_SCOPE}"


def evaluation_refusal(width, height, triangles, samples=1, cap=None):
    """Why verifying a ``width`` × ``height`` image of ``triangles`` triangles with ``samples``
    anti-aliasing samples would need more than :data:`MEMORY_CAP` (:func:`estimate_bytes`
    of the band-by-band evaluation Verify makes, checked before rendering so that a render is
    never made that cannot be verified), or None."""
    # the shape of a scene, as estimate_bytes reads it (tests/test_scene.py checks that the two
    # agree on a real scene)
    shape = SimpleNamespace(camera=SimpleNamespace(resolution_x=width, resolution_y=height,
                                                   resolution_percentage=100),
                            objects=[SimpleNamespace(triangles=range(triangles))],
                            render=SimpleNamespace(aa_samples=samples))
    shown = f", {triangles} triangles" if triangles else ""
    return memory_refusal(f"evaluating {width}x{height} pixels ({width * height / 1e6:.1f} "
                          f"Mpixel{shown})", estimate_bytes(shape), cap)


def is_singular(linear):
    """Whether a 3 × 3 linear map is singular (a zero scale) for the evaluator: its normal
    matrix (M⁻¹)ᵀ cannot be formed. |det| is compared in log space, so a large scale (whose
    determinant overflows) is not mistaken for a zero one."""
    sign, logdet = np.linalg.slogdet(np.asarray(linear, dtype=np.float64))
    return bool(sign == 0 or not math.isfinite(logdet) or logdet < math.log(1e-300))
