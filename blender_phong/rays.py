"""Exact geometry for ground truth: a ray through every pixel centre and the exact sphere.

What a tessellated sphere should look like is the formula evaluated on the sphere itself: each
pixel's ray hits it exactly, with the exact normal (hit − centre) / r. The accuracy-versus-time
bench and the tessellation demo (docs/accuracy-vs-time.md, docs/demos.md) measure their meshes
against :func:`shade_sphere`.

The rays come from Blender's view plane (:func:`blender_phong.transform.viewplane`), not from
inverting P and D, so they are a second route to the pixels, independent of the transform
chain the rasteriser uses.
"""

from __future__ import annotations

import numpy as np

from . import lighting, transform


def camera_rays(camera):
    """A ray through every pixel centre of ``camera``'s image.

    camera : :class:`blender_phong.scene.Camera`
    Returns (origins, directions): (H, W, 3) float64 world space each, directions unit length,
    top image row first (image row i is window row H − 1 − i). A perspective camera's rays start
    at its position; an orthographic camera's start on its view plane and run along its −Z.
    """
    w, h = transform.image_size(camera)
    xmin, xmax, ymin, ymax = transform.viewplane(camera)
    x = xmin + (np.arange(w) + 0.5) / w * (xmax - xmin)
    y = ymin + (h - 1 - np.arange(h) + 0.5) / h * (ymax - ymin)
    X, Y = np.meshgrid(x, y)                          # (H, W): row 0 is the top of the image
    C = np.asarray(camera.matrix_world, dtype=np.float64)
    R = C[:3, :3] / np.linalg.norm(C[:3, :3], axis=0)
    if camera.type == "ORTHO":
        local = np.stack([X, Y, np.zeros_like(X)], axis=-1)
        origins = local @ R.T + C[:3, 3]
        directions = np.broadcast_to(-R[:, 2], origins.shape).copy()
    else:
        local = np.stack([X, Y, np.full_like(X, -camera.clip_start)], axis=-1)
        directions = lighting.normalize(local @ R.T)
        origins = np.broadcast_to(C[:3, 3], directions.shape).copy()
    return origins, directions


def ray_sphere(origins, directions, centre, radius):
    """Where each ray enters a sphere seen from outside.

    origins, directions : (..., 3) float64, directions unit length
    centre : (3,) float64; radius : float > 0
    Returns (t, hit): (...,) float64 distances along the rays to the entry point, and (...,)
    bool. A ray that misses, whose entry point lies behind its origin (t ≤ 0: a sphere behind
    the camera), or that starts inside the sphere has hit False (its t is meaningless).
    """
    origins = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    oc = origins - np.asarray(centre, dtype=np.float64)
    b = np.sum(d * oc, axis=-1)
    c = np.sum(oc * oc, axis=-1) - float(radius) ** 2
    disc = b * b - c
    hit = disc >= 0.0
    t = -b - np.sqrt(np.where(hit, disc, 0.0))
    return t, hit & (t > 0.0)


def shade_sphere(camera, lights, material, centre=(0.0, 0.0, 0.0), radius=1.0):
    """The exact sphere (``centre``, ``radius``) seen by ``camera``, lit by the formula.

    lights : list of :class:`blender_phong.scene.Light`; material : a
    :class:`blender_phong.scene.Material` (its shading mode is ignored: every pixel is lit).
    Returns (image, coverage): (H, W, 3) float64 linear RGB, 0 off the sphere, and (H, W) bool,
    top row first.
    """
    centre = np.asarray(centre, dtype=np.float64)
    origins, d = camera_rays(camera)
    t, hit = ray_sphere(origins, d, centre, radius)
    points = origins + np.where(hit, t, 0.0)[..., None] * d
    normals = (points - centre) / float(radius)
    eye = (np.broadcast_to(camera.view_axis, points.shape) if camera.type == "ORTHO"
           else camera.position - points)
    terms = lighting.shade_material(points[hit], normals[hit], eye[hit], material,
                                    lights)
    image = np.zeros(points.shape)
    image[hit] = terms.total
    return image, hit
