"""The rasteriser against closed forms: areas, an analytic disc, rays through pixel centres."""

from __future__ import annotations

import math

import numpy as np
import pytest

from blender_phong import demo, meshgen, raster, tiles, transform
from blender_phong.scene import Camera, MeshObject
from blender_phong.tolerances import EDGE_PIXELS

look_at = demo.look_at


def down_camera(height=5.0, **kw):
    """Camera at (0, 0, height) looking down −Z (world +Y is image up)."""
    C = np.eye(4)
    C[2, 3] = height
    return Camera(matrix_world=C, **kw)


def mesh_object(mesh, M=None, name="ob"):
    return MeshObject(name=name, matrix_world=np.eye(4) if M is None else M,
                      positions=mesh.positions, triangles=mesh.triangles,
                      corner_normals=mesh.corner_normals)


def quad_object(corners, name="quad"):
    corners = np.asarray(corners, dtype=np.float64)
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    normals = np.zeros((2, 3, 3))
    normals[..., 2] = 1.0
    return MeshObject(name=name, matrix_world=np.eye(4), positions=corners, triangles=tris,
                      corner_normals=normals)


@pytest.fixture(scope="session")
def run(backend):
    """Rasterise ``objects`` as ``camera`` sees them on the backend under test (each test that
    takes this runs on numpy and on numba: conftest's ``backend``)."""
    def rasterize(camera, objects):
        return raster.rasterize(camera, raster.soup(objects), backend=backend)

    return rasterize


def pixel_rays_by_inverse(camera):
    """Per pixel centre, a world-space ray (origin, unit direction), by inverting the lecture's
    chain D P C⁻¹ numerically: independent of the rasteriser's own ray set-up."""
    w, h = transform.image_size(camera)
    chain = transform.D_matrix(camera) @ transform.P_matrix(camera) @ \
        transform.camera_inverse(camera.matrix_world)
    inv = np.linalg.inv(chain)
    jj, ii = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    x, y = ii + 0.5, (h - 1 - jj) + 0.5                    # image row r is window row h-1-r
    a = transform.transform_points(inv, np.stack([x, y, np.zeros_like(x)], -1))
    b = transform.transform_points(inv, np.stack([x, y, np.full_like(x, 0.5)], -1))
    d = b - a
    return a, d / np.linalg.norm(d, axis=-1, keepdims=True)


def shoelace(xy):
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


# --- coverage ----------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_quad_pixel_count_matches_projected_area(kind, run):
    cam = Camera(matrix_world=look_at((0.3, -4.0, 3.2), (0.0, 0.0, 0.0)), type=kind,
                 resolution_x=320, resolution_y=240, lens=40.0, ortho_scale=4.4)
    corners = np.array([[-1.7, -1.3, 0.0], [1.9, -1.1, 0.0], [1.5, 1.6, 0.0], [-1.2, 1.4, 0.0]])
    r = run(cam, [quad_object(corners)])
    win, _ = transform.project(cam, np.eye(4), corners)
    area = shoelace(win[:, :2])
    perimeter = np.sum(np.linalg.norm(win[:, :2] - np.roll(win[:, :2], -1, 0), axis=1))
    assert area > 0.3 * 320 * 240                           # it does fill most of the screen
    assert (win[:, 0] > 0).all() and (win[:, 0] < 320).all()   # and lies inside it
    assert (win[:, 1] > 0).all() and (win[:, 1] < 240).all()
    # every covered centre lies within √2/2 px of the polygon and vice versa
    assert abs(r.coverage.sum() - area) <= perimeter * math.sqrt(0.5) + math.pi
    # the two triangles share an edge: no pixel is lost or double counted in the id image
    assert set(np.unique(r.triangle)) == {-1, 0, 1}


def test_screen_filling_quad_covers_every_pixel(run):
    cam = down_camera(resolution_x=64, resolution_y=48)
    s = 50.0
    r = run(cam, [quad_object([[-s, -s, 0], [s, -s, 0], [s, s, 0], [-s, s, 0]])])
    assert r.coverage.all()
    np.testing.assert_allclose(r.depth, 5.0, rtol=1e-12)


@pytest.mark.parametrize("kind", ["ORTHO", "PERSP"])
def test_sphere_silhouette_between_inscribed_and_circumscribed_discs(kind, run):
    """The polygonal silhouette of a sphere mesh lies between the discs of its inscribed sphere
    (nearest face plane) and its circumscribed sphere (the vertices), both analytic."""
    mesh = meshgen.uv_sphere(48, 24)
    p = mesh.positions[mesh.triangles]
    fn = meshgen.face_normals(mesh.positions, mesh.triangles)
    r_in = np.min(np.abs(np.sum(fn * p[:, 0], axis=1)))
    dist = 6.0
    cam = down_camera(dist, type=kind, resolution_x=200, resolution_y=200, lens=50.0,
                      sensor_fit="HORIZONTAL", ortho_scale=3.0)
    r = run(cam, [mesh_object(mesh)])
    origin, direction = pixel_rays_by_inverse(cam)
    if kind == "ORTHO":
        radial = np.hypot(origin[..., 0], origin[..., 1])       # distance of the ray from axis
        inner, outer = r_in, 1.0
    else:
        # angle between the pixel's ray and the view axis; the sphere subtends asin(R / d)
        radial = np.arccos(np.clip(-direction[..., 2], -1, 1))
        inner, outer = math.asin(r_in / dist), math.asin(1.0 / dist)
    assert r.coverage[radial < inner * (1 - 1e-9)].all()
    assert not r.coverage[radial > outer * (1 + 1e-9)].any()
    # and the count is the disc's area to within the tessellation band
    px = 200 / 3.0 if kind == "ORTHO" else None
    if px:
        assert math.pi * (r_in * px - 1) ** 2 <= r.coverage.sum() <= math.pi * (px + 1) ** 2


def test_edge_mask_small_for_low_poly_sphere(run):
    mesh = meshgen.uv_sphere(16, 8)
    cam = Camera(matrix_world=look_at((0, -4, 1), (0, 0, 0)), resolution_x=256,
                 resolution_y=256, sensor_fit="HORIZONTAL", lens=50.0)
    r = run(cam, [mesh_object(mesh)])
    assert r.coverage.sum() > 10000
    assert 0 < r.edge.sum() < 0.01 * r.coverage.sum()


def test_edge_mask_marks_pixels_at_exact_edges(run):
    """With the quad's edge exactly through a column of pixel centres, that column is an edge
    column on both the inside and the outside and no other column is."""
    cam = down_camera(type="ORTHO", ortho_scale=10.0, resolution_x=10, resolution_y=10)
    # 1 BU per pixel; x = 0.5 BU is window x = 5.5, the centres of column 5
    r = run(cam, [quad_object([[-3.0, -3.0, 0], [0.5, -3.0, 0], [0.5, 3.0, 0], [-3.0, 3.0, 0]])])
    cols = np.flatnonzero(r.edge.any(axis=0))
    # the other edges (x = -3, y = ±3) are at window 2.0 and 8.0, half a pixel from any centre
    assert set(cols) == {5}
    assert r.edge[:, 5].sum() >= 6
    assert not r.edge[:, 4].any()


# --- barycentrics, positions, depth -----------------------------------------------------------


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_barycentrics_sum_to_one_and_hits_lie_on_pixel_rays(kind, run):
    mesh = meshgen.icosphere(2)
    M = np.diag([1.3, 0.7, 1.0, 1.0])
    M[:3, 3] = (0.2, 0.1, 0.0)
    cam = Camera(matrix_world=look_at((1.0, -4.0, 2.0), (0, 0, 0)), type=kind,
                 resolution_x=96, resolution_y=64, ortho_scale=4.0)
    r = run(cam, [mesh_object(mesh, M)])
    cov = r.coverage
    b = r.barycentric[cov]
    np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-12)
    assert b.min() > -1e-9
    # the hit is the barycentric mix of the world corners...
    world = transform.transform_points(M, mesh.positions)[mesh.triangles]
    mixed = np.einsum("nk,nkc->nc", b, world[r.triangle[cov]])
    np.testing.assert_allclose(r.position[cov], mixed, atol=1e-12)
    # ...projects back (through the lead's p' = D P C⁻¹ M p) to its own pixel centre...
    win, depth = transform.project(cam, np.eye(4), r.position[cov])
    rows, cols = np.nonzero(cov)
    np.testing.assert_allclose(win[:, 0], cols + 0.5, atol=1e-9)
    np.testing.assert_allclose(win[:, 1], (64 - 1 - rows) + 0.5, atol=1e-9)
    np.testing.assert_allclose(r.depth[cov], depth, rtol=1e-12)
    # ...and lies on the triangle's plane
    t = r.triangle[cov]
    n = np.cross(world[t, 1] - world[t, 0], world[t, 2] - world[t, 0])
    off = np.sum(n * (r.position[cov] - world[t, 0]), axis=1) / np.linalg.norm(n, axis=1)
    assert np.abs(off).max() < 1e-12


def test_interpolation_is_perspective_correct(run):
    """An attribute linear in world space, interpolated with the raster's barycentrics, equals
    its value at the ray's hit (screen-space barycentrics would bend it)."""
    corners = np.array([[-2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 12.0, 0.0], [-2.0, 12.0, 0.0]])
    cam = Camera(matrix_world=look_at((0.0, -2.0, 1.0), (0.0, 4.0, 0.0)), resolution_x=80,
                 resolution_y=60, lens=30.0)
    r = run(cam, [quad_object(corners)])
    cov = r.coverage
    assert cov.sum() > 1000
    attr = corners[:, 1] ** 1 * 0.5 + 3.0                  # f(p) = 0.5 y + 3 at each corner
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    interp = np.sum(r.barycentric[cov] * attr[tris][r.triangle[cov]], axis=1)
    # the hit by intersecting the pixel ray with z = 0 directly
    origin, d = pixel_rays_by_inverse(cam)
    t = -origin[..., 2] / d[..., 2]
    hit = origin + t[..., None] * d
    np.testing.assert_allclose(interp, 0.5 * hit[cov][:, 1] + 3.0, atol=1e-9)
    np.testing.assert_allclose(r.position[cov], hit[cov], atol=1e-9)
    # screen-space (affine) interpolation would be visibly wrong here
    win, _ = transform.project(cam, np.eye(4), corners)
    assert np.ptp(win[:, 1]) > 10


# --- clipping ------------------------------------------------------------------------------------


def test_floor_crossing_the_near_plane(run):
    """A floor that passes under and behind the camera: covered exactly where the pixel ray hits
    it at a depth inside [clip_start, clip_end]; depth is planar (camera-space −z)."""
    s = 100.0
    floor = quad_object([[-s, -s, 0], [s, -s, 0], [s, s, 0], [-s, s, 0]])
    cam = Camera(matrix_world=look_at((0.0, 0.0, 0.3), (0.0, 3.0, -0.2)), resolution_x=64,
                 resolution_y=48, lens=18.0, clip_start=0.5, clip_end=30.0)
    r = run(cam, [floor])
    origin, d = pixel_rays_by_inverse(cam)
    cam_pos = cam.position
    eye = np.broadcast_to(cam_pos, origin.shape)
    t = -eye[..., 2] / d[..., 2]
    hit = eye + t[..., None] * d
    depth = -transform.transform_points(transform.camera_inverse(cam.matrix_world), hit)[..., 2]
    expect = (t > 0) & (depth >= 0.5) & (depth <= 30.0)
    undecided = r.edge | (np.abs(depth - 0.5) < 1e-6) | (np.abs(depth - 30.0) < 1e-6)
    assert expect.any() and (~expect).any()
    assert np.array_equal(r.coverage[~undecided], expect[~undecided])
    np.testing.assert_allclose(r.depth[expect & r.coverage], depth[expect & r.coverage],
                               rtol=1e-9)


def test_triangle_with_a_vertex_behind_the_camera(run):
    cam = Camera(matrix_world=look_at((0, 0, 1.0), (0, 10, 1.0)), resolution_x=40,
                 resolution_y=30, clip_start=0.1)
    # one corner far ahead, two behind the camera at y = -5: only its front part is visible
    tri = MeshObject(name="t", matrix_world=np.eye(4),
                     positions=[[0.0, 20.0, 0.0], [-3.0, -5.0, 0.0], [3.0, -5.0, 0.0]],
                     triangles=[[0, 1, 2]], corner_normals=np.tile([0.0, 0, 1], (1, 3, 1)))
    r = run(cam, [tri])
    origin, d = pixel_rays_by_inverse(cam)
    t = -1.0 / d[..., 2]
    hit = cam.position + t[..., None] * d
    # inside test in the plane z = 0 by 2D edge functions of the triangle, by hand
    p = np.array([[0.0, 20.0], [-3.0, -5.0], [3.0, -5.0]])

    def edge(a, b, q):
        return (b[0] - a[0]) * (q[..., 1] - a[1]) - (b[1] - a[1]) * (q[..., 0] - a[0])

    q = hit[..., :2]
    inside = (edge(p[0], p[1], q) >= 0) & (edge(p[1], p[2], q) >= 0) & (edge(p[2], p[0], q) >= 0)
    expect = inside & (t > 0)
    assert expect.sum() > 50
    ok = ~r.edge
    assert np.array_equal(r.coverage[ok], expect[ok])


def test_far_plane_clips_planar_depth(run):
    cam = down_camera(10.0, resolution_x=16, resolution_y=16, clip_end=9.0)
    s = 50.0
    r = run(cam, [quad_object([[-s, -s, 0], [s, -s, 0], [s, s, 0], [-s, s, 0]])])
    assert not r.coverage.any()


def test_nearest_hit_wins(run):
    cam = down_camera(10.0, resolution_x=20, resolution_y=20)
    s = 5.0
    low = quad_object([[-s, -s, 0], [s, -s, 0], [s, s, 0], [-s, s, 0]], "low")
    high = MeshObject(name="high", matrix_world=np.eye(4),
                      positions=[[-s, -s, 1.0], [s, -s, 1.0], [s, s, 1.0], [-s, s, 1.0]],
                      triangles=[[0, 1, 2], [0, 2, 3]], corner_normals=np.tile(
                          [0.0, 0, 1], (2, 3, 1)))
    for order in ([low, high], [high, low]):
        r = run(cam, order)
        want = [o.name for o in order].index("high")
        assert r.coverage.all()
        assert (r.object == want).all()
        np.testing.assert_allclose(r.depth, 9.0)


# --- the camera: sensor fit, shift, pixel aspect --------------------------------------------


def test_vertical_fit_shift_and_pixel_aspect_against_hand_projection(run):
    """By hand: with a VERTICAL fit the sensor height spans the image height, so at depth 1 a
    pixel is sensor_height / (lens · H) tall and (pixel_aspect_x / pixel_aspect_y) times that
    wide; the shift moves the view by shift × (the fitted dimension's extent)."""
    W, H = 60, 40
    cam = down_camera(10.0, resolution_x=W, resolution_y=H, lens=30.0, sensor_height=20.0,
                      sensor_width=36.0, sensor_fit="VERTICAL", shift_x=0.1, shift_y=-0.15,
                      pixel_aspect_x=2.0, pixel_aspect_y=1.0)
    s = 100.0
    r = run(cam, [quad_object([[-s, -s, 0], [s, -s, 0], [s, s, 0], [-s, s, 0]])])
    assert r.coverage.all()
    pix_h = 20.0 / (30.0 * H)
    pix_w = pix_h * 2.0 / 1.0
    extent_y = 20.0 / 30.0
    rows, cols = np.nonzero(r.coverage)
    x_win, y_win = cols + 0.5, (H - 1 - rows) + 0.5
    tan_x = (x_win - W / 2) * pix_w + 0.1 * extent_y
    tan_y = (y_win - H / 2) * pix_h - 0.15 * extent_y
    # the camera looks down −Z from z = 10, camera X = world X, camera Y = world Y
    np.testing.assert_allclose(r.position[rows, cols, 0], 10.0 * tan_x, atol=1e-9)
    np.testing.assert_allclose(r.position[rows, cols, 1], 10.0 * tan_y, atol=1e-9)


def test_orthographic_scale_and_shift_by_hand(run):
    """ORTHO, horizontal fit: ortho_scale BU span the image width; shift in units of it."""
    W, H = 50, 30
    cam = down_camera(10.0, type="ORTHO", ortho_scale=5.0, shift_x=0.2, shift_y=0.1,
                      resolution_x=W, resolution_y=H)
    s = 100.0
    r = run(cam, [quad_object([[-s, -s, 0], [s, -s, 0], [s, s, 0], [-s, s, 0]])])
    rows, cols = np.nonzero(r.coverage)
    assert len(rows) == W * H
    px = 5.0 / W
    np.testing.assert_allclose(r.position[rows, cols, 0], (cols + 0.5 - W / 2) * px + 1.0,
                               atol=1e-12)
    np.testing.assert_allclose(r.position[rows, cols, 1],
                               ((H - 1 - rows) + 0.5 - H / 2) * px + 0.5, atol=1e-12)
    np.testing.assert_allclose(r.depth, 10.0)


def test_sample_offset_moves_the_sample():
    cam = down_camera(10.0, type="ORTHO", ortho_scale=10.0, resolution_x=10, resolution_y=10)
    # a quad with its right edge at window x = 5.3: centres of column 5 (5.5) miss it,
    # samples at offset 0.25 (5.25) hit it
    q = quad_object([[-3.0, -3.0, 0], [0.3, -3.0, 0], [0.3, 3.0, 0], [-3.0, 3.0, 0]])
    soup = raster.soup([q])
    centre = raster.rasterize(cam, soup)
    left = raster.rasterize(cam, soup, offset=(0.25, 0.5))
    assert not centre.coverage[:, 5].any() and left.coverage[4:6, 5].all()


def test_empty_scene_and_invisible_triangles(run):
    cam = down_camera(resolution_x=8, resolution_y=6)
    r = run(cam, [])
    assert r.triangle.shape == (6, 8) and (r.triangle == -1).all() and not r.edge.any()
    # a triangle edge-on to the camera and a degenerate one cover nothing
    ob = MeshObject(name="thin", matrix_world=np.eye(4),
                    positions=[[0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 0]],
                    triangles=[[0, 1, 2], [0, 1, 3]],
                    corner_normals=np.tile([0.0, 1, 0], (2, 3, 1)))
    r = run(cam, [ob])
    assert not r.coverage.any()


def test_chunking_does_not_change_the_result(monkeypatch, run):
    mesh = meshgen.icosphere(3)
    cam = Camera(matrix_world=look_at((0, -3, 1), (0, 0, 0)), resolution_x=120,
                 resolution_y=90)
    big = quad_object([[-9, -9, -1.5], [9, -9, -1.5], [9, 9, -1.5], [-9, 9, -1.5]], "floor")
    objects = [mesh_object(mesh), big]
    ref = run(cam, objects)
    monkeypatch.setattr(tiles, "CHUNK", 257)   # the numpy sweep's batch
    small = run(cam, objects)
    assert np.array_equal(ref.triangle, small.triangle)
    assert np.array_equal(ref.edge, small.edge)
    np.testing.assert_array_equal(ref.barycentric, small.barycentric)


def test_edge_tolerance_is_the_shared_constant():
    assert 0 < EDGE_PIXELS < 0.5
