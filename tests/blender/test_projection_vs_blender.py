"""The transform chain against a second method: Blender's own world_to_camera_view.

world_to_camera_view goes through camera.view_frame(), Blender's frame of the sensor with fit,
shift and pixel aspect applied, which is a different code path from our D P C⁻¹ product.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from study_scenes import euler_matrix

from blender_phong import transform as T
from blender_phong.scene import Camera
from phong_cli import blender_runner

pytestmark = [pytest.mark.blender]


CASES = [
    dict(type="PERSP", sensor_fit="AUTO", resolution_x=320, resolution_y=240),
    dict(type="PERSP", sensor_fit="AUTO", resolution_x=240, resolution_y=320),
    dict(type="PERSP", sensor_fit="VERTICAL", resolution_x=320, resolution_y=200, shift_x=0.2,
         shift_y=-0.1, pixel_aspect_x=1.0, pixel_aspect_y=1.5),
    dict(type="PERSP", sensor_fit="HORIZONTAL", resolution_x=200, resolution_y=300, lens=24,
         pixel_aspect_x=2.0, pixel_aspect_y=1.0, resolution_percentage=50),
    dict(type="ORTHO", sensor_fit="AUTO", resolution_x=300, resolution_y=200, ortho_scale=5,
         shift_x=-0.15),
    dict(type="ORTHO", sensor_fit="VERTICAL", resolution_x=300, resolution_y=200, ortho_scale=3,
         pixel_aspect_x=1.0, pixel_aspect_y=2.0, shift_y=0.3),
]


def full(case, i):
    d = dict(lens=50.0, sensor_width=36.0, sensor_height=24.0, shift_x=0.0, shift_y=0.0,
             ortho_scale=6.0, clip_start=0.1, clip_end=100.0, resolution_percentage=100,
             pixel_aspect_x=1.0, pixel_aspect_y=1.0)
    d.update(case)
    d["matrix_world"] = euler_matrix(1.1 + 0.1 * i, 0.05 * i, 0.3 - 0.2 * i,
                                     [7 - i, -6 + i, 5]).tolist()
    return d


def test_window_coordinates_match_blender_world_to_camera_view():
    rng = np.random.default_rng(7)
    cases = []
    for i, c in enumerate(CASES):
        d = full(c, i)
        C = np.array(d["matrix_world"])
        # points in front of the camera: camera-space x, y in a generous frustum, depth 2..20
        z = rng.uniform(2, 20, 40)
        cam_pts = np.stack([rng.uniform(-0.6, 0.6, 40) * z, rng.uniform(-0.6, 0.6, 40) * z, -z],
                           axis=1)
        d["points"] = (cam_pts @ C[:3, :3].T + C[:3, 3]).tolist()
        cases.append(d)
    probe = Path(__file__).with_name("projection_probe.py")
    proc = blender_runner.run_script(probe, [json.dumps(cases)], capture=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    blender = json.loads(proc.stdout.strip().splitlines()[-1])
    for d, got in zip(cases, blender):
        pts = np.array(d.pop("points"))
        cam = Camera(**d)
        w, h = T.image_size(cam)
        win, depth = T.project(cam, np.eye(4), pts)
        got = np.array(got)
        # world_to_camera_view: x, y in [0, 1] across the frame, z = depth along the view axis
        np.testing.assert_allclose(win[:, 0] / w, got[:, 0], atol=1e-5, err_msg=str(d))
        np.testing.assert_allclose(win[:, 1] / h, got[:, 1], atol=1e-5, err_msg=str(d))
        np.testing.assert_allclose(depth, got[:, 2], rtol=1e-5, err_msg=str(d))
