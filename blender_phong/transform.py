"""The lecture's vertex transformation, p' = D P C⁻¹ M p, with each matrix by its name.

- ``M``: object → world (the model matrix, ``obj.matrix_world``);
- ``C``: camera → world (``camera.matrix_world``); C⁻¹ takes world to camera coordinates;
- ``P``: camera → normalised device coordinates (NDC, each axis in [-1, 1] inside the frustum),
  built from Blender's own camera parameters the way ``BKE_camera_params_compute_viewplane``
  does (sensor fit, lens shift, orthographic scale, pixel aspect);
- ``D``: NDC → window coordinates in pixels, origin at the bottom-left corner of the image,
  so pixel (i, j) has its centre at (i + 0.5, j + 0.5).

All matrices are 4×4 float64, acting on column vectors (``M @ p``), row-major as Blender prints
them. Images elsewhere in the package are stored top row first, so window row j is image row
``height - 1 - j``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "camera_inverse",
    "face_normals",
    "normal_matrix",
    "P_matrix",
    "D_matrix",
    "project",
    "transform_points",
    "transform_normals",
    "image_size",
    "viewplane",
]


def _as_matrix(m, name="matrix"):
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4x4 matrix, got shape {m.shape}")
    return m


def transform_points(matrix, points):
    """Apply an affine or projective 4×4 matrix to points.

    matrix : (4, 4) float64
    points : (..., 3) float64
    returns : (..., 3) float64, divided by w (w = 1 for affine matrices)
    """
    matrix = _as_matrix(matrix)
    points = np.asarray(points, dtype=np.float64)
    if points.shape[-1] != 3:
        raise ValueError(f"points: expected shape (..., 3), got {points.shape}")
    homo = points @ matrix[:3, :3].T + matrix[:3, 3]
    w = points @ matrix[3, :3] + matrix[3, 3]
    return homo / w[..., None]


def normal_matrix(M):
    """(M⁻¹)ᵀ restricted to 3×3: the matrix that keeps normals perpendicular to surfaces under
    non-uniform scale (M itself would tilt them). Returns (3, 3) float64."""
    M = _as_matrix(M, "M")
    return np.linalg.inv(M[:3, :3]).T


def transform_normals(M, normals):
    """Object-space normals → world space by (M⁻¹)ᵀ, *not* normalised (the caller decides what a
    degenerate normal means).

    normals : (..., 3) float64, object space
    returns : (..., 3) float64, world space
    """
    normals = np.asarray(normals, dtype=np.float64)
    if normals.shape[-1] != 3:
        raise ValueError(f"normals: expected shape (..., 3), got {normals.shape}")
    return normals @ normal_matrix(M).T


def face_normals(M, positions, triangles):
    """World-space face normals, unnormalised: (M⁻¹)ᵀ · ((p1 − p0) × (p2 − p0)), object space.

    Transforming the object-space cross product (rather than crossing world-space edges) keeps the
    face normal on the same side as the transformed corner normals when M mirrors (det M < 0), as
    in Blender.

    positions : (n, 3) float64, object space
    triangles : (m, 3) int
    returns : (m, 3) float64, world space, length 2 × area in object space scaled by (M⁻¹)ᵀ
    """
    positions = np.asarray(positions, dtype=np.float64)
    triangles = np.asarray(triangles)
    p0, p1, p2 = (positions[triangles[:, k]] for k in range(3))
    return transform_normals(M, np.cross(p1 - p0, p2 - p0))


def camera_inverse(C):
    """C⁻¹: world → camera coordinates (camera looks down −Z, +Y up).

    The camera object's scale is dropped (each axis normalised), as Blender and Cycles do when
    they build the camera: scaling a camera does not zoom it.
    """
    C = _as_matrix(C, "C").copy()
    C[:3, :3] /= np.linalg.norm(C[:3, :3], axis=0)
    return np.linalg.inv(C)


def image_size(camera):
    """(width, height) in pixels: resolution × percentage / 100, as Blender truncates it."""
    pct = camera.resolution_percentage
    return (camera.resolution_x * pct // 100, camera.resolution_y * pct // 100)


def viewplane(camera):
    """Blender's view plane: (xmin, xmax, ymin, ymax) at depth ``clip_start`` for a perspective
    camera, or in camera units for an orthographic one, following
    ``BKE_camera_params_compute_viewplane`` (zoom 1, no offset)."""
    winx, winy = image_size(camera)
    aspx, aspy = camera.pixel_aspect_x, camera.pixel_aspect_y
    ycor = aspy / aspx
    fit = camera.sensor_fit
    if fit == "AUTO":
        sensor = camera.sensor_width
        fit = "HORIZONTAL" if aspx * winx >= aspy * winy else "VERTICAL"
    elif fit == "HORIZONTAL":
        sensor = camera.sensor_width
    else:
        sensor = camera.sensor_height
    if camera.type == "ORTHO":
        pixsize = camera.ortho_scale
    else:
        pixsize = sensor * camera.clip_start / camera.lens
    viewfac = winx if fit == "HORIZONTAL" else ycor * winy
    pixsize /= viewfac
    dx = camera.shift_x * viewfac
    dy = camera.shift_y * viewfac
    xmin, xmax = -0.5 * winx + dx, 0.5 * winx + dx
    ymin, ymax = -0.5 * ycor * winy + dy, 0.5 * ycor * winy + dy
    return xmin * pixsize, xmax * pixsize, ymin * pixsize, ymax * pixsize


def P_matrix(camera):
    """P: camera coordinates → clip coordinates, OpenGL convention (after division by w, NDC in
    [-1, 1]³ inside the frustum; near plane at z_ndc = −1). 4×4 float64."""
    xmin, xmax, ymin, ymax = viewplane(camera)
    n, f = camera.clip_start, camera.clip_end
    P = np.zeros((4, 4), dtype=np.float64)
    if camera.type == "ORTHO":
        P[0, 0] = 2.0 / (xmax - xmin)
        P[1, 1] = 2.0 / (ymax - ymin)
        P[2, 2] = -2.0 / (f - n)
        P[0, 3] = -(xmax + xmin) / (xmax - xmin)
        P[1, 3] = -(ymax + ymin) / (ymax - ymin)
        P[2, 3] = -(f + n) / (f - n)
        P[3, 3] = 1.0
    else:
        P[0, 0] = 2.0 * n / (xmax - xmin)
        P[1, 1] = 2.0 * n / (ymax - ymin)
        P[0, 2] = (xmax + xmin) / (xmax - xmin)
        P[1, 2] = (ymax + ymin) / (ymax - ymin)
        P[2, 2] = -(f + n) / (f - n)
        P[2, 3] = -2.0 * f * n / (f - n)
        P[3, 2] = -1.0
    return P


def D_matrix(camera):
    """D: NDC → window coordinates (pixels, origin bottom-left; z mapped to [0, 1]). 4×4."""
    w, h = image_size(camera)
    D = np.zeros((4, 4), dtype=np.float64)
    D[0, 0] = w / 2.0
    D[0, 3] = w / 2.0
    D[1, 1] = h / 2.0
    D[1, 3] = h / 2.0
    D[2, 2] = 0.5
    D[2, 3] = 0.5
    D[3, 3] = 1.0
    return D


def project(camera, M, points):
    """p' = D P C⁻¹ M p for object-space points.

    points : (..., 3) float64, object space (pass M = identity for world-space points)
    returns : window (..., 3) float64 (x, y in pixels from the bottom-left, z in [0, 1] inside
        the clip range) and depth (...,) float64, the camera-space distance along the view axis
        (−z_camera; positive in front of the camera).
    """
    C_inv = camera_inverse(camera.matrix_world)
    chain = D_matrix(camera) @ P_matrix(camera) @ C_inv @ _as_matrix(M, "M")
    points = np.asarray(points, dtype=np.float64)
    cam = transform_points(C_inv @ _as_matrix(M, "M"), points)
    return transform_points(chain, points), -cam[..., 2]
