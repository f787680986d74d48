"""Scenes for the verdict tests (docs/verdict.md): the shapes that make edge pixels plentiful.

Each builder takes the image size (w, h) and returns a pure :class:`blender_phong.scene.Scene`;
``scene(name, size, mode)`` sets every material to ``mode``. The Blender side builds the same
scene with ``phong_study.scene_import`` (tests/blender/verdict_runner.py). None of them is sized
for its edges: at 32×24 most of their object pixels lie in some triangle's edge band.

- ``torus``: a smooth, non-uniformly scaled low-poly torus (the case the verdict rule was found
with);
- ``dense``: a 9k-triangle sphere and a 5k-triangle icosphere: many triangles smaller than a pixel;
- ``slivers``: a disc fanned into 240 slivers (1.5° each) and a comb of needle-thin triangles;
- ``overlap``: a torus in front of a sphere in front of a floor, overlapping on screen;
- ``border``: a sphere and a floor cut by the frame's edges;
- ``grid``: an orthographic view of a tilted grid of triangles whose edges run exactly through
  pixel centres (every centre is an edge pixel), each triangle with its own leaning normals,
  so neighbours differ in every mode: where the renderer picks the other side of an edge the
  render matches a second candidate.
"""

from __future__ import annotations

import math

import numpy as np

from blender_phong import meshgen
from blender_phong.demo import look_at, trs
from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene

NAMES = ("torus", "dense", "slivers", "overlap", "border", "grid")
MODES = ("flat", "gouraud", "phong")


def torus(major=24, minor=12, R=1.0, r=0.38):
    """A torus around +Z: ``major`` × ``minor`` quads split as Blender splits them, with its
    exact (analytic) smooth normals."""
    u = 2 * math.pi * np.arange(major) / major
    v = 2 * math.pi * np.arange(minor) / minor
    uu, vv = np.meshgrid(u, v, indexing="ij")
    centre = np.stack([np.cos(uu), np.sin(uu), np.zeros_like(uu)], axis=-1)
    normal = np.stack([np.cos(vv) * np.cos(uu), np.cos(vv) * np.sin(uu), np.sin(vv)], axis=-1)
    pos = (R * centre + r * normal).reshape(-1, 3)
    nrm = normal.reshape(-1, 3)

    def vid(i, j):
        return (i % major) * minor + (j % minor)

    quads = np.array([[vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)]
                      for i in range(major) for j in range(minor)], dtype=np.int64)
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1).reshape(-1, 3)
    return meshgen.Mesh(pos, tris, nrm[tris])


def fan_disc(n=240, radius=1.0, wobble=0.15):
    """A disc of ``n`` slivers around its centre; each corner normal leans a little, so flat and
    Gouraud colours differ from sliver to sliver."""
    a = 2 * math.pi * np.arange(n) / n
    rim = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)], axis=1)
    pos = np.vstack([[0.0, 0.0, 0.0], rim])
    tris = np.array([[0, 1 + k, 1 + (k + 1) % n] for k in range(n)], dtype=np.int64)
    lean = np.stack([wobble * np.cos(3 * a), wobble * np.sin(5 * a), np.ones(n)], axis=1)
    lean /= np.linalg.norm(lean, axis=1, keepdims=True)
    nrm = np.vstack([[0.0, 0.0, 1.0], lean])
    return meshgen.Mesh(pos, tris, nrm[tris])


def comb(teeth=40, length=1.6, width=0.004, gap=0.04):
    """Needle-thin triangles side by side (each ``width`` wide at its base, a tooth every
    ``gap``): thinner than a pixel at every size the tests use."""
    pos, tris = [], []
    for k in range(teeth):
        x = k * gap
        pos += [[x, 0.0, 0.0], [x + width, 0.0, 0.0], [x + width / 2, length, 0.0]]
        tris.append([3 * k, 3 * k + 1, 3 * k + 2])
    pos = np.asarray(pos)
    tris = np.asarray(tris, dtype=np.int64)
    return meshgen.Mesh(pos, tris, meshgen.corner_normals(pos, tris, smooth=False))


def _material(name, kd, ka=0.05, ks=0.5, p=24.0):
    return Material(name=name, ambient=[ka] * 3, diffuse=list(kd), specular=[ks] * 3,
                    exponent=p)


def _object(name, mesh, M, material=0):
    return MeshObject(name=name, matrix_world=M, positions=mesh.positions,
                      triangles=mesh.triangles, corner_normals=mesh.corner_normals,
                      materials=[material])


def _lights():
    sun = np.eye(4)
    z = np.array([-0.4, -0.6, 0.7])
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    sun[:3, 0], sun[:3, 1], sun[:3, 2] = x, np.cross(z, x), z
    return [Light(name="Point", type="POINT", matrix_world=trs((2.5, -3.0, 3.5)),
                  intensity=0.9),
            Light(name="Sun", type="SUN", matrix_world=sun, color=[1.0, 0.95, 0.9],
                  intensity=0.35)]


def _scene(size, eye, target, materials, objects, lens=50.0):
    w, h = size
    cam = Camera(matrix_world=look_at(eye, target), lens=lens, resolution_x=int(w),
                 resolution_y=int(h))
    return Scene(camera=cam, lights=_lights(), materials=materials, objects=objects,
                 render=RenderInfo(engine="cycles"))


def _torus(size):
    M = trs((0.0, 0.0, 0.0), (1.3, 0.8, 1.0), rotation_z=0.5)
    M[:3, :3] = M[:3, :3] @ _rot_x(0.9)
    return _scene(size, (0.4, -5.0, 2.0), (0.0, 0.0, 0.0),
                  [_material("Torus", (0.8, 0.35, 0.2))], [_object("Torus", torus(), M)])


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _dense(size):
    return _scene(size, (0.3, -5.5, 1.6), (0.0, 0.0, 0.0),
                  [_material("Dense", (0.2, 0.5, 0.8)), _material("Ico", (0.7, 0.6, 0.2))],
                  [_object("Dense", meshgen.uv_sphere(96, 48, radius=0.9),
                           trs((-0.8, 0.0, 0.0))),
                   _object("Ico", meshgen.icosphere(4, radius=0.7), trs((1.0, 0.2, 0.1)), 1)])


def _slivers(size):
    M = np.eye(4)
    M[:3, :3] = _rot_x(1.0)
    M[:3, 3] = (-0.9, 0.0, 0.0)
    C = np.eye(4)
    C[:3, :3] = _rot_x(0.7)
    C[:3, 3] = (0.3, -0.8, -0.6)
    return _scene(size, (0.2, -4.2, 1.4), (0.0, 0.0, 0.0),
                  [_material("Fan", (0.6, 0.3, 0.7)), _material("Comb", (0.3, 0.7, 0.4))],
                  [_object("Fan", fan_disc(), M), _object("Comb", comb(), C, 1)])


def _overlap(size):
    M = trs((0.2, -0.9, 0.7), (0.9, 0.9, 0.9), rotation_z=0.3)
    M[:3, :3] = M[:3, :3] @ _rot_x(1.2)
    return _scene(size, (0.5, -6.0, 2.2), (0.0, 0.0, 0.4),
                  [_material("Torus", (0.8, 0.35, 0.2)), _material("Ball", (0.2, 0.5, 0.8)),
                   _material("Floor", (0.5, 0.5, 0.45), ks=0.2, p=8.0)],
                  [_object("Torus", torus(), M),
                   _object("Ball", meshgen.uv_sphere(24, 12, radius=0.8), trs((-0.3, 0.6, 0.8)),
                           1),
                   _object("Floor", meshgen.plane(6.0, 6), trs(), 2)], lens=45.0)


def _border(size):
    return _scene(size, (0.0, -4.0, 1.0), (0.0, 0.0, 0.3),
                  [_material("Ball", (0.2, 0.6, 0.5)), _material("Floor", (0.6, 0.5, 0.4),
                                                                 ks=0.3, p=8.0)],
                  [_object("Ball", meshgen.uv_sphere(32, 16, radius=1.1), trs((-1.3, 0.0, 1.0))),
                   _object("Floor", meshgen.plane(30.0, 10), trs(), 1)], lens=35.0)


def _grid(size):
    """A plane of (w/2) × (h/2) cells, 2 px each, seen straight down by an orthographic camera
    whose pixel centres lie on the cell edges and diagonals: window x = 2 i + 0.5 is a vertex
    column. Each triangle's corners share one leaning normal of its own."""
    w, h = size
    nx, ny = max(1, w // 2), max(1, h // 2)
    # world x = window x − w/2 (1 BU per pixel); vertices on centres: x = 2 i + 0.5 − w/2
    xs = 2.0 * np.arange(nx + 1) + 0.5 - w / 2
    ys = 2.0 * np.arange(ny + 1) + 0.5 - h / 2
    gx, gy = np.meshgrid(xs, ys, indexing="xy")
    pos = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)

    def vid(i, j):
        return j * (nx + 1) + i

    quads = np.array([[vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)]
                      for j in range(ny) for i in range(nx)], dtype=np.int64)
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1).reshape(-1, 3)
    k = np.arange(len(tris))
    lean = np.stack([0.35 * np.sin(1.7 * k), 0.35 * np.cos(2.3 * k), np.ones(len(k))], axis=1)
    lean /= np.linalg.norm(lean, axis=1, keepdims=True)
    mesh = meshgen.Mesh(pos, tris, np.repeat(lean[:, None, :], 3, axis=1))
    C = np.eye(4)
    C[2, 3] = 10.0
    cam = Camera(matrix_world=C, type="ORTHO", ortho_scale=float(max(w, h)),
                 sensor_fit="HORIZONTAL" if w >= h else "VERTICAL", resolution_x=int(w),
                 resolution_y=int(h), clip_end=50.0)
    if w < h:
        cam.sensor_fit = "VERTICAL"
    return Scene(camera=cam, lights=_lights(),
                 materials=[_material("Grid", (0.5, 0.55, 0.6), ks=0.4, p=12.0)],
                 objects=[_object("Grid", mesh, np.eye(4))], render=RenderInfo(engine="cycles"))


_BUILDERS = {"torus": _torus, "dense": _dense, "slivers": _slivers, "overlap": _overlap,
             "border": _border, "grid": _grid}


def scene(name, size, mode):
    """The verdict scene ``name`` at ``size`` (w, h), every material in ``mode``."""
    sc = _BUILDERS[name](size)
    for m in sc.materials:
        m.shading = mode
    return sc


#: The variants of :func:`variety`.
VARIETY = ("phong", "blinn", "ortho", "aa4")


def variety(mode, variant="phong"):
    """Two objects with their own materials (exponents 0, 7.5 and 64) under a point light with
    attenuation, a sun and two spot lights (one soft, one hard), as ``variant`` says: the
    Phong or the Blinn model, an orthographic camera, or 4 samples per pixel."""
    from dataclasses import replace

    sc = scene("overlap", (80, 60), mode)
    lights = list(sc.lights)
    lights.append(Light(name="Spot", type="SPOT",
                        matrix_world=sc.camera.matrix_world.copy(), intensity=2.0,
                        spot_size=0.6, spot_blend=0.4, attenuation=(0.5, 0.2, 0.05)))
    lights.append(Light(name="Hard", type="SPOT", matrix_world=lights[0].matrix_world.copy(),
                        intensity=1.5, spot_size=0.9, spot_blend=0.0))
    lights[0] = replace(lights[0], attenuation=(1.0, 0.3, 0.1))
    mats = [replace(m, exponent=[0.0, 7.5, 64.0][i % 3],
                    specular_model="blinn" if variant == "blinn" else "phong")
            for i, m in enumerate(sc.materials)]
    cam = replace(sc.camera, type="ORTHO", ortho_scale=4.0) if variant == "ortho" else sc.camera
    return replace(sc, camera=cam, lights=lights, materials=mats,
                   render=replace(sc.render, aa_samples=4 if variant == "aa4" else 1))
