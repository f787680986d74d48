"""Optional compiled kernels (numba) for the evaluator's hot loops; numpy stays the reference.

The numpy path (raster._Tiler, raster._barycentric, lighting._shade_chunk, the shading modes)
is the definition. Each kernel here computes the same thing with the same floating-point
operations in the same order, one element at a time, so it needs no temporaries and releases
the GIL (strips run on threads). ``tests/test_accel.py`` checks every kernel against the numpy
path (1e-12, most bit for bit), over the hard-case catalogue and random scenes.

Used when numba imports, as ``$PHONG_STUDY_ACCEL`` says (see :func:`mode`); the evaluator's
results do not depend on it beyond that 1e-12. Install with ``pip install numba`` (the ``fast``
extra). Kernels compile on first use (about 5 s) and are cached on disk (numba's cache).
"""

from __future__ import annotations

import os

import numpy as np

_kernels = None          # the compiled module once loaded; False when numba is missing
_reason = ""

#: Loading numba and its cached kernels costs about 0.4 s per process (compiling them the
#: first time on a machine, about 5 s): in the default "auto" mode they are loaded only for an
#: evaluation with at least this much work (pixels × samples + TRIANGLE_WORK × triangles),
#: where the numpy path takes about half a second or more (docs/performance.md).
AUTO_WORK = 1_000_000
TRIANGLE_WORK = 5


def mode():
    """``$PHONG_STUDY_ACCEL``: "numpy" (never the kernels), "numba" (always, when installed)
    or "auto" (the default: when installed and the work is large, see ``AUTO_WORK``)."""
    value = os.environ.get("PHONG_STUDY_ACCEL", "").strip().lower()
    return value if value in ("numpy", "numba") else "auto"


def enabled():
    """True when the compiled kernels are in use now."""
    m = mode()
    if m == "numpy":
        return False
    if m == "numba":
        return _load() is not None
    return bool(_kernels)


def prepare(pixels, triangles):
    """Before an evaluation of ``pixels`` samples and ``triangles`` triangles: in "auto" mode,
    load the kernels if the work repays loading them."""
    if mode() == "auto" and _kernels is None and pixels + TRIANGLE_WORK * triangles >= AUTO_WORK:
        _load()


def status():
    """One line for reports: which path the evaluator uses, and why."""
    m = mode()
    if m == "numpy":
        return "numpy ($PHONG_STUDY_ACCEL=numpy)"
    if m == "numba" and _load() is None or m == "auto" and _kernels is False:
        return f"numpy ({_reason})"
    if not _kernels:
        return "numpy (auto: numba is loaded only for large evaluations)"
    import numba
    return f"numba {numba.__version__}"


def _load():
    """The kernels module (compiled on first call of each kernel), or None without numba."""
    global _kernels, _reason
    if _kernels is None:
        try:
            from . import _kernels as kernels
        except ImportError as exc:        # the numpy path
            if exc.name in ("numba", "llvmlite"):
                _kernels, _reason = False, f"numba not installed: {exc.name}"
            else:   # numba is there but refuses this numpy, or lacks one of its own parts
                _kernels, _reason = False, f"numba does not import here: {exc}"
        except OSError as exc:            # llvmlite's library does not load on this system
            _kernels, _reason = False, f"numba does not load here: {exc}"
        else:
            _kernels = kernels
    return _kernels or None


def raster_strip(*args):
    """_kernels.raster_strip (called by ``raster.rasterize_rows``)."""
    return _load().raster_strip(*args)


def hits(weights, world, tri, pix, width, height, ox, oy):
    """Barycentrics and world positions of rays through flat pixels ``pix`` on triangles
    ``tri`` (see ``raster._barycentric``)."""
    return _load().hits(weights, world, np.ascontiguousarray(tri, np.int64),
                        np.ascontiguousarray(pix, np.int64), int(width), int(height),
                        float(ox), float(oy))


def phong_pixels(camera, geom, tri, bary, points, material, lights, ties):
    """shading.phong_normals, lighting.shade_material (unit, no flips) and, when ``ties`` is
    shading.tie_scale(camera), shading.terminator_ties for one material's per-pixel hits:
    returns (ambient, diffuse, specular, n, e), each (k, 3), and tied (k, lights) bool."""
    k = len(tri)
    out = [np.zeros((k, 3)) for _ in range(5)]
    tied = np.zeros((k, len(lights)), dtype=bool)
    cam, eps = ties if ties is not None else (1.0, 0.0)
    persp = camera.type != "ORTHO"
    eye_at = np.asarray(camera.position, np.float64) if persp else np.zeros(3)
    axis = np.zeros(3) if persp else np.asarray(camera.view_axis, np.float64)

    def rgb(x):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, np.float64), (3,)))

    _load().phong_pixels(
        np.ascontiguousarray(tri, np.int64), np.ascontiguousarray(bary, np.float64),
        np.ascontiguousarray(points, np.float64), geom.corner_normal, geom.face_normal, persp,
        eye_at, axis, rgb(material.ambient), rgb(material.diffuse), rgb(material.specular),
        float(material.exponent), material.specular_model == "blinn",
        lights.is_sun, lights.is_spot, lights.position, lights.direction,
        lights.radiance, lights.attenuation, lights.spot_cos, lights.spot_smooth,
        ties is not None, float(cam), float(eps), *out, tied)
    return (*out, tied)


def gouraud_mix(corner, bary, per_corner):
    """Per-pixel terms from corner terms (Terms of (m, 3, 3)) by barycentrics (k, 3) of rows
    ``corner`` (k,): b0 x0 + b1 x1 + b2 x2 per term; returns (ambient, diffuse, specular)."""
    k = len(corner)
    out = [np.zeros((k, 3)) for _ in range(3)]
    _load().gouraud_mix(np.ascontiguousarray(corner, np.int64),
                        np.ascontiguousarray(bary, np.float64), per_corner.ambient,
                        per_corner.diffuse, per_corner.specular, *out)
    return tuple(out)


def scatter(at, terms, out_terms, out_total):
    """Write hits' terms (Terms of (k, 3)) at flat pixels ``at`` into the (n, 3) images
    ``out_terms`` (Terms) and their sum into ``out_total``."""
    _load().scatter(np.ascontiguousarray(at, np.int64), terms.ambient, terms.diffuse,
                    terms.specular, out_terms.ambient,
                    out_terms.diffuse, out_terms.specular, out_total)


def shade_unit(points, n, e, k_a, k_d, k_s, exponent, blinn, lights, ambient, diffuse,
               specular):
    """lighting.shade's formula for unit n and e (k, 3), no flips, one material: adds the
    terms into ambient, diffuse, specular (k, 3)."""
    c = np.ascontiguousarray
    _load().shade_unit(c(points, np.float64), c(n, np.float64), c(e, np.float64),
                       c(k_a, np.float64), c(k_d, np.float64), c(k_s, np.float64),
                       float(exponent), bool(blinn), lights.is_sun, lights.is_spot,
                       lights.position, lights.direction, lights.radiance,
                       lights.attenuation, lights.spot_cos, lights.spot_smooth, ambient,
                       diffuse, specular)


def bounds(cam, persp, ux, u0, uy, v0, near, far):
    """raster._bounds: (xmin, xmax, ymin, ymax, valid), each (m,)."""
    m = len(cam)
    out = [np.zeros(m) for _ in range(4)]
    valid = np.zeros(m, dtype=bool)
    _load().bounds(np.ascontiguousarray(cam, np.float64), bool(persp), float(ux), float(u0),
                   float(uy), float(v0), float(near), float(far), *out, valid)
    return (*out, valid)


def take_rows(lookup, tri, per_tri):
    """Flat shading's gather: the terms (Terms of (u, 3)) of row lookup[tri[i]] for each hit i;
    returns (ambient, diffuse, specular), each (k, 3)."""
    k = len(tri)
    out = [np.zeros((k, 3)) for _ in range(3)]
    _load().take_rows(np.ascontiguousarray(lookup, np.int64), np.ascontiguousarray(tri, np.int64),
                      per_tri.ambient, per_tri.diffuse, per_tri.specular, *out)
    return tuple(out)
