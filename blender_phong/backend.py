"""Where the evaluator's hot operations run: numpy (the definition) or numba (compiled kernels).

A :class:`Backend` is one object with the hot operations of an evaluation (the raster sweep,
screen boxes, hit barycentrics, the per-pixel formula, the flat and Gouraud gathers, the image
writes). :func:`choose` picks one per evaluation (``evaluate(scene, backend=...)``), as trimesh
picks a ray engine per mesh; the evaluation passes it down to ``raster``, ``shading`` and its
own strips, so which path ran never depends on what an earlier call in the process did.

:class:`NumpyBackend` calls the numpy code (``tiles``, ``edge_functions``, ``hit_vectors``,
``lighting``): it is the definition, checked against closed forms and a long-double ray caster.
:class:`NumbaBackend` runs ``_kernels``, each kernel the numpy code's floating-point operations
in the same order, one element at a time, so it needs no temporaries and releases the GIL
(strips run on threads). ``tests/test_accel.py`` checks every kernel against the numpy path
(1e-12, most bit for bit), over the hard-case catalogue and random scenes; the closed-form and
hard-case suites run on both (``tests/conftest.py``'s ``backend`` fixture).

numba is optional (the ``fast`` extra: ``pip install numba``); its kernels compile on first use
(about 5 s) and are cached on disk (numba's cache). Whether numba imports is a fact of the
process, found once (:func:`numba_kernels`); which backend an evaluation uses is its own choice.
"""

from __future__ import annotations

import os

import numpy as np

from . import edge_functions, hit_vectors, lighting, tiles
from .lighting import Terms

#: Loading numba and its cached kernels costs about 0.4 s per process (compiling them the
#: first time on a machine, about 5 s): in the default "auto" choice they are used only for an
#: evaluation with at least this much work (pixels × samples + TRIANGLE_WORK × triangles),
#: where the numpy path takes about half a second or more (docs/performance.md).
AUTO_WORK = 1_000_000
TRIANGLE_WORK = 5

#: The names :func:`choose` and ``$PHONG_STUDY_ACCEL`` accept.
NAMES = ("auto", "numpy", "numba")

_kernels = None          # the compiled module once imported; False when numba does not load
_reason = ""             # why it does not


class Backend:
    """The hot operations of an evaluation; every array argument and result as in the numpy
    definitions named in each method. ``name``: "numpy" or "numba"; ``description``: one line
    for reports, which backend ran and why (the report's ``evaluator``)."""

    name = ""

    def __init__(self, description=None):
        self.description = description or self.name

    def __repr__(self):
        return f"<{type(self).__name__}: {self.description}>"

    def bounds(self, cam, persp, ux, u0, uy, v0, near, far):
        """``edge_functions.clipped_boxes``: (xmin, xmax, ymin, ymax, valid), each (m,)."""
        raise NotImplementedError

    def hits(self, weights, world, tri, pix, width, height, ox, oy):
        """``edge_functions.hits``: (barycentric (k, 3), world position (k, 3))."""
        raise NotImplementedError

    def sweep(self, view, box, state, r0, progress=None):
        """``tiles.sweep``: a strip's triangles ``box`` against their pixels into ``state``."""
        raise NotImplementedError

    def scatter(self, at, terms, out_terms, out_total):
        """Write hits' terms (Terms of (k, 3)) at flat pixels ``at`` into the (n, 3) images
        ``out_terms`` (Terms) and their sum (ambient + diffuse, then + specular) into
        ``out_total``."""
        raise NotImplementedError

    def shade(self, points, n, e, k_a, k_d, k_s, exponent, blinn, lights):
        """``lighting.shade(..., unit=True)``: the formula at points (..., 3) with unit (or
        zero) n and e (..., 3) or (3,), one set of coefficients k_a, k_d, k_s (3,) (or
        scalars), a scalar exponent and model, no flips; Terms of points' shape."""
        raise NotImplementedError

    def shade_material(self, points, n, e, material, lights):
        """:meth:`shade` with a ``scene.Material``'s coefficients, exponent and model (as
        ``lighting.shade_material(..., unit=True)``)."""
        return self.shade(points, n, e, material.ambient, material.diffuse, material.specular,
                          material.exponent, material.specular_model == "blinn", lights)

    def phong_pixels(self, camera, geom, tri, bary, points, material, lights, ties):
        """One material's per-pixel (Phong-mode) hits: ``hit_vectors.phong_normals``, then
        :meth:`shade_material`, and with ``ties`` ``hit_vectors.terminator_ties``: returns (Terms
        of (k, 3), n (k, 3), e (k, 3), tied (k, lights) bool or None)."""
        raise NotImplementedError

    def take_rows(self, lookup, tri, per_tri):
        """Flat shading's gather: the terms (Terms of (u, 3)) of row lookup[tri[i]] for each
        hit i; Terms of (k, 3)."""
        raise NotImplementedError

    def gouraud_mix(self, corner, bary, per_corner):
        """Per-pixel terms from corner terms (Terms of (m, 3, 3)) by barycentrics (k, 3) of
        rows ``corner`` (k,): b0 x0 + b1 x1 + b2 x2 per term; Terms of (k, 3)."""
        raise NotImplementedError


class NumpyBackend(Backend):
    """The numpy definitions. ``slips`` (a ``mistakes.Slips``): the formula and the per-pixel
    normals with a student's mistake (the grader's diagnosis; numpy only)."""

    name = "numpy"

    def __init__(self, description=None, slips=None):
        super().__init__(description)
        self.slips = slips

    def bounds(self, cam, persp, ux, u0, uy, v0, near, far):
        return edge_functions.clipped_boxes(cam, persp, ux, u0, uy, v0, near, far)

    def hits(self, weights, world, tri, pix, width, height, ox, oy):
        return edge_functions.hits(weights, world, tri, pix, width, height, ox, oy)

    def sweep(self, view, box, state, r0, progress=None):
        tiles.sweep(view, box, state, r0, progress)

    def scatter(self, at, terms, out_terms, out_total):
        for name in ("ambient", "diffuse", "specular"):
            getattr(out_terms, name)[at] = getattr(terms, name)
        colour = np.add(terms.ambient, terms.diffuse)
        colour += terms.specular
        out_total[at] = colour

    def shade(self, points, n, e, k_a, k_d, k_s, exponent, blinn, lights):
        return lighting.shade(points, n, e, k_a, k_d, k_s, exponent, blinn, lights, unit=True,
                              slips=self.slips)

    def phong_pixels(self, camera, geom, tri, bary, points, material, lights, ties):
        n, e = hit_vectors.phong_normals(camera, geom, tri, bary, points, self.slips)
        terms = self.shade_material(points, n, e, material, lights)
        tied = hit_vectors.terminator_ties(camera, points, n, lights) if ties else None
        return terms, n, e, tied

    def take_rows(self, lookup, tri, per_tri):
        return Terms(*(x[lookup[tri]] for x in (per_tri.ambient, per_tri.diffuse,
                                                 per_tri.specular)))

    def gouraud_mix(self, corner, bary, per_corner):
        b, c = bary, corner
        return Terms(*(b[:, 0, None] * x[c, 0] + b[:, 1, None] * x[c, 1]
                       + b[:, 2, None] * x[c, 2] for x in
                       (per_corner.ambient, per_corner.diffuse, per_corner.specular)))


#: The numpy backend, for calls made outside an evaluation (probe, explain, diagnosis, tests).
NUMPY = NumpyBackend()


def _c(x, dtype=np.float64):
    return np.ascontiguousarray(x, dtype)


def _rgb(x):
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, np.float64), (3,)))


class NumbaBackend(Backend):
    """The compiled kernels (``_kernels``); only made by :func:`choose` when numba loads."""

    name = "numba"

    def __init__(self, kernels, description=None):
        import numba

        super().__init__(description or f"numba {numba.__version__}")
        self.kernels = kernels

    def bounds(self, cam, persp, ux, u0, uy, v0, near, far):
        m = len(cam)
        out = [np.zeros(m) for _ in range(4)]
        valid = np.zeros(m, dtype=bool)
        self.kernels.bounds(_c(cam), bool(persp), float(ux), float(u0), float(uy), float(v0),
                            float(near), float(far), *out, valid)
        return (*out, valid)

    def hits(self, weights, world, tri, pix, width, height, ox, oy):
        return self.kernels.hits(weights, world, _c(tri, np.int64), _c(pix, np.int64),
                                 int(width), int(height), float(ox), float(oy))

    def sweep(self, view, box, state, r0, progress=None):
        # the same triangles in the same order as tiles.sweep, one compiled sweep
        o = box.order
        got = self.kernels.raster_strip(
            view.coef, box.ids[o], box.i0[o], box.j0[o], box.bw[o], box.bh[o], view.width,
            view.height, r0, view.ox, view.oy, view.key_lo, view.key_hi, view.uncertainty,
            view.widest, view.persp, view.open_edges, view.depth_tie, state.zkey, state.winner)
        for name, value in zip(("near_pix", "near_tri", "near_key", "near_hit", "near_open",
                                "tie_pix", "tie_tri", "tie_depth"), got):
            getattr(state, name).append(value)
        if progress is not None:
            progress(box.cells, box.cells)

    def scatter(self, at, terms, out_terms, out_total):
        self.kernels.scatter(_c(at, np.int64), terms.ambient, terms.diffuse, terms.specular,
                             out_terms.ambient, out_terms.diffuse, out_terms.specular,
                             out_total)

    def shade(self, points, n, e, k_a, k_d, k_s, exponent, blinn, lights):
        # lighting.shade's checks and shapes around one compiled loop over the points
        if not isinstance(lights, lighting.LightArrays):
            lights = lighting.pack_lights(lights)
        points = np.asarray(points, dtype=np.float64)
        if points.shape[-1:] != (3,):
            raise ValueError(f"points: expected shape (..., 3), got {points.shape}")
        p = np.asarray(exponent, dtype=np.float64)
        if p.ndim or p < 0 or not np.isfinite(p):
            raise ValueError("exponent: expected one finite value >= 0")
        shape = points.shape
        count = int(np.prod(shape[:-1], dtype=np.int64))

        def per_point(x):
            return np.broadcast_to(np.asarray(x, np.float64), shape).reshape(count, 3)

        out = [np.zeros((count, 3)) for _ in range(3)]
        self.kernels.shade_unit(_c(points.reshape(count, 3)), _c(per_point(n)),
                                _c(per_point(e)), _rgb(k_a), _rgb(k_d), _rgb(k_s), float(p),
                                bool(blinn), lights.is_sun, lights.is_spot, lights.position,
                                lights.direction, lights.radiance, lights.attenuation,
                                lights.spot_cos, lights.spot_smooth, *out)
        return Terms(*(x.reshape(shape) for x in out))

    def phong_pixels(self, camera, geom, tri, bary, points, material, lights, ties):
        k = len(tri)
        out = [np.empty((k, 3)) for _ in range(5)]     # the kernel writes every row
        tied = np.zeros((k, len(lights)), dtype=bool)
        cam, eps = hit_vectors.tie_scale(camera) if ties else (1.0, 0.0)
        persp = camera.type != "ORTHO"
        eye_at = np.asarray(camera.position, np.float64) if persp else np.zeros(3)
        axis = np.zeros(3) if persp else np.asarray(camera.view_axis, np.float64)
        self.kernels.phong_pixels(
            _c(tri, np.int64), _c(bary), _c(points), geom.corner_normal, geom.face_normal,
            persp, eye_at, axis, _rgb(material.ambient), _rgb(material.diffuse),
            _rgb(material.specular), float(material.exponent),
            material.specular_model == "blinn", lights.is_sun, lights.is_spot,
            lights.position, lights.direction, lights.radiance, lights.attenuation,
            lights.spot_cos, lights.spot_smooth, bool(ties), float(cam), float(eps), *out,
            tied)
        return Terms(*out[:3]), out[3], out[4], tied if ties else None

    def take_rows(self, lookup, tri, per_tri):
        out = [np.zeros((len(tri), 3)) for _ in range(3)]
        self.kernels.take_rows(_c(lookup, np.int64), _c(tri, np.int64), per_tri.ambient,
                               per_tri.diffuse, per_tri.specular, *out)
        return Terms(*out)

    def gouraud_mix(self, corner, bary, per_corner):
        out = [np.zeros((len(corner), 3)) for _ in range(3)]
        self.kernels.gouraud_mix(_c(corner, np.int64), _c(bary), per_corner.ambient,
                                 per_corner.diffuse, per_corner.specular, *out)
        return Terms(*out)


def numba_kernels():
    """The compiled kernels module, or None when numba does not load here (:func:`why_not`).
    Found once per process: whether numba imports does not change."""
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


def why_not():
    """Why :func:`numba_kernels` is None ("" when it is not, or was not asked yet)."""
    return _reason


def requested():
    """``$PHONG_STUDY_ACCEL``: "numpy", "numba" or "auto" (the default; anything else)."""
    value = os.environ.get("PHONG_STUDY_ACCEL", "").strip().lower()
    return value if value in ("numpy", "numba") else "auto"


def choose(backend=None, pixels=0, triangles=0):
    """The backend of one evaluation of ``pixels`` samples and ``triangles`` triangles.

    backend : a :class:`Backend` (used as it is), a name of ``NAMES``, or None for
        ``$PHONG_STUDY_ACCEL`` (:func:`requested`). "numpy" never uses the kernels, "numba"
        always when numba loads, "auto" when numba loads and the work repays loading it
        (``AUTO_WORK``). Where numba does not load the numpy backend says why.
    """
    if isinstance(backend, Backend):
        return backend
    source = "backend" if backend is not None else "$PHONG_STUDY_ACCEL"
    name = requested() if backend is None else str(backend).strip().lower()
    if name not in NAMES:
        raise ValueError(f"backend: expected one of {', '.join(NAMES)}, got {backend!r}")
    if name == "numpy":
        return NumpyBackend(f"numpy ({source}={name})")
    if name == "auto" and pixels + TRIANGLE_WORK * triangles < AUTO_WORK:
        return NumpyBackend("numpy (auto: numba is loaded only for large evaluations)")
    kernels = numba_kernels()
    if kernels is None:
        return NumpyBackend(f"numpy ({why_not()})")
    return NumbaBackend(kernels)
