"""An independent high-precision computation of single pixels, for the hard cases.

Written from docs/scene-format.md alone, in ``numpy.longdouble`` (x87 extended precision here:
64-bit mantissa, ~1e-19 relative), with a different algorithm at every step from the evaluator:
Blender's viewplane for the pixel ray, Möller–Trumbore ray/triangle hits against every triangle
(the evaluator uses screen-space edge functions and tiles), cofactor matrices for the normal
matrix, and a scalar formula per light. It must not call ``blender_phong.lighting``,
``shading`` or ``raster``; it only reads the scene's data and the two thresholds that are part of
the format's rules (tolerances.DEGENERATE_NORMAL_SQ, LIGHT_AT_POINT).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from blender_phong.tolerances import DEGENERATE_NORMAL_SQ, LIGHT_AT_POINT

LD = np.longdouble


def ld(x):
    return np.asarray(x, dtype=LD)


def _cofactor(A):
    """Cofactor matrix of a 3×3 (longdouble): (A⁻¹)ᵀ · det A."""
    c = np.empty((3, 3), dtype=LD)
    for i in range(3):
        for j in range(3):
            r = [k for k in range(3) if k != i]
            s = [k for k in range(3) if k != j]
            minor = A[r[0], s[0]] * A[r[1], s[1]] - A[r[0], s[1]] * A[r[1], s[0]]
            c[i, j] = minor if (i + j) % 2 == 0 else -minor
    return c


def _inv3(A):
    c = _cofactor(A)
    det = np.sum(A[0] * c[0])
    return c.T / det


def _unit(v):
    n = np.sqrt(np.sum(v * v, axis=-1, keepdims=True))
    return np.where(n > 0, v / np.where(n > 0, n, 1), 0)


def _viewplane(cam):
    """(xmin, xmax, ymin, ymax) of the image in camera units at distance 1 (perspective) or in
    BU (orthographic), by Blender's rule: the sensor (or ortho_scale) spans the fitted
    dimension, pixel aspect stretches y, shift moves by fractions of the fitted dimension."""
    w = cam.resolution_x * cam.resolution_percentage // 100
    h = cam.resolution_y * cam.resolution_percentage // 100
    ax, ay = LD(cam.pixel_aspect_x), LD(cam.pixel_aspect_y)
    width, height = LD(w) * ax, LD(h) * ay        # image extent in "aspect-corrected" pixels
    fit = cam.sensor_fit
    if fit == "AUTO":
        fit = "HORIZONTAL" if width >= height else "VERTICAL"
        sensor = LD(cam.sensor_width)
    else:
        sensor = LD(cam.sensor_width if fit == "HORIZONTAL" else cam.sensor_height)
    span = LD(cam.ortho_scale) if cam.type == "ORTHO" else sensor / LD(cam.lens)
    fitted = width if fit == "HORIZONTAL" else height
    unit = span / fitted                           # camera units per aspect-corrected pixel
    cx, cy = LD(cam.shift_x) * fitted * unit, LD(cam.shift_y) * fitted * unit
    return (cx - width / 2 * unit, cx + width / 2 * unit, cy - height / 2 * unit,
            cy + height / 2 * unit)


@dataclass
class Sample:
    """One pixel: what is hit and the three terms (each (3,) longdouble), or no hit."""

    x: int
    y: int
    object: int
    triangle: int          # global id, objects in order (as the evaluator counts)
    depth: object
    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray


class Reference:
    """Precomputed longdouble geometry of a scene; :meth:`pixel` shades one pixel centre."""

    def __init__(self, scene):
        self.scene = scene
        cam = scene.camera
        C = ld(cam.matrix_world)
        R = C[:3, :3] / np.sqrt(np.sum(C[:3, :3] ** 2, axis=0))
        self.R, self.origin = R, C[:3, 3]
        self.R_inv = _inv3(R)
        self.view_axis = _unit(C[:3, 2])
        self.vp = _viewplane(cam)
        self.size = (cam.resolution_x * cam.resolution_percentage // 100,
                     cam.resolution_y * cam.resolution_percentage // 100)
        worlds, cams, fnormals, cnormals, mats, owner = [], [], [], [], [], []
        for o, ob in enumerate(scene.objects):
            M = ld(ob.matrix_world)
            N = _cofactor(M[:3, :3]) / np.sum(M[:3, :3][0] * _cofactor(M[:3, :3])[0])
            p = ld(ob.positions)
            pw = p @ M[:3, :3].T + M[:3, 3]
            tri = pw[ob.triangles]                                   # (m, 3, 3)
            worlds.append(tri)
            cams.append((tri - self.origin) @ self.R_inv.T)
            po = p[ob.triangles]
            fn = np.cross(po[:, 1] - po[:, 0], po[:, 2] - po[:, 0]) @ N.T
            fn = _unit(fn)
            cn = ld(ob.corner_normals) @ N.T                         # (m, 3, 3)
            sq = np.sum(cn * cn, axis=-1, keepdims=True)
            cn = np.where(sq < DEGENERATE_NORMAL_SQ, fn[:, None, :], _unit(cn))
            fnormals.append(fn)
            cnormals.append(cn)
            mats.append(np.asarray(ob.materials)[ob.material_index])
            owner.append(np.full(len(ob.triangles), o))
        cat = (lambda a: np.concatenate(a)) if worlds else (lambda a: np.zeros((0, 3, 3), LD))
        self.world, self.cam = cat(worlds), cat(cams)
        self.face_normal = np.concatenate(fnormals) if fnormals else np.zeros((0, 3), LD)
        self.corner_normal = cat(cnormals)
        self.material = np.concatenate(mats) if mats else np.zeros(0, int)
        self.owner = np.concatenate(owner) if owner else np.zeros(0, int)

    def ray(self, x, y):
        """Camera-space origin and direction (d_z = −1) through the centre of image pixel
        (x, y), y down from the top."""
        w, h = self.size
        xmin, xmax, ymin, ymax = self.vp
        X = xmin + (LD(x) + LD(0.5)) / LD(w) * (xmax - xmin)
        Y = ymin + (LD(h - 1 - y) + LD(0.5)) / LD(h) * (ymax - ymin)
        if self.scene.camera.type == "PERSP":
            return ld([0, 0, 0]), np.array([X, Y, LD(-1)], dtype=LD)
        return np.array([X, Y, LD(0)], dtype=LD), ld([0, 0, -1])

    def hit(self, x, y):
        """(triangle, t, (b0, b1, b2)) of the nearest hit with planar depth in the clip range,
        or None. Möller–Trumbore against every triangle, in camera space."""
        o, d = self.ray(x, y)
        v0, v1, v2 = self.cam[:, 0], self.cam[:, 1], self.cam[:, 2]
        e1, e2 = v1 - v0, v2 - v0
        pvec = np.cross(d, e2)
        det = np.sum(e1 * pvec, axis=1)
        ok = det != 0
        inv = np.where(ok, 1 / np.where(ok, det, 1), 0)
        tvec = o - v0
        u = np.sum(tvec * pvec, axis=1) * inv
        qvec = np.cross(tvec, e1)
        v = np.sum(d * qvec, axis=1) * inv
        t = np.sum(e2 * qvec, axis=1) * inv          # = planar depth, as d_z = −1
        cam = self.scene.camera
        good = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= LD(cam.clip_start)) \
            & (t <= LD(cam.clip_end))
        if not good.any():
            return None
        idx = np.flatnonzero(good)
        k = idx[np.argmin(t[idx])]
        return int(k), t[k], np.array([1 - u[k] - v[k], u[k], v[k]], dtype=LD)

    def eye(self, P):
        if self.scene.camera.type == "ORTHO":
            return self.view_axis
        return _unit(self.origin - P)

    def formula(self, P, n, e, material):
        """Σ over lights of the three terms at one point, (3,) longdouble each."""
        ka, kd, ks = (ld(getattr(material, k)) for k in ("ambient", "diffuse", "specular"))
        p = LD(material.exponent)
        amb, dif, spe = (np.zeros(3, LD) for _ in range(3))
        n = _unit(n)
        e = _unit(e)
        for light in self.scene.lights:
            Mw = ld(light.matrix_world)
            c = ld(light.color) * LD(light.intensity)
            if light.type == "SUN":
                L = _unit(Mw[:3, 2])
                dist = LD(np.inf)
                weight = LD(1)
            else:
                v = Mw[:3, 3] - P
                dist = np.sqrt(np.sum(v * v))
                L = _unit(v)
                weight = LD(1)
                if light.attenuation is not None:
                    kc, kl, kq = ld(light.attenuation)
                    weight = 1 / (kc + kl * dist + kq * dist * dist)
                if light.type == "SPOT":
                    axis = -_unit(Mw[:3, 2])
                    cos_t = np.sum(-L * axis)
                    cs = LD(np.cos(LD(light.spot_size) / 2))
                    if cos_t <= cs:
                        weight = LD(0)
                    elif light.spot_blend > 0:
                        s = min(max((cos_t - cs) / ((1 - cs) * LD(light.spot_blend)), LD(0)),
                                LD(1))
                        weight = weight * s * s * (3 - 2 * s)
            c = c * weight
            amb += c * ka
            if dist < LIGHT_AT_POINT:
                continue
            ndl = np.sum(n * L)
            if ndl <= 0:
                continue
            dif += c * kd * ndl
            if material.specular_model == "blinn":
                base = np.sum(n * _unit(L + e))
            else:
                base = np.sum(_unit(2 * ndl * n - L) * e)
            base = min(max(base, LD(0)), LD(1))
            spe += c * ks * (LD(1) if p == 0 else base ** p)
        return amb, dif, spe

    def pixel(self, x, y):
        """The :class:`Sample` at image pixel (x, y), or None for the background."""
        h = self.hit(x, y)
        if h is None:
            return None
        k, t, b = h
        material = self.scene.materials[int(self.material[k])]
        corners = self.world[k]
        P = b @ corners
        if material.shading == "flat":
            if material.flat_at == "provoking":
                terms = self.formula(corners[2], self.corner_normal[k, 2],
                                     self.eye(corners[2]), material)
            else:
                c = corners.sum(axis=0) / 3
                terms = self.formula(c, self.face_normal[k], self.eye(c), material)
        elif material.shading == "gouraud":
            per = [self.formula(corners[i], self.corner_normal[k, i], self.eye(corners[i]),
                                material) for i in range(3)]
            terms = tuple(sum(b[i] * per[i][j] for i in range(3)) for j in range(3))
        else:
            n = b @ self.corner_normal[k]
            if np.sum(n * n) < DEGENERATE_NORMAL_SQ:
                n = self.face_normal[k]
            e = self.eye(P)
            if np.sum(self.face_normal[k] * e) < 0:
                n = -n
            terms = self.formula(P, n, e, material)
        return Sample(x, y, int(self.owner[k]), k, t, *terms)
