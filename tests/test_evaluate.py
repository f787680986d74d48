"""Whole-image evaluation: composition of the terms, supersampling, memory refusal, demos; each
test that evaluates runs on the numpy and on the numba backend (conftest's ``backend``)."""

from __future__ import annotations

import numpy as np
import pytest

from blender_phong import demo, evaluate, meshgen
from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene


def down_ortho(n=10, scale=10.0):
    C = np.eye(4)
    C[2, 3] = 5.0
    return Camera(matrix_world=C, type="ORTHO", ortho_scale=scale, resolution_x=n,
                  resolution_y=n)


def ambient_quad(x0, x1, y0=-3.0, y1=3.0, aa=1, colour=(0.2, 0.4, 0.6), bg=(0.0, 0.1, 0.0)):
    ob = MeshObject(name="q", matrix_world=np.eye(4),
                    positions=[[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]],
                    triangles=[[0, 1, 2], [0, 2, 3]],
                    corner_normals=np.tile([0.0, 0, 1], (2, 3, 1)))
    mat = Material(ambient=colour, diffuse=[0] * 3, specular=[0] * 3)
    return Scene(camera=down_ortho(), lights=[Light(name="s", type="SUN",
                                                    matrix_world=np.eye(4))],
                 materials=[mat], objects=[ob],
                 render=RenderInfo(aa_samples=aa, background=bg))


@pytest.mark.parametrize("name", demo.NAMES)
def test_demo_scenes_evaluate(name, backend):
    sc = demo.build(name, resolution=(96, 54))
    ev = evaluate.evaluate(sc, backend=backend)
    assert ev.image.shape == (54, 96, 3) and ev.image.dtype == np.float64
    assert np.isfinite(ev.image).all() and ev.coverage.any() and (~ev.coverage).any()
    cov = ev.coverage
    np.testing.assert_allclose(ev.image[cov], (ev.ambient + ev.diffuse + ev.specular)[cov],
                               rtol=1e-15)
    np.testing.assert_array_equal(ev.image[~cov], np.broadcast_to(sc.render.background,
                                                                  ev.image[~cov].shape))
    assert (ev.triangle[cov] >= 0).all() and (ev.triangle[~cov] == -1).all()
    assert (ev.object[~cov] == -1).all()
    assert set(ev.timings) >= {"raster", "shading", "total"}
    assert sum(ev.evaluations.values()) > 0


def test_sphere_demo_has_the_promised_parts():
    sc = demo.build("ellipsoid", resolution=(64, 36))
    assert {light.type for light in sc.lights} == {"POINT", "SUN"}
    assert sc.camera.type == "PERSP" and sc.camera.size == (64, 36)
    scales = [np.linalg.svd(ob.matrix_world[:3, :3], compute_uv=False) for ob in sc.objects]
    assert any(np.ptp(s) > 0.1 for s in scales)            # a non-uniformly scaled mesh
    with pytest.raises(ValueError, match="unknown scene"):
        demo.build("nope")


def test_evaluations_count_each_mode(backend):
    sc = demo.build("modes", resolution=(120, 60))
    ev = evaluate.evaluate(sc, backend=backend)
    # one evaluation per visible flat triangle, three per visible gouraud triangle, one per
    # phong pixel
    flat_obj, gouraud_obj, phong_obj = 0, 1, 2
    assert ev.evaluations["triangles"] == len(np.unique(ev.triangle[ev.object == flat_obj]))
    assert ev.evaluations["corners"] == 3 * len(np.unique(ev.triangle[ev.object == gouraud_obj]))
    assert ev.evaluations["pixels"] == (ev.object == phong_obj).sum()


def test_supersampling_averages_a_regular_grid(backend):
    """A quad edge through the pixel centres of column 5 (window x = 5.5): with 2×2 samples at
    x = 5.25 and 5.75 exactly half of each pixel's samples hit, so the pixel is the mean of the
    colour and the background; fully covered and empty pixels keep their values."""
    colour, bg = np.array([0.2, 0.4, 0.6]), np.array([0.0, 0.1, 0.0])
    ev1 = evaluate.evaluate(ambient_quad(-3.0, 0.5, aa=1, colour=colour, bg=bg), backend=backend)
    ev4 = evaluate.evaluate(ambient_quad(-3.0, 0.5, aa=4, colour=colour, bg=bg), backend=backend)
    rows = slice(3, 7)                                     # away from the horizontal edges
    np.testing.assert_allclose(ev4.image[rows, 5], np.broadcast_to(0.5 * (colour + bg), (4, 3)),
                               rtol=1e-15)
    np.testing.assert_allclose(ev4.image[rows, 3], np.broadcast_to(colour, (4, 3)))
    np.testing.assert_allclose(ev4.image[rows, 8], np.broadcast_to(bg, (4, 3)))
    assert ev4.edge[rows, 5].all() and not ev4.edge[rows, 3].any()
    np.testing.assert_allclose(ev1.image[rows, 3], ev4.image[rows, 3])
    np.testing.assert_allclose(ev4.ambient[rows, 5], np.broadcast_to(0.5 * colour, (4, 3)))


def test_sample_offsets_pattern():
    assert evaluate.sample_offsets(1) == [(0.5, 0.5)]
    offs = evaluate.sample_offsets(9)
    assert offs[0] == (0.5, 0.5) and len(set(offs)) == 9
    assert sorted(offs) == sorted(((k + 0.5) / 3, (q + 0.5) / 3)
                                  for k in range(3) for q in range(3))


def test_refuses_a_resolution_that_cannot_fit_before_allocating(backend):
    sc = ambient_quad(-3.0, 0.5)
    sc.camera.resolution_x = sc.camera.resolution_y = 200_000
    with pytest.raises(MemoryError) as info:
        evaluate.evaluate(sc, backend=backend)
    msg = str(info.value)
    assert isinstance(info.value, evaluate.ResolutionTooLarge)
    assert "200000x200000" in msg and "GiB" in msg


def test_progress_is_reported_up_to_the_total(backend):
    calls = []
    sc = ambient_quad(-3.0, 0.5, aa=4)
    evaluate.evaluate(sc, progress=lambda done, total: calls.append((done, total)), backend=backend)
    assert calls and calls[-1][0] == calls[-1][1]
    assert all(b[0] >= a[0] for a, b in zip(calls, calls[1:]))


def test_scene_without_objects_is_background(backend):
    sc = ambient_quad(-3.0, 0.5)
    sc = Scene(camera=sc.camera, lights=[], materials=[], objects=[],
               render=RenderInfo(background=[0.3, 0.2, 0.1]))
    ev = evaluate.evaluate(sc, backend=backend)
    assert not ev.coverage.any() and not ev.edge.any()
    np.testing.assert_array_equal(ev.image, np.broadcast_to([0.3, 0.2, 0.1], (10, 10, 3)))


def test_image_rows_are_top_first(backend):
    """A quad in the upper half of the view appears in the first rows of the image."""
    ev = evaluate.evaluate(ambient_quad(-5.0, 5.0, y0=0.0, y1=5.0), backend=backend)
    assert ev.coverage[:5].all() and not ev.coverage[5:].any()


def test_lights_off_is_black(backend):
    mesh = meshgen.icosphere(1)
    ob = MeshObject(name="s", matrix_world=np.eye(4), positions=mesh.positions,
                    triangles=mesh.triangles, corner_normals=mesh.corner_normals)
    sc = Scene(camera=down_ortho(16, 3.0), lights=[], materials=[Material()], objects=[ob])
    ev = evaluate.evaluate(sc, backend=backend)
    assert ev.coverage.any() and (ev.image == 0).all()


def _floor_scene(light_height, k_s=0.5, shading="phong"):
    m = meshgen.plane(size=4.0, subdivisions=3)
    C = np.eye(4)
    C[:3, 3] = [0.013, 0.007, 6.0]
    L = np.eye(4)
    L[:3, 3] = [0.7, 0.2, light_height]
    return Scene(camera=Camera(matrix_world=C, resolution_x=120, resolution_y=90),
                 lights=[Light(matrix_world=L)],
                 materials=[Material(specular=[k_s] * 3, exponent=1.0, shading=shading)],
                 objects=[MeshObject("Floor", np.eye(4), m.positions, m.triangles,
                                     m.corner_normals)])


def test_a_point_light_in_the_surface_plane_makes_every_pixel_a_terminator_tie(backend):
    # n·L = 0 exactly on the whole floor: the lit test is a float32 coin toss for a renderer,
    # so every per-pixel floor pixel accepts both answers, and only those two
    from blender_phong import compare

    sc = _floor_scene(0.0)
    ev = evaluate.evaluate(sc, backend=backend)
    assert ev.ambiguous[ev.coverage].all()
    np.testing.assert_array_equal(ev.specular, 0.0)      # the evaluator's own answer: unlit
    # the other answer, by hand: a renderer that calls n·L = 0 lit adds k_s c max(R·e, 0)^1
    # with R = 2(n·L)n − L = −L (and no diffuse, k_d c · 0); the hit P by hand projection
    # (50 mm lens, 36 mm sensor over 120 px, camera 6 above the floor looking down)
    rows, cols = np.nonzero(ev.coverage)
    tan_x = (cols + 0.5 - 60) * (36 / 50) / 120
    tan_y = ((89 - rows) + 0.5 - 45) * (36 / 50) / 120
    cam = np.array([0.013, 0.007, 6.0])
    P = np.stack([cam[0] + 6 * tan_x, cam[1] + 6 * tan_y, np.zeros_like(tan_x)], axis=1)
    light = np.array([0.7, 0.2, 0.0])
    L = (light - P) / np.linalg.norm(light - P, axis=1, keepdims=True)
    e = (cam - P) / np.linalg.norm(cam - P, axis=1, keepdims=True)
    m = sc.materials[0]
    spec = m.specular * np.maximum(-(L * e).sum(axis=1), 0.0)[:, None]
    lit = ev.image.copy()
    lit[rows, cols] = m.ambient + spec                   # a renderer that called it lit
    got = compare.compare(lit, ev, 1e-4)
    assert got.passed(), got.summary()
    assert got.tie_pixels == int(ev.coverage.sum())
    assert got.second_candidate_pixels == int((spec.max(axis=1) > 1e-4).sum()) > 100
    lit[rows, cols] += 0.3                                # neither answer: fails
    assert compare.compare(lit, ev, 1e-4).rule() == "beyond_tolerance"
    # a light above the floor is no tie; nor is flat or Gouraud, lit at exact vertices
    for scene in (_floor_scene(1.0), _floor_scene(0.0, shading="gouraud"),
                  _floor_scene(0.0, k_s=0.0)):                  # no jump without k_s
        assert not evaluate.evaluate(scene, backend=backend).ambiguous.any()


def test_strips_and_threads_do_not_change_the_evaluation(monkeypatch, backend):
    """The image is evaluated in strips of rows on worker threads, after a per-triangle set-up
    in chunks on those threads: any strip height and any number of threads give the same
    evaluation, bit for bit (candidates included)."""
    from blender_phong import raster

    sc = demo.build("ellipsoid", resolution=(96, 72))
    monkeypatch.setenv("PHONG_STUDY_THREADS", "1")
    whole = evaluate.evaluate(sc, backend=backend)
    monkeypatch.setattr(raster, "STRIP_PIXELS", 96 * 5)          # 15 strips of 5 rows
    monkeypatch.setattr(raster, "_PARALLEL_SETUP", 50)          # the set-up in chunks too
    assert sum(len(ob.triangles) for ob in sc.objects) > 150
    for workers in ("1", "2", "3"):
        monkeypatch.setenv("PHONG_STUDY_THREADS", workers)
        ev = evaluate.evaluate(sc, backend=backend)
        for name in ("image", "ambient", "diffuse", "specular", "triangle", "object", "edge",
                     "coverage", "ambiguous"):
            np.testing.assert_array_equal(getattr(ev, name), getattr(whole, name), name)
        order = lambda c: np.lexsort((c.triangle, c.pixel))  # noqa: E731
        a, b = ev.candidates, whole.candidates
        np.testing.assert_array_equal(a.pixel[order(a)], b.pixel[order(b)])
        np.testing.assert_array_equal(a.image[order(a)], b.image[order(b)])
        assert ev.timings["total"] > 0


def test_threads_come_from_the_environment(monkeypatch):
    monkeypatch.setenv("PHONG_STUDY_THREADS", "3")
    assert evaluate.threads() == 3
    monkeypatch.setenv("PHONG_STUDY_THREADS", "nonsense")
    assert evaluate.threads() >= 1
