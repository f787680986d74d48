"""The exact ground truth (``blender_phong.rays``): rays through pixel centres against the
transform chain, and ray–sphere hits against hand-computed distances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from blender_phong import demo, rays, transform
from blender_phong.scene import Camera
from phong_bench import scenes


def test_truth_hits_project_back_to_their_pixel_centres():
    # camera_rays is independent of transform.project (viewplane vs the D P C⁻¹ chain)
    res = 64
    scene = scenes.sphere_scene(0, res)
    origins, d = rays.camera_rays(scene.camera)
    rows, cols = np.meshgrid(np.arange(res), np.arange(res), indexing="ij")
    far = origins + 3.0 * d
    window, depth = transform.project(scene.camera, np.eye(4), far)
    assert np.allclose(window[..., 0], cols + 0.5, atol=1e-9)
    assert np.allclose(window[..., 1], res - 1 - rows + 0.5, atol=1e-9)
    assert np.all(depth > 0)


def test_orthographic_rays_are_parallel_and_start_on_their_pixel_centres():
    cam = Camera(matrix_world=demo.look_at((1.0, -6.0, 2.0), (0.0, 0.0, 0.5)), type="ORTHO",
                 ortho_scale=4.0, resolution_x=40, resolution_y=30)
    origins, d = rays.camera_rays(cam)
    assert np.allclose(d, -cam.view_axis, atol=1e-15)
    rows, cols = np.meshgrid(np.arange(30), np.arange(40), indexing="ij")
    window, _ = transform.project(cam, np.eye(4), origins + 2.0 * d)
    assert np.allclose(window[..., 0], cols + 0.5, atol=1e-9)
    assert np.allclose(window[..., 1], 30 - 1 - rows + 0.5, atol=1e-9)
    # 4 BU across 40 pixels: neighbouring origins are 0.1 BU apart
    assert np.linalg.norm(origins[0, 1] - origins[0, 0]) == pytest.approx(0.1, abs=1e-12)


def test_ray_sphere_entry_points_by_hand():
    x = np.array([1.0, 0.0, 0.0])
    origins = np.array([[-5.0, 0.0, 0.0],     # head on: enters at x = -1, t = 4
                        [-5.0, 0.6, 0.0],     # off axis: t = 5 - sqrt(1 - 0.36) = 4.2
                        [-5.0, 1.0, 0.0],     # tangent: t = 5
                        [-5.0, 1.2, 0.0],     # misses
                        [5.0, 0.0, 0.0],      # the sphere is behind the origin: t = -6
                        [0.2, 0.0, 0.0]])     # starts inside
    t, hit = rays.ray_sphere(origins, np.broadcast_to(x, origins.shape), np.zeros(3), 1.0)
    assert hit.tolist() == [True, True, True, False, False, False]
    assert t[:3] == pytest.approx([4.0, 4.2, 5.0], abs=1e-12)


def test_shaded_sphere_is_the_formula_at_the_entry_point():
    # An odd resolution puts a pixel centre on the optical axis: it enters the unit sphere at
    # (0, -1, 0), normal (0, -1, 0), e = (0, -1, 0). One point light straight above the camera
    # direction's hit point at (0, -3, 0): L = (0, -1, 0), so n·L = 1 and R·e = 1.
    scene = scenes.sphere_scene(0, 33, "phong", 8.0)
    light = scene.lights[0]
    light.matrix_world = np.eye(4)
    light.matrix_world[:3, 3] = (0.0, -3.0, 0.0)
    light.attenuation = None
    image, coverage = rays.shade_sphere(scene.camera, [light], scene.materials[0])
    m = scene.materials[0]
    assert coverage[16, 16]
    expected = light.radiance * (m.ambient + m.diffuse + m.specular)
    assert np.allclose(image[16, 16], expected, atol=1e-12)
    assert math.isclose(float(coverage.mean()), float(coverage.sum()) / 33 ** 2)
    assert np.all(image[~coverage] == 0)
