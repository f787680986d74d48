"""The Phong lighting model: the one place the formula lives.

    I = Σ_l c_l · a_l · ( k_a + k_d · max(n·L_l, 0) + k_s · max(R_l·e, 0)^p )

with c_l the light's colour × intensity, a_l its optional attenuation 1/(k_c + k_l d + k_q d²)
(and spot cone factor), n the unit surface normal, L_l the unit vector to the light, R_l = 2(n·L_l)n
− L_l the mirror direction, e the unit vector towards the viewer and p the exponent. With the Blinn
model the specular base is max(n·h, 0), h = normalise(L_l + e).

Stability rules (each tested in tests/test_lighting.py):
1. clamp before pow: the base is max(·, 0), so a fractional p never meets a negative base;
2. no specular where n·L ≤ 0 (no highlight leaks onto the unlit side);
3. x⁰ = 1, so p = 0 gives k_s on the whole lit side (including base 0: numpy's 0.0**0 is 1);
4. a light closer than ``LIGHT_AT_POINT`` to the shading point contributes ambient only;
5. every normalisation is safe: a zero vector stays zero, huge vectors are pre-scaled;
6. a zero normal gets no diffuse or specular (the shading modes fall back to the face normal
   before calling this);
7. the result is finite for every finite input of sane magnitude (|x| < 1e150).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import mistakes
from .tolerances import LIGHT_AT_POINT, PLAIN_SQUARE_HI, PLAIN_SQUARE_LO, ZERO_LENGTH

POINT, SUN, SPOT = 0, 1, 2

#: Shading points per chunk: (k, 3) float64 temporaries of 64k points are 1.5 MB, cache-sized.
_CHUNK = 1 << 16
_KIND = {"POINT": POINT, "SUN": SUN, "SPOT": SPOT}


@dataclass
class Terms:
    """The three terms, summed over lights, each (..., 3) float64 linear RGB."""

    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray

    @property
    def total(self):
        return self.ambient + self.diffuse + self.specular


@dataclass
class LightArrays:
    """Lights packed as arrays (k = number of lights).

    kind : (k,) int (POINT, SUN, SPOT)
    position : (k, 3) float64, world space (POINT, SPOT)
    direction : (k, 3) float64, unit, world space: towards a SUN; for a SPOT, opposite to the
        direction it shines (both are the light's world +Z axis)
    radiance : (k, 3) float64, c_l = colour × intensity
    attenuation : (k, 3) float64, (k_c, k_l, k_q); (1, 0, 0) means none
    spot_cos : (k,) float64, cos(spot_size / 2)
    spot_smooth : (k,) float64, (1 − spot_cos) × spot_blend
    """

    kind: np.ndarray
    position: np.ndarray
    direction: np.ndarray
    radiance: np.ndarray
    attenuation: np.ndarray
    spot_cos: np.ndarray
    spot_smooth: np.ndarray

    def __len__(self):
        return len(self.kind)

    @property
    def is_sun(self):
        """(k,) bool, the SUN lights (for the compiled kernels, which know no kind codes)."""
        return self.kind == SUN

    @property
    def is_spot(self):
        """(k,) bool, the SPOT lights."""
        return self.kind == SPOT


def pack_lights(lights):
    """Pack :class:`blender_phong.scene.Light` objects into :class:`LightArrays`."""
    k = len(lights)
    out = LightArrays(
        kind=np.zeros(k, dtype=np.int64),
        position=np.zeros((k, 3)),
        direction=np.zeros((k, 3)),
        radiance=np.zeros((k, 3)),
        attenuation=np.tile([1.0, 0.0, 0.0], (k, 1)),
        spot_cos=np.zeros(k),
        spot_smooth=np.zeros(k),
    )
    for i, light in enumerate(lights):
        out.kind[i] = _KIND[light.type]
        out.position[i] = light.position
        out.direction[i] = light.direction
        out.radiance[i] = light.radiance
        if light.attenuation is not None:
            out.attenuation[i] = light.attenuation
        out.spot_cos[i] = np.cos(light.spot_size / 2.0)
        out.spot_smooth[i] = (1.0 - out.spot_cos[i]) * light.spot_blend
    return out


def _max_abs(v):
    """max(|x|, |y|, |z|) over the last axis, written out: far faster than np.max on axis 3."""
    return np.maximum(np.abs(v[..., 0]), np.maximum(np.abs(v[..., 1]), np.abs(v[..., 2])))


def dot(a, b):
    """a · b over the last axis of (..., 3) arrays, written out: numpy's reductions over a
    length-3 axis are several times slower."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]




def _needs_scaling(sq, v):
    """Which vectors ``v`` (..., 3) need the pre-scaled path, from their squared lengths
    ``sq``: None when none do (the usual case, told by two reductions), else a (...) bool mask.

    A vector needs it when its square overflowed (or is NaN), or underflowed: below
    PLAIN_SQUARE_LO, or 0 for a vector that is not exactly zero (|v| < 1e-162 squares to 0 and
    would lose its direction). Decided per vector, so a point's result never depends on its
    neighbours."""
    if not sq.size:
        return None
    lo, hi = PLAIN_SQUARE_LO, PLAIN_SQUARE_HI
    if bool(sq.max() < hi) and bool(np.min(sq, initial=1.0, where=sq > 0) > lo):
        zero = sq == 0
        if not zero.any() or not bool(np.any(v[zero])):
            return None
    with np.errstate(invalid="ignore"):
        plain = (sq < hi) & ((sq > lo) | ((sq == 0) & ~np.any(v != 0, axis=-1)))
    return ~plain


def _fast_unit(v, sq):
    """v / |v| from the square (0 for a zero vector); exact where the square is in range."""
    inv = np.zeros(sq.shape)
    with np.errstate(over="ignore", under="ignore"):
        np.divide(1.0, np.sqrt(sq), out=inv, where=sq > 0)
        return v * inv[..., None]


def normalize(v):
    """Unit vectors along ``v`` (..., 3); a zero (or sub-``ZERO_LENGTH``) vector stays zero.

    Pre-scaling by the largest component keeps the squares from overflowing for huge vectors and
    from underflowing for tiny ones; only the vectors that need it take that path.
    """
    v = np.asarray(v, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore"):     # out of range: the scaled path
        sq = dot(v, v)
    out = _fast_unit(v, sq)
    need = _needs_scaling(sq, v)
    if need is not None:
        out[need] = _scaled_unit(v[need])
    return out


def _scaled_unit(v):
    scale = _max_abs(v)
    safe = scale > ZERO_LENGTH
    w = v / np.where(safe, scale, 1.0)[..., None]
    # after pre-scaling the largest component is ±1, so the length is in [1, √3]
    inv = np.where(safe, 1.0 / np.sqrt(np.where(safe, dot(w, w), 1.0)), 0.0)
    return w * inv[..., None]


def length(v):
    """Euclidean length over the last axis, (..., 3) → (...), without overflow or underflow."""
    v = np.asarray(v, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore"):
        sq = dot(v, v)
    out = np.sqrt(sq)
    need = _needs_scaling(sq, v)
    if need is not None:
        w = v[need]
        scale = _max_abs(w)
        w = w / np.where(scale > 0, scale, 1.0)[..., None]
        out[need] = np.sqrt(dot(w, w)) * scale
    return out


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def shade(points, normals, eye, k_a, k_d, k_s, exponent, blinn, lights, flip=None,
          unit=False, slips=None):
    """Evaluate the Phong model at shading points.

    points : (..., 3) float64, world space
    normals : (..., 3) float64, world space; normalised here (zero stays zero)
    eye : (..., 3) float64, towards the viewer; normalised here
    k_a, k_d, k_s : (..., 3) or (3,) float64, linear RGB
    exponent : (...) or scalar float64, p ≥ 0
    blinn : (...) or scalar bool, True for the Blinn specular model
    lights : LightArrays or a list of scene.Light
    flip : optional (..., k) bool, one column per light: where True the lit test n·L > 0 of
        that light is inverted (a float32 renderer at a terminator tie may land on the other
        side; see ``hit_vectors.terminator_ties``): a flipped unlit point gets the specular of R =
        2(n·L)n − L with no diffuse, a flipped lit one neither
    unit : the caller promises unit (or zero) normals and eye vectors: they are used as given
    slips : optional mistakes.Slips: the formula with a student's mistake (the grader's
        diagnosis); None or all False is the formula
    returns : Terms, each (..., 3) float64
    """
    if not isinstance(lights, LightArrays):
        lights = pack_lights(lights)
    points = np.asarray(points, dtype=np.float64)
    if points.shape[-1:] != (3,):
        raise ValueError(f"points: expected shape (..., 3), got {points.shape}")
    shape = points.shape[:-1]
    count = int(np.prod(shape, dtype=np.int64))

    def per_point(x, tail=(3,)):
        """(count, 3) rows, or the (3,) value itself when it is the same at every point."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape == tail:
            return x
        return np.broadcast_to(x, shape + tail).reshape((count,) + tail)

    n, e = per_point(normals), per_point(eye)
    k_a, k_d, k_s = per_point(k_a), per_point(k_d), per_point(k_s)
    p = np.asarray(exponent, dtype=np.float64)
    if np.any(p < 0) or not np.all(np.isfinite(p)):
        raise ValueError("exponent: expected finite values >= 0")
    p = p if p.ndim == 0 else per_point(p, ())
    blinn = np.asarray(blinn, dtype=bool)
    blinn = blinn if blinn.ndim == 0 else per_point(blinn, ()).astype(bool)
    flat = points.reshape(count, 3)
    if flip is not None:
        flip = np.broadcast_to(np.asarray(flip, dtype=bool), shape + (len(lights),))
        flip = flip.reshape(count, len(lights))
    ambient, diffuse, specular = (np.zeros((count, 3)) for _ in range(3))

    def rows(x, sl):
        return x if x.ndim < (2 if x.shape[-1:] == (3,) else 1) else x[sl]

    # Work in chunks that stay in cache: the arithmetic is memory-bound on large arrays.
    for start in range(0, count, _CHUNK):
        sl = slice(start, start + _CHUNK)
        _shade_chunk(flat[sl], rows(n, sl), rows(e, sl), rows(k_a, sl), rows(k_d, sl),
                     rows(k_s, sl), p if p.ndim == 0 else p[sl],
                     blinn if blinn.ndim == 0 else blinn[sl], lights,
                     ambient[sl], diffuse[sl], specular[sl],
                     None if flip is None else flip[sl], unit, slips)
    if mistakes.active(slips) and slips.ambient_once:
        ambient[:] = k_a                             # k_a once, not Σ_l c_l k_a
    return Terms(ambient=ambient.reshape(points.shape), diffuse=diffuse.reshape(points.shape),
                 specular=specular.reshape(points.shape))


def _shade_chunk(points, n, e, k_a, k_d, k_s, p, blinn, lights, ambient, diffuse, specular,
                 flip=None, unit=False, slips=None):
    """The formula on flat (k, 3) arrays, accumulated into ambient/diffuse/specular in place.

    k_a, k_d, k_s are (k, 3) or (3,); p and blinn (k,) or scalars. R·e is expanded as
    2 (n·L)(n·e) − L·e, so n·e is computed once for all lights (exact for unit n and L).
    """
    k = len(points)
    if not unit:
        n, e = normalize(n), normalize(e)
    if n.ndim == 1:
        n = np.broadcast_to(n, (k, 3))
    if e.ndim == 1:
        e = np.broadcast_to(e, (k, 3))
    any_phong = not bool(np.all(blinn))
    any_blinn = bool(np.any(blinn))
    n_e = dot(n, e) if any_phong else None
    for i in range(len(lights)):
        kind = lights.kind[i]
        if kind == SUN:
            L = lights.direction[i]
            ndl = dot(n, L)                          # not n @ L: BLAS may fuse, and
            l_e = dot(e, L) if any_phong else None   # the compiled kernels do not
            at_point = None
            weight = None                            # 1: no attenuation
        else:
            to_light = lights.position[i] - points
            with np.errstate(over="ignore", under="ignore"):
                sq = dot(to_light, to_light)
            dist = np.sqrt(sq)
            L = _fast_unit(to_light, sq)
            need = _needs_scaling(sq, to_light)
            if need is not None:                     # rule 5: pre-scaled, safe at extremes
                dist[need] = length(to_light[need])
                L[need] = normalize(to_light[need])
            at_point = dist < LIGHT_AT_POINT
            ndl = np.where(at_point, 0.0, dot(n, L))
            l_e = dot(L, e) if any_phong else None
            kc, kl, kq = lights.attenuation[i]
            weight = None
            if kl != 0.0 or kq != 0.0 or kc != 1.0:
                # k_c > 0 is validated in scene.Light, so the denominator never reaches zero
                weight = 1.0 / (kc + kl * dist + kq * dist * dist)
            if kind == SPOT:
                # cosine between the spot's axis (it shines along −direction) and light → point
                cos_t = dot(L, lights.direction[i])
                edge = cos_t - lights.spot_cos[i]
                smooth = lights.spot_smooth[i]
                cone = np.where(edge > 0, 1.0, 0.0)
                if smooth > 0:
                    with np.errstate(over="ignore"):      # a tiny blend: a hard edge
                        cone = cone * _smoothstep(edge / smooth)
                weight = cone if weight is None else weight * cone
        c = lights.radiance[i]
        if weight is None:                           # c_l the same at every point: (3,)
            ambient += c * k_a
        else:
            c = c * weight[:, None]
            ambient += c * k_a

        lit = ndl > 0
        if flip is not None:
            lit = lit ^ flip[:, i]
            ndl_lit = np.where(lit, np.maximum(ndl, 0.0), 0.0)
        else:
            ndl_lit = np.maximum(ndl, 0.0)
        if slips:
            if slips.unclamped_diffuse:
                ndl_lit = ndl
            if slips.specular_unlit:
                lit = np.ones_like(lit)
        diffuse += (c * k_d) * ndl_lit[:, None]

        # Only the model(s) in use are computed. R = 2(n·L)n − L is unit for unit n and L (and
        # −L for a zero n), so R·e = 2 (n·L)(n·e) − L·e needs no renormalisation.
        if any_phong:
            base = 2.0 * ndl * n_e - l_e
        if any_blinn:
            h = normalize(L + e)
            b_base = dot(n, h)
            base = b_base if not any_phong else np.where(blinn, b_base, base)
        if not (slips and slips.unclamped_specular):
            np.clip(base, 0.0, 1.0, out=base)        # rule 1: clamp before pow
        with np.errstate(under="ignore", invalid="ignore"):
            spec = np.power(base, p)                 # rule 3: 0**0 == 1
        spec = np.where(lit, spec, 0.0)              # rule 2: nothing on the unlit side
        specular += (c * k_s) * spec[:, None]


def shade_material(points, normals, eye, material, lights, flip=None, unit=False, slips=None):
    """:func:`shade` for one :class:`blender_phong.scene.Material` at every point."""
    return shade(points, normals, eye, material.ambient, material.diffuse, material.specular,
                 material.exponent, material.specular_model == "blinn", lights, flip, unit,
                 slips)
