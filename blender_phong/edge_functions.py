"""A triangle on screen as a ray tracer sees it: normalised edge functions and a depth key.

For a camera-space triangle the rasteriser needs, per edge i, w_i = a x + b y + c, an affine
function of the window coordinates (x, y) whose zero line is the projected edge and whose value
over |∇w_i| is the signed pixel distance to it, and a depth key k(x, y) (smaller = nearer): see
:mod:`blender_phong.raster`'s docstring for the derivation (perspective: signed tetrahedron
volumes; orthographic: 2D edge functions). From the same coefficients come the exact 3D
barycentrics of a pixel ray's hit with the triangle's plane, and from the corners clipped to the
clip slab the triangle's screen box. Every function here is the numpy definition; the compiled
backend mirrors the hot ones (``backend.NumbaBackend``).
"""

from __future__ import annotations

import numpy as np

from . import transform

#: Triangles whose projected edge has a screen gradient below this (per pixel) are edge-on
#: slivers that cover no pixel centre; skipping them avoids dividing by ~0.
_MIN_GRADIENT = 1e-300


def pixel_rays(camera):
    """Affine map from window coordinates to the camera-space ray, from P and D.

    Returns (perspective, ux, u0, uy, v0): the ray through window (x, y) has direction
    (ux x + u0, uy y + v0, −1) for a perspective camera, or origin (ux x + u0, uy y + v0, 0) and
    direction (0, 0, −1) for an orthographic one.
    """
    w, h = transform.image_size(camera)
    P = transform.P_matrix(camera)
    persp = camera.type == "PERSP"
    # window → NDC: ndc = 2 x / w − 1; NDC → camera: invert P's x row at z = −1 (persp) or for
    # any z (ortho)
    ux, uy = 2.0 / (w * P[0, 0]), 2.0 / (h * P[1, 1])
    if persp:
        u0, v0 = (P[0, 2] - 1.0) / P[0, 0], (P[1, 2] - 1.0) / P[1, 1]
    else:
        u0, v0 = (-1.0 - P[0, 3]) / P[0, 0], (-1.0 - P[1, 3]) / P[1, 1]
    return persp, ux, u0, uy, v0


def _cross(a, b):
    """np.cross of (m, 3) rows as its three (m,) columns, the same operations (a1 b2 − a2 b1,
    …) without np.cross's general-axis set-up, which cost more than the products here."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


def setup(camera, cam):
    """Per-triangle coefficients from camera-space corners cam (m, 3, 3).

    Returns (coef (m, 12), grad (m, 3), ok (m,)):
    coef[:, 3i:3i+3] = (a, b, c) of the normalised edge function, signed pixel distance
        a x + b y + c ≥ 0 inside; coef[:, 9:12] the depth key k(x, y), affine, smaller = nearer
        (perspective: −1/depth, orthographic: depth);
    grad: |∇w_i| per edge, to recover barycentrics b_i ∝ grad_i · distance_i.
    """
    persp, ux, u0, uy, v0 = pixel_rays(camera)
    v = [cam[:, k] for k in range(3)]
    A, B, C = np.empty((3, len(cam))), np.empty((3, len(cam))), np.empty((3, len(cam)))
    for i in range(3):
        vj, vk = v[(i + 1) % 3], v[(i + 2) % 3]
        if persp:
            E0, E1, E2 = _cross(vj, vk)
            A[i], B[i] = E0 * ux, E1 * uy
            C[i] = E0 * u0 + E1 * v0 - E2
        else:
            e = vk - vj
            A[i], B[i] = -ux * e[:, 1], uy * e[:, 0]
            C[i] = vj[:, 0] * vk[:, 1] - vj[:, 1] * vk[:, 0] - u0 * e[:, 1] + v0 * e[:, 0]
    if persp:
        N = np.stack(_cross(v[1] - v[0], v[2] - v[0]), axis=1)   # (m, 3) as np.cross's
        nd0 = np.sum(N * v[0], axis=1)       # N·v0: which side of the plane the camera is on
        sign = np.sign(nd0)
        with np.errstate(divide="ignore", invalid="ignore"):
            # Σw / (N·v0) = 1 / depth; the key −1/depth is smaller for nearer hits
            key = -np.stack([A.sum(0), B.sum(0), C.sum(0)], axis=1) / nd0[:, None]
    else:
        S = C.sum(0)                          # Σw is constant: twice the signed screen area
        sign = np.sign(S)
        z = -cam[:, :, 2]                     # depth of each corner
        with np.errstate(divide="ignore", invalid="ignore"):
            key = np.stack([(A * z.T).sum(0), (B * z.T).sum(0), (C * z.T).sum(0)],
                           axis=1) / S[:, None]
    grad = np.hypot(A, B)                     # (3, m)
    ok = (sign != 0) & np.all(grad > _MIN_GRADIENT, axis=0) & np.all(np.isfinite(key), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(ok, sign, 0.0) / np.where(ok, grad, 1.0)
    coef = np.empty((len(cam), 12))
    for i in range(3):
        coef[:, 3 * i] = A[i] * scale[i]
        coef[:, 3 * i + 1] = B[i] * scale[i]
        coef[:, 3 * i + 2] = C[i] * scale[i]
    coef[:, 9:] = np.where(ok[:, None], key, 0.0)
    return coef, grad.T.copy(), ok


def key_to_depth(key, persp):
    """Depth from a depth key (inf stays inf: no hit)."""
    if persp:
        with np.errstate(divide="ignore"):
            return np.where(np.isinf(key), np.inf, -1.0 / key)
    return key



def clipped_boxes(cam, persp, ux, u0, uy, v0, near, far):
    """Screen bounding boxes (xmin, xmax, ymin, ymax), each (m,), of the camera-space triangles
    ``cam`` (m, 3, 3) clipped to near ≤ depth ≤ far, and a mask of triangles with anything left
    after clipping (``persp, ux, u0, uy, v0``: :func:`pixel_rays`).

    The clipped polygon's vertices are the corners inside the slab plus the points where edges
    cross either plane; the box of their projections bounds every ray hit in the slab.
    """
    depth = -cam[:, :, 2]                                    # (m, 3)
    pts, valid = [cam], [(depth >= near) & (depth <= far)]
    for plane in (near, far):
        for i in range(3):
            a, b = cam[:, i], cam[:, (i + 1) % 3]
            da, db = depth[:, i], depth[:, (i + 1) % 3]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (plane - da) / (db - da)
            crosses = (da - plane) * (db - plane) < 0
            t = np.where(crosses, t, 0.0)
            pts.append((a + t[:, None] * (b - a))[:, None, :])
            valid.append(crosses[:, None])
    pts = np.concatenate(pts, axis=1)                        # (m, 9, 3)
    valid = np.concatenate(valid, axis=1)                    # (m, 9)
    if persp:
        d = np.maximum(-pts[..., 2], near * 0.5)             # valid points have depth ≥ near
        x = (pts[..., 0] / d - u0) / ux
        y = (pts[..., 1] / d - v0) / uy
    else:
        x = (pts[..., 0] - u0) / ux
        y = (pts[..., 1] - v0) / uy
    big = np.inf
    xmin = np.where(valid, x, big).min(1)
    xmax = np.where(valid, x, -big).max(1)
    ymin = np.where(valid, y, big).min(1)
    ymax = np.where(valid, y, -big).max(1)
    return xmin, xmax, ymin, ymax, valid.any(1)


def hits_at(camera, tris, tri, pixel, offset):
    """The ray through sample ``offset`` (window units inside the pixel, (0.5, 0.5) the centre;
    any value, also outside the pixel) of flat image pixels ``pixel`` (k,) on the planes of
    triangles ``tri`` (k,): returns (barycentric (k, 3), world position (k, 3)). For points
    near a sample that are not the sample itself (the float32 range of a hit)."""
    width, height = transform.image_size(camera)
    used, local = np.unique(tri, return_inverse=True)
    local = local.reshape(-1)
    C_inv = transform.camera_inverse(camera.matrix_world)
    cam = transform.transform_points(C_inv, tris.world[used].reshape(-1, 3)).reshape(-1, 3, 3)
    coef, grad, _ = setup(camera, cam)
    b = barycentric(weights(coef, grad), local, pixel, width, height,
                     np.asarray(offset[0], float), np.asarray(offset[1], float))
    return b, mix(b, tris.world[tri])


def weights(coef, grad):
    """(m, 9) coefficients of the unnormalised barycentric weights W_i = |∇w_i| · distance_i =
    a_i x + b_i y + c_i (edge i's row of ``coef`` times its gradient): b_i = W_i / Σ W."""
    out = np.zeros((len(coef), 9))
    for i in range(3):
        out[:, 3 * i:3 * i + 3] = coef[:, 3 * i:3 * i + 3] * grad[:, i, None]
    return out


def hits(weights, world, tri, pix, width, height, ox, oy):
    """(barycentric (k, 3), world position (k, 3)) of the rays through samples ``pix`` on
    triangles ``tri``: :func:`barycentric` then :func:`mix`."""
    b = barycentric(weights, tri, pix, width, height, ox, oy)
    return b, mix(b, world[tri])


def barycentric(weights, tri, pix, width, height, ox, oy):
    """3D barycentrics (k, 3) of the ray through sample ``pix`` (flat image index) on the plane
    of triangle ``tri`` (k,), from :func:`weights` (one gather per sample)."""
    x = (pix % width) + ox
    y = (height - 1 - pix // width) + oy
    c = weights[tri]
    b = np.zeros((len(tri), 3))
    for i in range(3):
        b[:, i] = c[:, 3 * i] * x + c[:, 3 * i + 1] * y + c[:, 3 * i + 2]
    b /= (b[:, 0] + b[:, 1] + b[:, 2])[:, None]
    return b


def mix(b, W):
    # written out: a sum over an axis of 3 is slow
    return b[:, 0, None] * W[:, 0] + b[:, 1, None] * W[:, 1] + b[:, 2, None] * W[:, 2]

