"""Procedural meshes for demos, tests and benchmarks: UV sphere, icosphere and plane.

Every generator returns a :class:`Mesh` of object-space arrays in the scene format's layout
(``docs/scene-format.md``): positions (n, 3) float64, triangles (m, 3) int64 with
counter-clockwise corners seen from outside (so the face normal points outwards), and corner
normals (m, 3, 3) float64, either smooth or flat.

Quads are split the way Blender's loop triangulation splits a quad (a, b, c, d): into (a, b, c)
and (a, c, d), so a UV sphere here has the same triangle layout as an exported Blender UV sphere
(quads between rings, triangle fans at the poles). Vertex order is not Blender's; the evaluator
does not depend on it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .lighting import normalize


class Mesh(NamedTuple):
    """positions (n, 3), triangles (m, 3) int64, corner_normals (m, 3, 3), object space."""

    positions: np.ndarray
    triangles: np.ndarray
    corner_normals: np.ndarray


def _quads_to_triangles(quads):
    """(q, 4) quads (a, b, c, d) → (2q, 3) triangles (a, b, c), (a, c, d), interleaved per quad as
    Blender emits them."""
    quads = np.asarray(quads, dtype=np.int64)
    tris = np.empty((len(quads), 2, 3), dtype=np.int64)
    tris[:, 0] = quads[:, [0, 1, 2]]
    tris[:, 1] = quads[:, [0, 2, 3]]
    return tris.reshape(-1, 3)


def face_normals(positions, triangles):
    """Unit face normals (m, 3) of object-space triangles (zero for a degenerate triangle)."""
    p = positions[triangles]
    return normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))


def corner_normals(positions, triangles, smooth=True):
    """Corner normals (m, 3, 3).

    smooth=False: every corner gets its triangle's face normal.
    smooth=True: every corner gets its vertex's normal, the corner-angle-weighted mean of the
    adjacent face normals (Blender weights by corner angle too, though per polygon rather than
    per triangle; the exporter passes Blender's own normals, so this only has to be plausible).
    """
    positions = np.asarray(positions, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    fn = face_normals(positions, triangles)
    if not smooth:
        return np.repeat(fn[:, None, :], 3, axis=1)
    p = positions[triangles]
    angles = np.empty(triangles.shape)
    for k in range(3):
        a = normalize(p[:, (k + 1) % 3] - p[:, k])
        b = normalize(p[:, (k + 2) % 3] - p[:, k])
        angles[:, k] = np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))
    acc = np.zeros_like(positions)
    for k in range(3):
        np.add.at(acc, triangles[:, k], fn * angles[:, k, None])
    return normalize(acc)[triangles]


def uv_sphere(segments=32, rings=16, radius=1.0, smooth=True):
    """Blender-style UV sphere: ``segments`` meridians, ``rings`` latitude bands, poles on ±Z.

    Triangles: 2 · segments · (rings − 1) (a fan at each pole, quads between).
    """
    if segments < 3 or rings < 2:
        raise ValueError(f"uv_sphere: need segments >= 3 and rings >= 2, got {segments}, {rings}")
    theta = np.pi * np.arange(1, rings) / rings                # polar angle of each inner ring
    phi = 2.0 * np.pi * np.arange(segments) / segments
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring_pts = np.stack([st * np.cos(phi), st * np.sin(phi), ct * np.ones_like(phi)], axis=-1)
    ring_pts = ring_pts.reshape(-1, 3)
    top, bottom = 0, 1 + len(ring_pts)
    positions = np.vstack([[0.0, 0.0, 1.0], ring_pts, [0.0, 0.0, -1.0]]) * radius

    def vid(r, s):
        return 1 + r * segments + (s % segments)

    s = np.arange(segments)
    # counter-clockwise seen from outside: going round +phi is anticlockwise seen from +Z
    top_fan = np.stack([np.full(segments, top), vid(0, s), vid(0, s + 1)], axis=1)
    r = np.arange(rings - 2)[:, None]
    quads = np.stack([vid(r, s), vid(r + 1, s), vid(r + 1, s + 1), vid(r, s + 1)],
                     axis=-1).reshape(-1, 4)
    bottom_fan = np.stack([vid(rings - 2, s + 1), vid(rings - 2, s), np.full(segments, bottom)],
                          axis=1)
    triangles = np.vstack([top_fan, _quads_to_triangles(quads), bottom_fan]).astype(np.int64)
    if smooth:
        # the exact sphere normal is what a smooth sphere approximates; use it at every corner
        normals = (positions / radius)[triangles]
    else:
        normals = corner_normals(positions, triangles, smooth=False)
    return Mesh(positions, triangles, normals)


_ICO_PHI = (1.0 + 5.0 ** 0.5) / 2.0


def icosphere(subdivisions=2, radius=1.0, smooth=True):
    """Icosphere: an icosahedron split ``subdivisions`` times (20 · 4^s triangles), on a sphere."""
    if subdivisions < 0:
        raise ValueError(f"icosphere: subdivisions must be >= 0, got {subdivisions}")
    t = _ICO_PHI
    verts = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                      [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
                     dtype=np.float64)
    faces = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                      [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                      [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                      [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    verts = normalize(verts)
    for _ in range(subdivisions):
        # one midpoint per undirected edge, found by sorting edge keys (no Python dict)
        edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        key = np.sort(edges, axis=1)
        uniq, inverse = np.unique(key, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        mids = normalize(verts[uniq[:, 0]] + verts[uniq[:, 1]])
        m = len(faces)
        a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
        ab, bc, ca = (len(verts) + inverse[k * m:(k + 1) * m] for k in range(3))
        verts = np.vstack([verts, mids])
        faces = np.concatenate([np.stack(x, axis=1) for x in
                                ((a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca))])
    positions = verts * radius
    if smooth:
        normals = verts[faces]
    else:
        normals = corner_normals(positions, faces, smooth=False)
    return Mesh(positions, faces.astype(np.int64), normals)


def plane(size=2.0, subdivisions=1):
    """A square in the XY plane centred at the origin, normal +Z, split into
    ``subdivisions`` × ``subdivisions`` quads (2 triangles each)."""
    if subdivisions < 1:
        raise ValueError(f"plane: subdivisions must be >= 1, got {subdivisions}")
    n = subdivisions + 1
    g = np.linspace(-size / 2.0, size / 2.0, n)
    x, y = np.meshgrid(g, g, indexing="xy")                   # row = y, column = x
    positions = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    r, c = np.meshgrid(np.arange(subdivisions), np.arange(subdivisions), indexing="ij")
    v = (r * n + c).ravel()
    quads = np.stack([v, v + 1, v + n + 1, v + n], axis=1)    # anticlockwise seen from +Z
    triangles = _quads_to_triangles(quads)
    normals = np.zeros((len(triangles), 3, 3))
    normals[..., 2] = 1.0
    return Mesh(positions, triangles, normals)
