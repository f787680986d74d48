"""The bench's scenes, as pure :class:`blender_phong.scene.Scene` objects: the tessellated unit
sphere of the sweep (20 · 4^level triangles) and the box with coloured walls where global
illumination matters. Blender builds them from the scene files the runner writes, so Blender and
the evaluator start from the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from blender_phong import demo, meshgen
from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene

SPHERE_CENTRE = np.zeros(3)
SPHERE_RADIUS = 1.0

MATERIAL = dict(ambient=[0.04, 0.04, 0.05], diffuse=[0.2, 0.45, 0.8], specular=[0.6, 0.6, 0.6])


def _rotation(axis, angle):
    c, s = math.cos(angle), math.sin(angle)
    R = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _translation(t):
    M = np.eye(4)
    M[:3, 3] = t
    return M


def _sphere_lights():
    return [Light(name="Key", type="POINT", matrix_world=_translation((3.0, -4.0, 4.0)),
                  color=[1.0, 1.0, 1.0], intensity=0.8),
            Light(name="Fill", type="SUN", matrix_world=demo.sun_matrix((-0.6, -0.7, 0.3)),
                  color=[1.0, 0.95, 0.9], intensity=0.4)]


def sphere_camera(resolution):
    """Perspective camera 5 BU in front of the unit sphere; the sphere spans ~80 % of the
    frame (70 mm lens on a 36 mm sensor: 2.57 BU wide at the centre's depth)."""
    return Camera(matrix_world=demo.look_at((0.0, -5.0, 0.0), (0.0, 0.0, 0.0)), lens=70.0,
                  sensor_width=36.0, sensor_fit="HORIZONTAL", clip_start=0.1, clip_end=100.0,
                  resolution_x=int(resolution), resolution_y=int(resolution))


def sphere_material(mode="phong", exponent=8.0):
    return Material(name="Sphere", shading=mode, exponent=float(exponent), **MATERIAL)


def sphere_scene(level, resolution, mode="phong", exponent=8.0):
    """The sweep's scene: a smooth icosphere of ``level`` subdivisions (20 · 4^level
    triangles, vertices on the unit sphere, exact radial corner normals)."""
    mesh = meshgen.icosphere(level, radius=SPHERE_RADIUS, smooth=True)
    ob = MeshObject(name="Sphere", matrix_world=_translation(SPHERE_CENTRE),
                    positions=mesh.positions, triangles=mesh.triangles,
                    corner_normals=mesh.corner_normals)
    return Scene(camera=sphere_camera(resolution), lights=_sphere_lights(),
                 materials=[sphere_material(mode, exponent)], objects=[ob],
                 render=RenderInfo(engine="evaluator"))


def with_material(scene, mode, exponent):
    """``scene`` with its (single) material switched to ``mode`` and ``exponent``."""
    mat = replace(scene.materials[0], shading=mode, exponent=float(exponent))
    return Scene(camera=scene.camera, lights=scene.lights, materials=[mat],
                 objects=scene.objects, render=scene.render)


#: Box walls: (name, material index, model matrix of a 2×2 plane whose normal +Z faces inwards).
def _box_walls():
    return [
        ("Floor", 0, _translation((0.0, 0.0, 0.0))),
        ("Ceiling", 0, _translation((0.0, 0.0, 2.0)) @ _rotation("x", math.pi)),
        ("Back", 0, _translation((0.0, 1.0, 1.0)) @ _rotation("x", math.pi / 2)),
        ("Left", 1, _translation((-1.0, 0.0, 1.0)) @ _rotation("y", math.pi / 2)),
        ("Right", 2, _translation((1.0, 0.0, 1.0)) @ _rotation("y", -math.pi / 2)),
    ]


#: Material indices of the box's white surfaces (where colour bleeding shows).
BOX_WHITE = (0, 3)


def box_scene(resolution):
    """A box with a red left and a green right wall, open towards the camera, a white sphere
    inside and a point light under the ceiling: the scene where global illumination matters
    (colour bleeds from the walls onto the white floor, back wall, ceiling and sphere)."""
    materials = [
        Material(name="White", ambient=[0.03] * 3, diffuse=[0.75] * 3, specular=[0.0] * 3,
                 exponent=1.0, shading="phong"),
        Material(name="Red", ambient=[0.03, 0.005, 0.005], diffuse=[0.75, 0.08, 0.06],
                 specular=[0.0] * 3, exponent=1.0, shading="phong"),
        Material(name="Green", ambient=[0.005, 0.03, 0.005], diffuse=[0.1, 0.65, 0.1],
                 specular=[0.0] * 3, exponent=1.0, shading="phong"),
        Material(name="Ball", ambient=[0.03] * 3, diffuse=[0.75] * 3, specular=[0.3] * 3,
                 exponent=32.0, shading="phong"),
    ]
    plane = meshgen.plane(2.0, 8)
    objects = [MeshObject(name=name, matrix_world=M, positions=plane.positions,
                          triangles=plane.triangles, corner_normals=plane.corner_normals,
                          materials=[mi]) for name, mi, M in _box_walls()]
    ball = meshgen.icosphere(4, radius=0.45)
    objects.append(MeshObject(name="Ball", matrix_world=_translation((0.25, 0.2, 0.45)),
                              positions=ball.positions, triangles=ball.triangles,
                              corner_normals=ball.corner_normals, materials=[3]))
    lights = [Light(name="Lamp", type="POINT", matrix_world=_translation((0.0, 0.0, 1.8)),
                    color=[1.0, 1.0, 1.0], intensity=1.0)]
    camera = Camera(matrix_world=demo.look_at((0.0, -3.6, 1.0), (0.0, 0.0, 1.0)), lens=35.0,
                    sensor_width=36.0, sensor_fit="HORIZONTAL", resolution_x=int(resolution),
                    resolution_y=int(resolution))
    return Scene(camera=camera, lights=lights, materials=materials, objects=objects,
                 render=RenderInfo(engine="evaluator"))

