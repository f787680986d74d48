"""Whole-image evaluation: what the lecture's formula says every pixel of a study render is.

``evaluate(scene)`` rasterises the scene's pixel centres (``raster``), shades the hits with the
material's mode (``shading``) and the Phong model (``lighting``), and returns the image with its
three terms, coverage, edge mask and ids.

Anti-aliasing: with ``scene.render.aa_samples = N > 1`` (N a square, s = √N) every pixel is
sampled on the regular s × s grid at offsets ((k + 0.5)/s, (l + 0.5)/s), k, l = 0 … s−1, from its
bottom-left corner, and the samples are averaged (a box filter), one full-image pass per offset
so memory does not grow with N. Cycles' own sample positions differ (a low-discrepancy pattern
and a pixel filter), so AA results agree only away from edges and strong gradients.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import lighting, raster, shading, transform

#: Bytes of memory one image pixel costs, measured (benchmarks/bench_evaluator.py, peak RSS at
#: 1920×1080, 100k triangles, 38 % of the frame covered, 4 lights: 986 MB ≈ 475 B/pixel), rounded
#: up; see docs/performance.md.
BYTES_PER_PIXEL = 600

#: Fixed overhead: the interpreter with numpy, and one rasteriser batch (raster.CHUNK cells).
BYTES_FIXED = 200 * 2**20


class ResolutionTooLarge(MemoryError):
    """The requested image would not fit in the memory available; the message says how much."""


@dataclass
class Evaluation:
    """Result of :func:`evaluate`; images are (H, W, ...) top row first, linear RGB float64.

    image : background where nothing is hit
    ambient, diffuse, specular : the three terms (zero where nothing is hit); image = their sum
        on covered pixels
    coverage : object pixels (any sample hit)
    edge : pixels a renderer may legitimately shade differently: from the neighbouring triangle or
        object (raster edges, silhouettes), or on either side of a float32 terminator tie
    ambiguous : the terminator ties alone (see :func:`shading._ties`), for reports
    triangle, object : ids of the hit at the (centre) sample, −1 for none
    timings : seconds per stage
    evaluations : lighting evaluations by kind: triangles (flat), corners (gouraud), pixels (phong)
    """

    image: np.ndarray
    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    coverage: np.ndarray
    edge: np.ndarray
    triangle: np.ndarray
    object: np.ndarray
    ambiguous: np.ndarray = None
    timings: dict = field(default_factory=dict)
    evaluations: dict = field(default_factory=dict)


def sample_offsets(aa_samples):
    """The s × s grid of sample offsets inside a pixel, s = √aa_samples, as (ox, oy) pairs.
    The sample whose ids are reported comes first: the centre for odd s, the one just up and
    right of it for even s."""
    s = math.isqrt(aa_samples)
    grid = [((k + 0.5) / s, (l + 0.5) / s) for l in range(s) for k in range(s)]
    first = (s // 2) * s + s // 2
    return [grid[first]] + grid[:first] + grid[first + 1:]


def estimate_bytes(scene):
    """Estimated peak memory (bytes) of :func:`evaluate` for this scene."""
    w, h = transform.image_size(scene.camera)
    tris = sum(len(ob.triangles) for ob in scene.objects)
    # per triangle: world/camera corners, coefficients, normals (~ 1 kB with temporaries)
    return BYTES_FIXED + w * h * BYTES_PER_PIXEL + tris * 1024


def available_bytes():
    """MemAvailable from /proc/meminfo in bytes, or None where that file does not exist."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def check_memory(scene):
    """Raise :class:`ResolutionTooLarge` before allocating anything if the evaluation would not
    fit in the available memory."""
    need = estimate_bytes(scene)
    have = available_bytes()
    if have is not None and need > have:
        w, h = transform.image_size(scene.camera)
        raise ResolutionTooLarge(
            f"resolution {w}x{h} ({w * h / 1e6:.1f} Mpixel) needs about {need / 2**30:.1f} GiB "
            f"to evaluate, but only {have / 2**30:.1f} GiB is available (MemAvailable): lower "
            f"camera.resolution_percentage or the resolution")


def evaluate(scene, progress=None):
    """Evaluate a :class:`blender_phong.scene.Scene`.

    progress : optional callable(done, total), called as work completes (units are arbitrary)
    returns : :class:`Evaluation`
    """
    check_memory(scene)
    t_start = time.perf_counter()
    timings = {"prepare": 0.0, "raster": 0.0, "shading": 0.0}
    geom = shading.prepare(scene)
    lights = lighting.pack_lights(scene.lights)
    timings["prepare"] = time.perf_counter() - t_start

    w, h = transform.image_size(scene.camera)
    offsets = sample_offsets(scene.render.aa_samples)
    passes = len(offsets)
    per_pass = 100
    background = scene.render.background
    # ambient, diffuse, specular, image
    sums = [np.zeros((h, w, 3)) for _ in range(4)] if passes > 1 else None
    hits = np.zeros((h, w), dtype=np.int64)
    edge = np.zeros((h, w), dtype=bool)
    ambiguous = np.zeros((h, w), dtype=bool)
    mixed = np.zeros((h, w), dtype=bool)
    counts = {"triangles": 0, "corners": 0, "pixels": 0}
    triangle = obj = None

    for p, offset in enumerate(offsets):
        def raster_progress(done, total, p=p):
            if progress is not None and total:
                progress(p * per_pass + int(80 * done / total), passes * per_pass)

        t0 = time.perf_counter()
        rast = raster.rasterize(scene.camera, geom.soup, offset=offset, progress=raster_progress)
        t1 = time.perf_counter()
        terms, n, ties = shading.shade_pixels_with_ties(scene, geom, rast, lights)
        t2 = time.perf_counter()
        timings["raster"] += t1 - t0
        timings["shading"] += t2 - t1
        for k in counts:
            counts[k] += n[k]
        cov = rast.coverage
        total = terms.ambient + terms.diffuse + terms.specular
        total[~cov] = background
        if passes == 1:                      # no accumulation: saves four full-image adds
            sums = [terms.ambient, terms.diffuse, terms.specular, total]
        else:
            for acc, x in zip(sums, (terms.ambient, terms.diffuse, terms.specular, total)):
                acc += x
        hits += cov
        edge |= rast.edge
        ambiguous |= ties
        if triangle is None:
            triangle, obj = rast.triangle, rast.object
        else:
            mixed |= rast.object != obj
        if progress is not None:
            progress((p + 1) * per_pass, passes * per_pass)

    ambient, diffuse, specular, image = (x / passes if passes > 1 else x for x in sums)
    coverage = hits > 0
    if passes > 1:
        # samples that disagree on what the pixel shows (partly covered, or two objects): the
        # average depends on the sample pattern, which differs from the renderer's
        edge |= mixed | (coverage & (hits < passes))
    edge |= ambiguous
    timings["total"] = time.perf_counter() - t_start
    return Evaluation(image=image, ambient=ambient, diffuse=diffuse, specular=specular,
                      coverage=coverage, edge=edge, triangle=triangle, object=obj,
                      ambiguous=ambiguous,
                      timings=timings, evaluations=counts)
