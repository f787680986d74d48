"""The transform chain p' = D P C⁻¹ M p on cameras whose answer is computed by hand."""

import math

import numpy as np
import pytest

from blender_phong import transform as T
from blender_phong.scene import Camera


def camera_at(z=10.0, **kw):
    C = np.eye(4)
    C[2, 3] = z
    kw.setdefault("resolution_x", 100)
    kw.setdefault("resolution_y", 50)
    return Camera(matrix_world=C, **kw)


def window(cam, pts, M=None):
    w, depth = T.project(cam, np.eye(4) if M is None else M, np.asarray(pts, float))
    return w[..., :2], depth


def test_perspective_horizontal_fit():
    # lens 50 mm, sensor 36 mm: at depth 10 the image is 10·36/50 = 7.2 BU wide over 100 px.
    cam = camera_at()
    xy, depth = window(cam, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(xy[0], [50, 25], atol=1e-12)
    np.testing.assert_allclose(xy[1], [50 + 100 / 7.2, 25], atol=1e-12)
    np.testing.assert_allclose(xy[2], [50, 25 + 100 / 7.2], atol=1e-12)
    np.testing.assert_allclose(depth, 10.0, atol=1e-12)


def test_perspective_vertical_fit_uses_sensor_height():
    # VERTICAL: 24 mm spans the 50 px height: at depth 10 that is 10·24/50 = 4.8 BU.
    cam = camera_at(sensor_fit="VERTICAL")
    xy, _ = window(cam, [[0, 1, 0], [1, 0, 0]])
    np.testing.assert_allclose(xy[0], [50, 25 + 50 / 4.8], atol=1e-12)
    np.testing.assert_allclose(xy[1], [50 + 50 / 4.8, 25], atol=1e-12)


def test_auto_fit_switches_to_vertical_for_portrait_images_but_keeps_sensor_width():
    # AUTO on a 50×100 image fits the *width* sensor (36 mm) to the larger (vertical) side.
    cam = camera_at(resolution_x=50, resolution_y=100)
    xy, _ = window(cam, [[0, 1, 0]])
    np.testing.assert_allclose(xy[0], [25, 50 + 100 / 7.2], atol=1e-12)


def test_lens_shift_is_a_fraction_of_the_fitted_dimension():
    # shift_x 0.1 moves the view plane by 0.1 × 100 px: the world origin lands 10 px left.
    cam = camera_at(shift_x=0.1, shift_y=-0.2)
    xy, _ = window(cam, [[0, 0, 0]])
    np.testing.assert_allclose(xy[0], [40, 25 + 20], atol=1e-12)


def test_non_square_pixels():
    # pixel aspect 2:1 — each pixel is twice as wide as tall. Horizontally still 7.2 BU over
    # 100 px (0.072 BU/px); vertically pixels are half that: 0.036 BU/px.
    cam = camera_at(pixel_aspect_x=2.0, pixel_aspect_y=1.0)
    xy, _ = window(cam, [[1, 1, 0]])
    np.testing.assert_allclose(xy[0], [50 + 1 / 0.072, 25 + 1 / 0.036], atol=1e-9)


def test_vertical_fit_with_shift_and_non_square_pixels():
    # VERTICAL fit, aspect y/x = 0.5: viewfac = ycor·winy = 25 "pixels"; sensor 24 mm at depth
    # 10 spans 4.8 BU over those 25 units, i.e. 50 real rows (0.096 BU/row). Columns are twice
    # as wide: 0.192 BU/col. shift_y 0.1 moves the plane up by 0.1·viewfac units = 5 rows.
    cam = camera_at(sensor_fit="VERTICAL", pixel_aspect_x=2.0, pixel_aspect_y=1.0, shift_y=0.1)
    xy, _ = window(cam, [[0.192, 0.096, 0]])
    np.testing.assert_allclose(xy[0], [51, 25 + 1 - 5], atol=1e-9)


def test_orthographic_scale_and_depth():
    cam = camera_at(type="ORTHO", ortho_scale=4.0)
    xy, depth = window(cam, [[1, 1, 0], [1, 1, -5]])
    np.testing.assert_allclose(xy, [[75, 50], [75, 50]], atol=1e-12)
    np.testing.assert_allclose(depth, [10, 15], atol=1e-12)


def test_resolution_percentage():
    cam = camera_at(resolution_x=200, resolution_y=100, resolution_percentage=50)
    assert T.image_size(cam) == (100, 50)
    xy, _ = window(cam, [[1, 0, 0]])
    np.testing.assert_allclose(xy[0], [50 + 100 / 7.2, 25], atol=1e-12)


def test_chain_equals_the_product_of_named_matrices_with_a_rotated_camera_and_model():
    # Camera at (0, -10, 0) looking along +Y (rotated 90° about X), object moved and scaled.
    C = np.array([[1, 0, 0, 0], [0, 0, -1, -10], [0, 1, 0, 0], [0, 0, 0, 1]], float)
    cam = Camera(matrix_world=C, resolution_x=100, resolution_y=50)
    M = np.diag([2.0, 3.0, 4.0, 1.0])
    M[:3, 3] = [0.5, 0, 0.25]
    p = np.array([0.5, 0.0, 0.0])  # world (1.5, 0, 0.25): 10 BU in front of the camera
    xy, depth = window(cam, [p], M)
    np.testing.assert_allclose(depth, [10.0], atol=1e-12)
    np.testing.assert_allclose(xy[0], [50 + 1.5 * 100 / 7.2, 25 + 0.25 * 100 / 7.2], atol=1e-12)
    # and the same through the lecture's product, written out
    chain = T.D_matrix(cam) @ T.P_matrix(cam) @ np.linalg.inv(C) @ M
    h = chain @ np.append(p, 1.0)
    np.testing.assert_allclose(h[:2] / h[3], xy[0], atol=1e-12)


def test_near_and_far_planes_map_to_window_depth_0_and_1():
    cam = camera_at(clip_start=0.5, clip_end=20.0)
    w, _ = T.project(cam, np.eye(4), np.array([[0, 0, 9.5], [0, 0, -10.0]]))
    np.testing.assert_allclose(w[:, 2], [0.0, 1.0], atol=1e-12)


def test_normal_matrix_keeps_normals_perpendicular_under_non_uniform_scale():
    # A plane through the origin with normal (1, 1, 0)/√2, scaled by (3, 1, 1).
    M = np.diag([3.0, 1.0, 1.0, 1.0])
    n = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    tangent = np.array([1.0, -1.0, 0.0])
    t_world = M[:3, :3] @ tangent
    right = T.transform_normals(M, n)
    wrong = M[:3, :3] @ n
    assert abs(np.dot(right, t_world)) < 1e-15
    assert abs(np.dot(wrong, t_world)) > 1.0
    # hand: (M⁻¹)ᵀ = diag(1/3, 1, 1)
    np.testing.assert_allclose(right, n * [1 / 3, 1, 1], atol=1e-15)


def test_face_normal_of_a_mirrored_object_agrees_with_its_transformed_corner_normals():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    tri = np.array([[0, 1, 2]])
    M = np.diag([-1.0, 1.0, 1.0, 1.0])
    nf = T.face_normals(M, pos, tri)[0]
    corner = T.transform_normals(M, [0.0, 0.0, 1.0])
    assert np.dot(nf, corner) > 0
    # crossing the world-space edges instead would point the other way
    pw = T.transform_points(M, pos)
    assert np.dot(np.cross(pw[1] - pw[0], pw[2] - pw[0]), corner) < 0


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="4x4"):
        T.transform_points(np.eye(3), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="points"):
        T.transform_points(np.eye(4), np.zeros((1, 2)))
