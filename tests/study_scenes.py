"""Small scenes shared by the evaluator-side tests (imported by name: tests/ is on sys.path)."""

import math

import numpy as np

from blender_phong import meshgen
from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene


def study_scene(width=160, height=120, engine="cycles"):
    """A smooth UV sphere seen from +Z by a 50 mm camera, one point light up and right.

    The camera looks straight down the axis, so the 45° meridians run through rows of pixel
    centres: those pixels are judged against both triangles (docs/verdict.md)."""
    m = meshgen.uv_sphere(16, 8)
    cam = Camera(matrix_world=[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 5], [0, 0, 0, 1]],
                 resolution_x=width, resolution_y=height)
    light = Light(matrix_world=[[1, 0, 0, 2], [0, 1, 0, 2], [0, 0, 1, 4], [0, 0, 0, 1]])
    ob = MeshObject(name="Sphere", matrix_world=np.eye(4), positions=m.positions,
                    triangles=m.triangles, corner_normals=m.corner_normals)
    return Scene(camera=cam, lights=[light], materials=[Material()], objects=[ob],
                 render=RenderInfo(engine=engine))


def euler_matrix(rx, ry, rz, loc=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0)):
    """4×4 world matrix T · Rz Ry Rx · S, Blender's XYZ Euler convention."""
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    rot_x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    rot_y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rot_z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = rot_z @ rot_y @ rot_x @ np.diag(scale)
    m[:3, 3] = loc
    return m
