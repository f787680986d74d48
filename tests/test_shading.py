"""Shading modes against hand computations of the lecture's formula (not lighting.shade)."""

from __future__ import annotations

import numpy as np
import pytest

from blender_phong import meshgen, raster, shading
from blender_phong.scene import Camera, Light, Material, MeshObject, Scene


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def hand_phong(p, n, eye_pos, light_pos, c, k_a, k_d, k_s, exp):
    """Σ over one point light of c (k_a + k_d max(n·L, 0) + k_s max(R·e, 0)^p), written out."""
    n = unit(n)
    L = unit(light_pos - p)
    e = unit(eye_pos - p)
    ndl = np.dot(n, L)
    R = 2 * ndl * n - L
    spec = max(np.dot(R, e), 0.0) ** exp if ndl > 0 else 0.0
    return c * k_a, c * k_d * max(ndl, 0.0), c * k_s * spec


def translation(x, y, z):
    M = np.eye(4)
    M[:3, 3] = (x, y, z)
    return M


def down_camera(height=5.0, **kw):
    return Camera(matrix_world=translation(0, 0, height), **kw)


MAT = dict(ambient=[0.1, 0.05, 0.02], diffuse=[0.6, 0.4, 0.2], specular=[0.3, 0.3, 0.3],
           exponent=8.0)


def one_triangle(corner_normals=None, M=None):
    pos = np.array([[-1.5, -1.0, 0.0], [1.8, -1.2, 0.3], [0.2, 1.6, -0.2]])
    if corner_normals is None:
        corner_normals = [unit([0.3, 0.1, 1.0]), unit([-0.2, 0.4, 1.0]), unit([0.1, -0.5, 1.0])]
    return MeshObject(name="tri", matrix_world=np.eye(4) if M is None else M, positions=pos,
                      triangles=[[0, 1, 2]], corner_normals=np.array([corner_normals]))


@pytest.fixture(scope="session")
def run(backend):
    """Rasterise and shade ``scene`` on the backend under test (each test that takes this
    runs on numpy and on numba: conftest's ``backend``)."""
    def shade(scene):
        geom = shading.prepare(scene)
        r = raster.rasterize(scene.camera, geom.soup, backend=backend)
        terms, counts = shading.shade_pixels(scene, geom, r, backend=backend)
        return geom, r, terms, counts

    return shade


LIGHT_POS = np.array([1.0, -2.0, 3.0])


def scene_with(ob, mode, flat_at="centroid", camera=None, light=None):
    cam = camera or down_camera(resolution_x=40, resolution_y=30)
    light = light or Light(name="p", type="POINT", matrix_world=translation(*LIGHT_POS),
                           color=[1.0, 0.9, 0.8], intensity=1.5)
    return Scene(camera=cam, lights=[light],
                 materials=[Material(shading=mode, flat_at=flat_at, **MAT)], objects=[ob])


def test_flat_every_pixel_equals_the_formula_at_the_centroid(run):
    ob = one_triangle()
    sc = scene_with(ob, "flat")
    _, r, terms, counts = run(sc)
    p = ob.positions
    centroid = p.mean(axis=0)
    n_f = np.cross(p[1] - p[0], p[2] - p[0])
    c = np.array([1.0, 0.9, 0.8]) * 1.5
    want = hand_phong(centroid, n_f, sc.camera.position, LIGHT_POS, c,
                      *(np.array(MAT[k]) for k in ("ambient", "diffuse", "specular")),
                      MAT["exponent"])
    cov = r.coverage
    assert cov.sum() > 100 and counts["triangles"] == 1
    for got, w in zip((terms.ambient, terms.diffuse, terms.specular), want):
        np.testing.assert_allclose(got[cov], np.broadcast_to(w, got[cov].shape), rtol=1e-12,
                                   atol=1e-15)
    assert (terms.diffuse[~cov] == 0).all()


def test_flat_provoking_uses_the_last_corner_and_its_normal(run):
    ob = one_triangle()
    sc = scene_with(ob, "flat", flat_at="provoking")
    _, r, terms, _ = run(sc)
    c = np.array([1.0, 0.9, 0.8]) * 1.5
    want = hand_phong(ob.positions[2], ob.corner_normals[0, 2], sc.camera.position, LIGHT_POS, c,
                      *(np.array(MAT[k]) for k in ("ambient", "diffuse", "specular")),
                      MAT["exponent"])
    cov = r.coverage
    np.testing.assert_allclose(terms.diffuse[cov], np.broadcast_to(want[1], (cov.sum(), 3)),
                               rtol=1e-12)
    np.testing.assert_allclose(terms.specular[cov], np.broadcast_to(want[2], (cov.sum(), 3)),
                               rtol=1e-12, atol=1e-15)


def test_gouraud_is_the_barycentric_mix_of_the_corner_colours(run):
    ob = one_triangle()
    sc = scene_with(ob, "gouraud")
    _, r, terms, counts = run(sc)
    c = np.array([1.0, 0.9, 0.8]) * 1.5
    corner = [hand_phong(ob.positions[k], ob.corner_normals[0, k], sc.camera.position, LIGHT_POS,
                         c, *(np.array(MAT[q]) for q in ("ambient", "diffuse", "specular")),
                         MAT["exponent"]) for k in range(3)]
    cov = r.coverage
    b = r.barycentric[cov]
    assert counts["corners"] == 3
    for term, got in enumerate((terms.ambient, terms.diffuse, terms.specular)):
        want = sum(b[:, k, None] * corner[k][term] for k in range(3))
        np.testing.assert_allclose(got[cov], want, rtol=1e-12, atol=1e-15)


def test_phong_under_a_point_light_over_a_plane_is_ka_plus_kd_plus_ks(run):
    """Camera and light straight above the plane's centre: at the centre pixel n = L = e, so
    R = e and the formula gives exactly k_a + k_d + k_s."""
    plane = meshgen.plane(4.0, 3)
    ob = MeshObject(name="plane", matrix_world=np.eye(4), positions=plane.positions,
                    triangles=plane.triangles, corner_normals=plane.corner_normals)
    cam = down_camera(3.0, resolution_x=33, resolution_y=33)
    light = Light(name="p", type="POINT", matrix_world=translation(0, 0, 3.0))
    sc = scene_with(ob, "phong", camera=cam, light=light)
    _, r, terms, counts = run(sc)
    centre = terms.total[16, 16]
    np.testing.assert_allclose(r.position[16, 16], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(centre, np.add.reduce([np.array(MAT[k]) for k in
                                                      ("ambient", "diffuse", "specular")]),
                               rtol=1e-12)
    assert counts["pixels"] == r.coverage.sum() == 33 * 33


def test_phong_matches_hand_formula_at_every_pixel(run):
    ob = one_triangle()
    sc = scene_with(ob, "phong")
    _, r, terms, _ = run(sc)
    c = np.array([1.0, 0.9, 0.8]) * 1.5
    rows, cols = np.nonzero(r.coverage)
    for i in range(0, len(rows), 7):
        y, x = rows[i], cols[i]
        b = r.barycentric[y, x]
        n = sum(b[k] * ob.corner_normals[0, k] for k in range(3))
        want = hand_phong(r.position[y, x], n, sc.camera.position, LIGHT_POS, c,
                          *(np.array(MAT[q]) for q in ("ambient", "diffuse", "specular")),
                          MAT["exponent"])
        np.testing.assert_allclose(terms.diffuse[y, x], want[1], rtol=1e-12)
        np.testing.assert_allclose(terms.specular[y, x], want[2], rtol=1e-11, atol=1e-15)


def test_normal_matrix_under_non_uniform_scale(run):
    """A plane tilted by shearing-free non-uniform scale: normals follow (M⁻¹)ᵀ, not M."""
    ob = one_triangle(M=np.diag([3.0, 0.5, 1.0, 1.0]))
    sc = scene_with(ob, "phong")
    geom, r, terms, _ = run(sc)
    Minv_T = np.linalg.inv(np.diag([3.0, 0.5, 1.0])).T
    want = unit(ob.corner_normals[0] @ Minv_T.T)
    np.testing.assert_allclose(geom.corner_normal[0], want, rtol=1e-12)
    p = ob.positions @ np.diag([3.0, 0.5, 1.0]).T
    np.testing.assert_allclose(geom.face_normal[0], unit(np.cross(p[1] - p[0], p[2] - p[0])),
                               rtol=1e-12)


def test_back_faces_flip_the_phong_normal_towards_the_viewer(run):
    """The inside of an open hemisphere (normals point outwards, away from a viewer inside the
    bowl): with the flip every visible pixel is lit by a light at the camera."""
    sphere = meshgen.uv_sphere(24, 12)
    centres = sphere.positions[sphere.triangles].mean(axis=1)
    keep = centres[:, 2] < 0                               # the bottom half: a bowl
    ob = MeshObject(name="bowl", matrix_world=np.eye(4), positions=sphere.positions,
                    triangles=sphere.triangles[keep], corner_normals=sphere.corner_normals[keep])
    cam = down_camera(0.5, resolution_x=48, resolution_y=48, lens=20.0)
    light = Light(name="p", type="POINT", matrix_world=translation(0, 0, 0.5))
    sc = scene_with(ob, "phong", camera=cam, light=light)
    geom, r, terms, _ = run(sc)
    cov = r.coverage
    assert cov.sum() > 1000
    # every hit is a back face: n_f points away from the camera
    e = unit(cam.position - r.position[cov])
    assert (np.sum(geom.face_normal[r.triangle[cov]] * e, axis=1) < 0).all()
    assert (terms.diffuse[cov] > 0).all()
    # the flipped normal by hand at one pixel
    y, x = 24, 24
    b = r.barycentric[y, x]
    n = -sum(b[k] * geom.corner_normal[r.triangle[y, x], k] for k in range(3))
    want = hand_phong(r.position[y, x], n, cam.position, cam.position, np.ones(3),
                      *(np.array(MAT[q]) for q in ("ambient", "diffuse", "specular")),
                      MAT["exponent"])
    np.testing.assert_allclose(terms.diffuse[y, x], want[1], rtol=1e-12)


@pytest.mark.parametrize("mode", ["flat", "gouraud"])
def test_flat_and_gouraud_do_not_flip(mode, run):
    ob = one_triangle()
    # seen from below: the back of the triangle; a light below too
    C = np.diag([1.0, -1.0, -1.0, 1.0])
    C[2, 3] = -5.0
    cam = Camera(matrix_world=C, resolution_x=40, resolution_y=30)
    light = Light(name="p", type="POINT", matrix_world=translation(0, 0, -3.0))
    sc = scene_with(ob, mode, camera=cam, light=light)
    _, r, terms, _ = run(sc)
    assert r.coverage.sum() > 100
    assert (terms.diffuse[r.coverage] == 0).all()          # the lit side faces away
    assert (terms.ambient[r.coverage] > 0).all()


def test_zero_corner_normals_fall_back_to_the_face_normal(run):
    ob = one_triangle(corner_normals=np.zeros((3, 3)))
    sc = scene_with(ob, "phong")
    geom, r, terms, _ = run(sc)
    p = ob.positions
    n_f = np.cross(p[1] - p[0], p[2] - p[0])
    c = np.array([1.0, 0.9, 0.8]) * 1.5
    y, x = np.argwhere(r.coverage)[len(np.argwhere(r.coverage)) // 2]
    want = hand_phong(r.position[y, x], n_f, sc.camera.position, LIGHT_POS, c,
                      *(np.array(MAT[q]) for q in ("ambient", "diffuse", "specular")),
                      MAT["exponent"])
    np.testing.assert_allclose(terms.diffuse[y, x], want[1], rtol=1e-12)


def test_orthographic_eye_is_the_camera_axis(run):
    """ORTHO: e = camera +Z everywhere, so with a sun along +Z over a flat plane the specular
    term is k_s at every pixel (R = e)."""
    plane = meshgen.plane(4.0, 2)
    ob = MeshObject(name="plane", matrix_world=np.eye(4), positions=plane.positions,
                    triangles=plane.triangles, corner_normals=plane.corner_normals)
    cam = down_camera(3.0, type="ORTHO", ortho_scale=3.0, resolution_x=20, resolution_y=20)
    sun = Light(name="s", type="SUN", matrix_world=np.eye(4))
    for mode in ("flat", "gouraud", "phong"):
        sc = scene_with(ob, mode, camera=cam, light=sun)
        _, r, terms, _ = run(sc)
        assert r.coverage.all()
        np.testing.assert_allclose(terms.specular[r.coverage],
                                   np.broadcast_to(MAT["specular"], (400, 3)), rtol=1e-12)


def test_material_per_triangle(run):
    plane = meshgen.plane(4.0, 1)
    ob = MeshObject(name="two", matrix_world=np.eye(4), positions=plane.positions,
                    triangles=plane.triangles, corner_normals=plane.corner_normals,
                    material_index=[0, 1], materials=[1, 0])
    mats = [Material(name="a", ambient=[1, 0, 0], diffuse=[0] * 3, specular=[0] * 3),
            Material(name="b", ambient=[0, 1, 0], diffuse=[0] * 3, specular=[0] * 3,
                     shading="flat")]
    sc = Scene(camera=down_camera(3.0, type="ORTHO", ortho_scale=3.0, resolution_x=16,
                                  resolution_y=16),
               lights=[Light(name="s", type="SUN", matrix_world=np.eye(4))], materials=mats,
               objects=[ob])
    _, r, terms, _ = run(sc)
    t0 = r.triangle == 0                                   # slot 0 → scene material 1 (green)
    t1 = r.triangle == 1
    assert t0.any() and t1.any()
    np.testing.assert_array_equal(terms.ambient[t0], np.broadcast_to([0, 1, 0], (t0.sum(), 3)))
    np.testing.assert_array_equal(terms.ambient[t1], np.broadcast_to([1, 0, 0], (t1.sum(), 3)))


@pytest.mark.parametrize("scale", [1e8, 1e40])
def test_smooth_normals_survive_a_large_uniform_scale_of_matrix_world(scale):
    # (M⁻¹)ᵀ of a uniform scale s shrinks every world normal by 1/s; a degenerate normal is one
    # stored without a direction (object space), so at any s the per-pixel picture is the one at
    # s = 1 (everything, camera and light included, scaled by s: perspective and the formula are
    # scale-free). Found by the bad-input property tests: at s ≥ 1e7 every corner normal fell
    # back to the face normal (0.32 off at 1e50).
    from blender_phong.evaluate import evaluate

    def scene_at(k):
        C = translation(0.1 * k, 0.05 * k, 5 * k)
        L = translation(k, 2 * k, 4 * k)
        m = meshgen.uv_sphere(12, 6)
        return Scene(camera=Camera(matrix_world=C, clip_start=0.1 * k, clip_end=8 * k,
                                   resolution_x=40, resolution_y=30),
                     lights=[Light(matrix_world=L)],
                     materials=[Material(shading="phong", **MAT)],
                     objects=[MeshObject("S", np.diag([k, k, k, 1.0]), m.positions,
                                         m.triangles, m.corner_normals)])

    far, near = evaluate(scene_at(scale)), evaluate(scene_at(1.0))
    assert np.array_equal(far.coverage, near.coverage)
    assert near.coverage.sum() > 300
    assert np.allclose(far.image, near.image, atol=1e-9)
