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


#: Candidate kinds (``Candidates.kind``).
BAND, BEHIND, TIE = 1, 2, 3
KIND_NAMES = {BAND: "edge band", BEHIND: "behind an open edge", TIE: "terminator tie"}


@dataclass
class Candidates:
    """Colours other than the nearest hit's that a correct renderer may produce at a pixel
    (``docs/verdict.md``), one row per (pixel, candidate); a pixel may have several rows.

    pixel : (k,) int64, flat image index (row-major, top row first)
    image, ambient, diffuse, specular : (k, 3) float64, the candidate's colour and terms
    triangle : (k,) int64, global triangle id, −1 for the background
    kind : (k,) int8: BAND (a triangle whose edge band holds the pixel centre), BEHIND (what a
        ray moved within the band reaches past an open edge: the nearest robust hit or the
        background), TIE (the lit/unlit variant of a hit at a float32 terminator tie)
    """

    pixel: np.ndarray
    image: np.ndarray
    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    triangle: np.ndarray
    kind: np.ndarray

    def __len__(self):
        return len(self.pixel)

    @classmethod
    def empty(cls):
        return cls(np.zeros(0, np.int64), *(np.zeros((0, 3)) for _ in range(4)),
                   np.zeros(0, np.int64), np.zeros(0, np.int8))

    @classmethod
    def concat(cls, parts):
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        return cls(*(np.concatenate([getattr(p, f) for p in parts])
                     for f in ("pixel", "image", "ambient", "diffuse", "specular", "triangle",
                               "kind")))


@dataclass
class Evaluation:
    """Result of :func:`evaluate`; images are (H, W, ...) top row first, linear RGB float64.

    image : background where nothing is hit
    ambient, diffuse, specular : the three terms (zero where nothing is hit); image = their sum
        on covered pixels
    coverage : object pixels (any sample hit)
    edge : pixels with more than one candidate colour (``candidates``): a pixel centre in the
        edge band of a visible triangle, on a silhouette, or at a float32 terminator tie
    ambiguous : the terminator ties alone (see :func:`shading.terminator_ties`), for reports
    candidates : :class:`Candidates`, the other colours a correct render may show
    triangle, object : ids of the hit at the (centre) sample, −1 for none
    object_names : the scene's object names; offsets : (objects + 1,) int64, object o owns
        global triangles offsets[o] : offsets[o + 1] (for "triangle 412 of 'Torus'")
    timings : seconds per stage
    evaluations : lighting evaluations by kind: triangles (flat), corners (gouraud), pixels
        (phong), and "candidates" (colours computed for the other candidates)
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
    candidates: Candidates = field(default_factory=Candidates.empty)
    object_names: tuple = ()
    offsets: np.ndarray = None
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


@dataclass
class _Pass:
    """One sample pass (every pixel sampled at one offset)."""

    terms: lighting.Terms          # (H·W, 3) each, zero where nothing is hit
    total: np.ndarray              # (H·W, 3), background where nothing is hit
    raster: raster.Raster
    ties: np.ndarray               # (H·W,) bool, the nearest hit is a terminator tie
    candidates: Candidates
    counts: dict
    raster_seconds: float


def _sample_pass(scene, geom, lights, offset, progress=None):
    """Rasterise and shade one sample offset, with every candidate a correct renderer may show
    there (the nearest hit's tie variants, the band triangles, what lies behind open edges)."""
    w, h = transform.image_size(scene.camera)
    t0 = time.perf_counter()
    rast = raster.rasterize(scene.camera, geom.soup, offset=offset, progress=progress)
    t_raster = time.perf_counter() - t0
    tri_img = rast.triangle.reshape(-1)
    covered = np.flatnonzero(tri_img >= 0)
    tri = tri_img[covered]
    got = shading.shade_hits(scene, geom, tri, rast.barycentric.reshape(-1, 3)[covered],
                             rast.position.reshape(-1, 3)[covered], lights)
    terms = lighting.Terms(*(np.zeros((h * w, 3)) for _ in range(3)))
    for name in ("ambient", "diffuse", "specular"):
        getattr(terms, name)[covered] = getattr(got.terms, name)
    total = terms.ambient + terms.diffuse + terms.specular
    total[tri_img < 0] = scene.render.background
    ties = np.zeros(h * w, dtype=bool)
    ties[covered] = got.ties
    parts = [_rows(covered[got.variant_of], got.variants, tri[got.variant_of], TIE)]

    extra = rast.extra
    hit = np.flatnonzero(extra.triangle >= 0)
    if len(hit):
        other = shading.shade_hits(scene, geom, extra.triangle[hit], extra.barycentric[hit],
                                   extra.position[hit], lights)
        kind = np.where(extra.behind[hit], BEHIND, BAND).astype(np.int8)
        parts.append(_rows(extra.pixel[hit], other.terms, extra.triangle[hit], kind))
        v = other.variant_of
        parts.append(_rows(extra.pixel[hit][v], other.variants, extra.triangle[hit][v], TIE))
    miss = np.flatnonzero(extra.triangle < 0)
    if len(miss):
        zero = np.zeros((len(miss), 3))
        parts.append(Candidates(extra.pixel[miss], np.broadcast_to(
            scene.render.background, (len(miss), 3)).copy(), zero, zero.copy(), zero.copy(),
            np.full(len(miss), -1, np.int64), np.full(len(miss), BEHIND, np.int8)))
    return _Pass(terms, total, rast, ties, Candidates.concat(parts), got.counts, t_raster)


def _rows(pixel, terms, triangle, kind):
    """Candidates from shaded terms (image = their sum)."""
    return Candidates(pixel, terms.ambient + terms.diffuse + terms.specular, terms.ambient,
                      terms.diffuse, terms.specular, np.asarray(triangle, np.int64),
                      np.broadcast_to(np.asarray(kind, np.int8), (len(pixel),)).copy())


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
    # ambient, diffuse, specular, image
    sums = [np.zeros((h * w, 3)) for _ in range(4)] if passes > 1 else None
    hits = np.zeros(h * w, dtype=np.int64)
    edge = np.zeros(h * w, dtype=bool)
    ambiguous = np.zeros(h * w, dtype=bool)
    mixed = np.zeros(h * w, dtype=bool)
    counts = {"triangles": 0, "corners": 0, "pixels": 0, "candidates": 0}
    triangle = obj = candidates = None

    for p, offset in enumerate(offsets):
        def raster_progress(done, total, p=p):
            if progress is not None and total:
                progress(p * per_pass + int(80 * done / total), passes * per_pass)

        t0 = time.perf_counter()
        one = _sample_pass(scene, geom, lights, offset, raster_progress)
        timings["raster"] += one.raster_seconds
        timings["shading"] += time.perf_counter() - t0 - one.raster_seconds
        for k, v in one.counts.items():
            counts[k] += v
        counts["candidates"] += len(one.candidates)
        cov = one.raster.coverage.reshape(-1)
        terms = one.terms
        if passes == 1:                      # no accumulation: saves four full-image adds
            sums = [terms.ambient, terms.diffuse, terms.specular, one.total]
        else:
            for acc, x in zip(sums, (terms.ambient, terms.diffuse, terms.specular, one.total)):
                acc += x
        hits += cov
        edge[one.candidates.pixel] = True
        ambiguous |= one.ties
        if triangle is None:
            triangle, obj = one.raster.triangle, one.raster.object
            candidates = one.candidates
        else:
            mixed |= one.raster.object.reshape(-1) != obj.reshape(-1)
        if progress is not None:
            progress((p + 1) * per_pass, passes * per_pass)

    ambient, diffuse, specular, image = (
        (x / passes if passes > 1 else x).reshape(h, w, 3) for x in sums)
    coverage = (hits > 0).reshape(h, w)
    if passes > 1:
        # samples that disagree on what the pixel shows (partly covered, or two objects): the
        # average depends on the sample pattern, which differs from the renderer's
        edge |= mixed | ((hits > 0) & (hits < passes))
    timings["total"] = time.perf_counter() - t_start
    soup = geom.soup
    return Evaluation(image=image, ambient=ambient, diffuse=diffuse, specular=specular,
                      coverage=coverage, edge=edge.reshape(h, w), triangle=triangle,
                      object=obj, ambiguous=ambiguous.reshape(h, w), candidates=candidates,
                      object_names=tuple(ob.name for ob in scene.objects),
                      offsets=soup.offsets, timings=timings, evaluations=counts)
