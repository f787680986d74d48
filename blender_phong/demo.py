"""Built-in demo scenes, as :class:`blender_phong.scene.Scene` objects (no Blender needed).

``build(name, resolution=(w, h))`` returns a fresh scene; ``NAMES`` lists the names:

- ``ellipsoid``: a low-poly smooth UV sphere (Phong shading) beside a non-uniformly scaled
  sphere (an ellipsoid, whose normals need (M⁻¹)ᵀ), on a flat-shaded floor; one point and one
  sun light; perspective camera. (Not the Blender scene of ``blender-phong render --demo
  sphere``, which the add-on's headless entry builds in bpy.)
- ``modes``: three identical low-poly spheres, flat, Gouraud and Phong from left to right, under
  one point light: the lecture's comparison in one picture;
- ``ortho``: the ``modes`` spheres through an orthographic camera with a sun light (e is then the
  same everywhere).
"""

from __future__ import annotations

import numpy as np

from . import meshgen, variants
from .scene import Camera, Light, Material, MeshObject, RenderInfo, Scene

NAMES = ("ellipsoid", "modes", "ortho")


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """Camera-to-world matrix C (4×4) of a camera at ``eye`` looking at ``target``: Blender's
    camera looks down its local −Z with +Y up."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    C = np.eye(4)
    C[:3, 0], C[:3, 1], C[:3, 2], C[:3, 3] = r, u, -f, eye
    return C


def trs(translation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0), rotation_z=0.0):
    """Model matrix M = T · R_z · S (4×4)."""
    c, s = np.cos(rotation_z), np.sin(rotation_z)
    M = np.eye(4)
    M[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag(scale)
    M[:3, 3] = translation
    return M


def _object(name, mesh, M, material=0):
    return MeshObject(name=name, matrix_world=M, positions=mesh.positions,
                      triangles=mesh.triangles, corner_normals=mesh.corner_normals,
                      materials=[material])


def _camera(resolution, C, **kw):
    w, h = resolution
    return Camera(matrix_world=C, resolution_x=int(w), resolution_y=int(h), **kw)


def _ellipsoid(resolution):
    materials = [
        Material(name="Red Phong", ambient=[0.05, 0.01, 0.01], diffuse=[0.7, 0.1, 0.1],
                 specular=[0.5, 0.5, 0.5], exponent=40.0, shading="phong"),
        Material(name="Blue Phong", ambient=[0.01, 0.01, 0.05], diffuse=[0.1, 0.2, 0.7],
                 specular=[0.4, 0.4, 0.4], exponent=20.0, shading="phong"),
        Material(name="Floor", ambient=[0.03, 0.03, 0.03], diffuse=[0.5, 0.5, 0.45],
                 specular=[0.0, 0.0, 0.0], exponent=1.0, shading="flat"),
    ]
    objects = [
        _object("Sphere", meshgen.uv_sphere(16, 8), trs((-1.1, 0.0, 1.0)), 0),
        _object("Ellipsoid", meshgen.uv_sphere(16, 8), trs((1.2, 0.3, 0.8), (1.0, 0.5, 0.8),
                                                         rotation_z=0.6), 1),
        _object("Floor", meshgen.plane(8.0, 4), trs(), 2),
    ]
    lights = [
        Light(name="Point", type="POINT", matrix_world=trs((2.0, -3.0, 4.0)),
              color=[1.0, 1.0, 1.0], intensity=0.8),
        Light(name="Sun", type="SUN", matrix_world=sun_matrix((-0.5, -0.3, 1.0)),
              color=[1.0, 0.95, 0.9], intensity=0.4),
    ]
    camera = _camera(resolution, look_at((0.0, -7.0, 3.0), (0.0, 0.0, 0.8)), lens=40.0)
    return Scene(camera=camera, lights=lights, materials=materials, objects=objects,
                 render=RenderInfo(engine="evaluator"))


def sun_matrix(towards_light):
    """A sun's world matrix whose +Z axis points towards the light (it shines along −Z)."""
    z = np.asarray(towards_light, dtype=np.float64)
    z /= np.linalg.norm(z)
    x = np.cross((0.0, 1.0, 0.0), z)
    x /= np.linalg.norm(x)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2] = x, np.cross(z, x), z
    return M


def _modes_parts():
    base = dict(ambient=[0.05, 0.05, 0.05], diffuse=[0.2, 0.5, 0.8], specular=[0.6, 0.6, 0.6],
                exponent=30.0)
    materials = [Material(name=f"{m.capitalize()}", shading=m, **base)
                 for m in variants.MODE_NAMES]
    mesh = meshgen.uv_sphere(12, 6)
    objects = [_object(f"Sphere {m.name}", mesh, trs((2.4 * (i - 1), 0.0, 0.0)), i)
               for i, m in enumerate(materials)]
    return materials, objects


def _modes(resolution):
    materials, objects = _modes_parts()
    lights = [Light(name="Point", type="POINT", matrix_world=trs((0.0, -4.0, 3.0)),
                    color=[1.0, 1.0, 1.0], intensity=1.0)]
    camera = _camera(resolution, look_at((0.0, -9.0, 1.5), (0.0, 0.0, 0.0)), lens=45.0)
    return Scene(camera=camera, lights=lights, materials=materials, objects=objects)


def _ortho(resolution):
    materials, objects = _modes_parts()
    lights = [Light(name="Sun", type="SUN", matrix_world=sun_matrix((0.3, -1.0, 0.8)),
                    color=[1.0, 1.0, 1.0], intensity=1.0)]
    camera = _camera(resolution, look_at((0.0, -9.0, 1.5), (0.0, 0.0, 0.0)), type="ORTHO",
                     ortho_scale=8.0)
    return Scene(camera=camera, lights=lights, materials=materials, objects=objects)


_BUILDERS = {"ellipsoid": _ellipsoid, "modes": _modes, "ortho": _ortho}


def build(name, resolution=(640, 360)):
    """The demo scene ``name`` (one of :data:`NAMES`) at ``resolution`` = (width, height)."""
    if name not in _BUILDERS:
        raise ValueError(f"demo: unknown scene {name!r}; choose one of {', '.join(NAMES)}")
    w, h = resolution
    if int(w) < 1 or int(h) < 1:
        raise ValueError(f"demo: resolution must be at least 1x1, got {w}x{h}")
    return _BUILDERS[name]((int(w), int(h)))
