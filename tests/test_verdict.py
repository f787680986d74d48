"""The verdict rule (docs/verdict.md) on scenes whose answer is known by hand.

Every pixel is judged: where a pixel centre lies in a triangle's edge band the render may show
any triangle whose band holds it, or what lies behind an open edge; elsewhere only the nearest
hit. The scenes put edges exactly through pixel centres (orthographic camera, 1 BU per pixel),
so which pixels have which candidates is known without the rasteriser, and the colours are
ambient-only (k_a · c), known without the formula.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest

from blender_phong import compare, edge_functions, imageio, meshgen, raster, transform
from blender_phong.demo import look_at
from blender_phong.evaluate import evaluate
from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene
from phong_cli import cli

N = 10  # the image is N × N pixels, 1 BU each: window x = X + 5 for world X (ortho, no shift)


def ortho_camera(n=N):
    C = np.eye(4)
    C[2, 3] = 5.0
    return Camera(matrix_world=C, type="ORTHO", ortho_scale=float(n), resolution_x=n,
                  resolution_y=n)


def flat_material(name, rgb):
    return Material(name=name, ambient=list(rgb), diffuse=[0.0] * 3, specular=[0.0] * 3,
                    exponent=1.0, shading="flat")


def quad(name, x0, x1, y0=-4.0, y1=4.0, z=0.0, material=0):
    pos = [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]
    return MeshObject(name=name, matrix_world=np.eye(4), positions=pos,
                      triangles=[[0, 1, 2], [0, 2, 3]],
                      corner_normals=np.tile([0.0, 0.0, 1.0], (2, 3, 1)), materials=[material])


def two_halves(z=0.0, name="Halves", materials=(0, 1)):
    """One object: a left and a right rectangle sharing the edge X = 0.5 (window x = 5.5, the
    centres of column 5); its left boundary X = −2.5 runs through the centres of column 2."""
    pos = [[-2.5, -4, z], [0.5, -4, z], [0.5, 4, z], [-2.5, 4, z], [3.2, -4, z], [3.2, 4, z]]
    tris = [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]
    return MeshObject(name=name, matrix_world=np.eye(4), positions=pos, triangles=tris,
                      corner_normals=np.tile([0.0, 0.0, 1.0], (4, 3, 1)),
                      materials=list(materials), material_index=[0, 0, 1, 1])


SUN = Light(name="Sun", type="SUN", matrix_world=np.eye(4), color=[1.0, 1.0, 1.0])
LEFT, RIGHT, FRONT = (0.3, 0.1, 0.05), (0.05, 0.6, 0.2), (0.7, 0.7, 0.1)


def scene_of(objects, materials):
    return Scene(camera=ortho_camera(), lights=[SUN], materials=materials, objects=objects,
                 render=RenderInfo(engine="cycles"))


def halves_scene():
    return scene_of([two_halves()], [flat_material("Left", LEFT), flat_material("Right", RIGHT)])


def by_hand(scene):
    """The image by hand: column x ≤ 4 left (from column 2), column ≥ 6 right (to column 7:
    X = 3.2 is window 8.2, so column 8's centre 8.5 misses), rows 1..8 (Y = ±4 is window 1 and 9),
    background elsewhere; columns 2 and 5 are the band columns."""
    img = np.zeros((N, N, 3))
    img[1:9, 2:5] = LEFT
    img[1:9, 5] = np.nan                       # either side: decided below
    img[1:9, 6:8] = RIGHT
    return img


def render_with(column5, column2=None):
    img = by_hand(None)
    img[1:9, 5] = column5
    if column2 is not None:
        img[1:9, 2] = column2
    return img


# --- which edges are open ------------------------------------------------------------------------


def test_a_grid_plane_seen_from_above_is_open_only_along_its_boundary():
    mesh = meshgen.plane(2.0, 4)
    ob = MeshObject(name="Grid", matrix_world=np.eye(4), positions=mesh.positions,
                    triangles=mesh.triangles, corner_normals=mesh.corner_normals)
    soup = raster.soup([ob])
    cam = ortho_camera(40)
    C_inv = transform.camera_inverse(cam.matrix_world)
    coef, _, ok = edge_functions.setup(cam, transform.transform_points(C_inv, soup.world))
    opened = raster.open_edges(soup, coef, ok)
    # by hand: 4 × 4 quads have 16 boundary edges; an edge is on the boundary when both its
    # ends lie on the same side of the square |x| = 1 or |y| = 1
    ends = [(soup.world[:, (i + 1) % 3], soup.world[:, (i + 2) % 3]) for i in range(3)]
    boundary = np.stack([np.any((np.abs(a) == 1.0) & (a == b), axis=1)[:, None].any(axis=1)
                         & np.any(np.isclose(np.abs(a[:, :2]), 1.0) & (a[:, :2] == b[:, :2]),
                                  axis=1) for a, b in ends], axis=1)
    assert opened.sum() == 16
    np.testing.assert_array_equal(opened, boundary)


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_a_closed_mesh_is_open_exactly_along_its_silhouette(kind):
    """An edge of a closed convex mesh is open on screen exactly where one of its two faces
    faces the camera and the other faces away: found here from the face normals and the view
    direction alone (no edge functions)."""
    mesh = meshgen.icosphere(2)
    ob = MeshObject(name="Ico", matrix_world=np.eye(4), positions=mesh.positions,
                    triangles=mesh.triangles, corner_normals=mesh.corner_normals)
    cam = Camera(matrix_world=look_at((0.7, -4.0, 1.3), (0.0, 0.0, 0.0)), type=kind,
                 ortho_scale=3.0, resolution_x=64, resolution_y=48)
    soup = raster.soup([ob])
    C_inv = transform.camera_inverse(cam.matrix_world)
    coef, _, ok = edge_functions.setup(cam, transform.transform_points(C_inv, soup.world))
    opened = raster.open_edges(soup, coef, ok)
    p = soup.world
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    view = p.mean(axis=1) - cam.position if kind == "PERSP" else -cam.view_axis
    front = np.sum(n * view, axis=1) < 0
    tris = mesh.triangles
    edge_faces = {}
    for t, tri in enumerate(tris):
        for i in range(3):
            key = tuple(sorted((tri[(i + 1) % 3], tri[(i + 2) % 3])))
            edge_faces.setdefault(key, []).append((t, i))
    expect = np.zeros_like(opened)
    for (f0, i0), (f1, i1) in edge_faces.values():
        expect[f0, i0] = expect[f1, i1] = front[f0] != front[f1]
    assert expect.sum() > 20
    np.testing.assert_array_equal(opened, expect)


def test_split_vertices_at_one_place_still_close_their_edge():
    # the same two halves with the shared edge's vertices duplicated (as split normals or a
    # UV seam leave them): welded by position, the edge stays closed
    ob = two_halves()
    pos = np.vstack([ob.positions, ob.positions[[1, 2]]])
    tris = ob.triangles.copy()
    tris[2:] = np.where(tris[2:] == 1, 6, np.where(tris[2:] == 2, 7, tris[2:]))
    split = MeshObject(name="Split", matrix_world=np.eye(4), positions=pos, triangles=tris,
                       corner_normals=ob.corner_normals, materials=[0, 1],
                       material_index=[0, 0, 1, 1])
    for o in (ob, split):
        soup = raster.soup([o])
        cam = ortho_camera()
        C_inv = transform.camera_inverse(cam.matrix_world)
        coef, _, ok = edge_functions.setup(cam, transform.transform_points(C_inv, soup.world))
        opened = raster.open_edges(soup, coef, ok)
        # 4 triangles × 3 edges = 12; closed: the two diagonals and the shared edge, both sides
        assert opened.sum() == 12 - 6


# --- candidates at edges through pixel centres -----------------------------------------------


def test_an_interior_edge_through_pixel_centres_accepts_either_side_and_nothing_else():
    ev = evaluate(halves_scene())
    judged = ev.coverage | ~ev.coverage
    assert judged.all()
    # the band columns by hand: the shared edge (column 5) and the left boundary (column 2)
    assert set(np.flatnonzero(ev.edge.any(axis=0))) == {2, 5}
    stripes = np.where((np.arange(1, 9) % 2 == 0)[:, None], LEFT, RIGHT)
    m = compare.compare(render_with(stripes), ev, 1e-6)
    assert m.passed(), m.summary()
    # either side is a candidate; which one the evaluator calls its own is its business, so
    # the second-candidate count is every row that did not pick the evaluator's side
    picked_own = np.all(np.isclose(stripes, ev.image[1:9, 5]), axis=1)
    assert m.second_candidate_pixels == int((~picked_own).sum()) > 0
    # the shared edge is closed: nothing shows through it, so the background fails there
    m = compare.compare(render_with(0.0), ev, 1e-6)
    assert m.rule() == "beyond_tolerance" and m.counts()[0] == 8
    assert m.worst[0] == 5


def test_an_open_boundary_through_pixel_centres_accepts_the_background():
    ev = evaluate(halves_scene())
    for column2 in (LEFT, 0.0):
        m = compare.compare(render_with(LEFT, column2), ev, 1e-6)
        assert m.passed(), m.summary()
    m = compare.compare(render_with(LEFT, RIGHT), ev, 1e-6)
    assert not m.passed()


def test_a_band_triangle_hidden_behind_a_robust_hit_is_no_candidate():
    # a front quad over everything, 1 BU nearer: column 5's edge below it is hidden
    sc = scene_of([two_halves(), quad("Front", -4.6, 4.6, -4.6, 4.6, z=1.0, material=2)],
                  [flat_material("Left", LEFT), flat_material("Right", RIGHT),
                   flat_material("Front", FRONT)])
    ev = evaluate(sc)
    img = np.zeros((N, N, 3))
    img[:, :] = FRONT                             # X = ±4.6: window 0.4 … 9.6, every centre
    assert compare.compare(img, ev, 1e-6).passed()
    # the front quad's own diagonal runs through centres (its two triangles are candidates
    # there); nothing of the halves below is
    assert (ev.candidates.triangle >= 4).all()
    img[1:9, 5] = LEFT                            # what lies below it never shows
    assert compare.compare(img, ev, 1e-6).counts()[0] == 8


def test_a_silhouette_over_another_object_offers_the_object_behind_not_the_background():
    # the front quad's right edge X = 0.5 runs through column 5, over a back quad
    sc = scene_of([quad("Front", -4.6, 0.5, z=1.0, material=0),
                   quad("Back", -4.6, 4.6, -4.6, 4.6, material=1)],
                  [flat_material("Front", FRONT), flat_material("Back", RIGHT)])
    ev = evaluate(sc)
    img = np.zeros((N, N, 3))
    img[:, :] = RIGHT
    img[1:9, 0:5] = FRONT
    for column5 in (FRONT, RIGHT):
        img[1:9, 5] = column5
        assert compare.compare(img, ev, 1e-6).passed()
    img[1:9, 5] = 0.0
    m = compare.compare(img, ev, 1e-6)
    assert m.rule() == "beyond_tolerance" and m.counts()[0] == 8


def test_a_sliver_narrower_than_the_band_is_a_candidate_where_its_band_holds_a_centre():
    # a triangle 0.004 px wide whose long side runs through the centres of column 3: the
    # renderer may or may not hit it there; elsewhere it covers no centre at all
    pos = [[-1.5, -4.0, 0.0], [-1.496, -4.0, 0.0], [-1.5, 4.0, 0.0]]
    sliver = MeshObject(name="Sliver", matrix_world=np.eye(4), positions=pos,
                        triangles=[[0, 1, 2]],
                        corner_normals=np.tile([0.0, 0.0, 1.0], (1, 3, 1)))
    ev = evaluate(scene_of([sliver], [flat_material("Sliver", FRONT)]))
    assert set(np.flatnonzero(ev.edge.any(axis=0))) == {3}
    img = np.zeros((N, N, 3))
    for value in (FRONT, 0.0):
        img[1:8, 3] = value                  # rows where the sliver's band holds the centre
        assert compare.compare(img, ev, 1e-6).passed(), value
    img[1:8, 3] = LEFT
    assert not compare.compare(img, ev, 1e-6).passed()


# --- wrong renders fail, with the reason -------------------------------------------------------


def torus_scene(mode, size=(160, 120)):
    import verdict_scenes

    return verdict_scenes.scene("torus", size, mode)


def _interior_pixel(ev, away=3):
    """An object pixel whose whole (2·away+1)² neighbourhood shows one triangle: mid-face."""
    t = ev.triangle
    for y in range(away, t.shape[0] - away):
        for x in range(away, t.shape[1] - away):
            block = t[y - away:y + away + 1, x - away:x + away + 1]
            if block[0, 0] >= 0 and (block == block[0, 0]).all():
                return x, y
    raise AssertionError("no interior pixel")


def test_one_pixel_off_by_twice_the_tolerance_mid_face_fails_there():
    sc = torus_scene("phong")
    ev = evaluate(sc)
    x, y = _interior_pixel(ev)
    render = ev.image.astype(np.float32).astype(np.float64)
    render[y, x, 1] += 2 * compare.CYCLES_MAX_ABS
    m = compare.compare(render, ev, compare.CYCLES_MAX_ABS)
    tri = int(ev.triangle[y, x])
    # the worst error is 2e-4 less the pixel's float32 range (~1e-6 here: the colour's
    # gradient over the hit's float32 uncertainty)
    assert 1.95e-4 < m.max_abs <= 2e-4
    assert m.summary() == (f"FAIL: 1 pixel beyond 1e-4 (worst {compare._sci(m.max_abs)} at "
                           f"x={x} y={y}, triangle {tri} of 'Torus')"), m.summary()
    assert m.rule() == "beyond_tolerance" and m.counts()[0] == 1


def test_the_wrong_mode_fails():
    flat, phong = evaluate(torus_scene("flat")), evaluate(torus_scene("phong"))
    m = compare.compare(flat.image, phong, compare.CYCLES_MAX_ABS)
    assert m.rule() == "beyond_tolerance"
    assert m.counts()[0] > 0.5 * m.object_pixels


def test_a_render_shifted_by_one_pixel_fails():
    ev = evaluate(torus_scene("phong"))
    shifted = np.roll(ev.image, 1, axis=1)
    m = compare.compare(shifted, ev, compare.CYCLES_MAX_ABS)
    assert not m.passed() and m.rule() in ("beyond_tolerance", "background")
    assert m.counts()[0] > 100 and m.counts()[1] > 0


def test_a_triangle_coloured_like_its_neighbour_fails_and_is_named():
    sc = torus_scene("flat")
    ev = evaluate(sc)
    x, y = _interior_pixel(ev, away=2)
    tri = int(ev.triangle[y, x])
    # its neighbour: the triangle hit one step further along the row that differs
    neighbour = next(int(t) for t in ev.triangle[y, x:] if t >= 0 and t != tri)
    colour = ev.image[ev.triangle == neighbour][0]
    mine = (ev.triangle == tri) & ~ev.edge          # away from the band
    render = ev.image.copy()
    render[mine] = colour
    m = compare.compare(render, ev, compare.CYCLES_MAX_ABS)
    assert np.abs(colour - ev.image[y, x]).max() > compare.CYCLES_MAX_ABS
    assert m.rule() == "beyond_tolerance" and m.counts()[0] == int(mine.sum())
    assert f"triangle {tri} of 'Torus'" in m.summary()


# --- the CLI's verdict contract (the add-on shows `summary`) ------------------------------------


def _study(tmp_path, render):
    sc = halves_scene()
    sc.save(tmp_path / "scene.json")
    imageio.write_exr(tmp_path / "render.exr", render)
    return tmp_path


def _cli(capsys, *args):
    code = cli.main([str(a) for a in args])
    out = capsys.readouterr().out
    return code, out


@pytest.mark.parametrize("case", ["pass", "second", "fail"])
def test_verify_json_carries_the_printed_verdict(capsys, tmp_path, case):
    stripes = np.where((np.arange(1, 9) % 2 == 0)[:, None], LEFT, RIGHT)
    render = {"pass": render_with(LEFT), "second": render_with(stripes),
              "fail": render_with(0.0)}[case]
    study = _study(tmp_path, render)
    code, out = _cli(capsys, "verify", study)
    line = out.splitlines()[0]
    code_json, out_json = _cli(capsys, "verify", study, "--json")
    doc = json.loads(out_json.strip().splitlines()[-1])
    assert code == code_json == (1 if case == "fail" else 0)
    assert doc["summary"] == line
    assert doc["passed"] is (case != "fail")
    assert isinstance(doc["second_candidate_pixels"], int)
    assert {"max_abs", "report_path", "share_within"} <= set(doc)
    if case == "fail":
        assert doc["rule"] == "beyond_tolerance" and line.startswith("FAIL: 8 pixels beyond")
        assert "triangle" in line and "'Halves'" in line
    else:
        assert doc["rule"] is None and line.startswith("PASS: ")
        assert (doc["second_candidate_pixels"] > 0) is (case == "second")
        assert f"{doc['second_candidate_pixels']} matched a second candidate" in line or \
            doc["second_candidate_pixels"] == 0


def test_verify_json_via_python_m_is_one_object_on_the_last_line(tmp_path):
    import subprocess

    study = _study(tmp_path, render_with(0.0))
    proc = subprocess.run([sys.executable, "-m", "blender_phong.cli", "verify", str(study),
                           "--json", "--tol", "0.0001"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 1, proc.stderr
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    assert doc["rule"] == "beyond_tolerance" and doc["summary"].startswith("FAIL: ")
    assert math.isfinite(doc["max_abs"])


# --- far from the origin: a hit is a range ----------------------------------------------------


def test_float32_uncertainty_in_pixels_by_hand():
    # orthographic, 1 BU per pixel: 2 float32 ulps of the largest coordinate (here the camera
    # 1e5 away on x), 2 · 2⁻²³ · 1e5 BU = 0.0238 px
    C = np.eye(4)
    C[:3, 3] = (1e5, 0.0, 5.0)
    cam = Camera(matrix_world=C, type="ORTHO", ortho_scale=10.0, resolution_x=10,
                 resolution_y=10)
    ob = quad("Far", 1e5 - 3, 1e5 + 3)
    soup = raster.soup([ob])
    got = raster.float32_pixels(cam, soup, np.array([0, 1]), soup.world[:2, 0])
    np.testing.assert_allclose(got, 2 * 2.0 ** -23 * (1e5 + 3), rtol=1e-12)


def far_scene(offset_x=1e5, size=(120, 90)):
    o = np.array([offset_x, 0.0, 0.0])
    m = meshgen.uv_sphere(16, 8, radius=10.0)
    cam = Camera(matrix_world=look_at(o + (8.0, -60.0, 15.0), o), lens=50.0, clip_end=500.0,
                 resolution_x=size[0], resolution_y=size[1])
    M = np.eye(4)
    M[:3, 3] = o
    light = Light(name="P", type="POINT", matrix_world=np.eye(4))
    light.matrix_world[:3, 3] = o + (30.0, -30.0, 40.0)
    return Scene(camera=cam, lights=[light],
                 materials=[Material(specular=[0.4] * 3, exponent=8.0, shading="phong")],
                 objects=[MeshObject("Far", M, m.positions, m.triangles, m.corner_normals)],
                 render=RenderInfo(engine="cycles"))


def test_far_from_the_origin_a_hit_shifted_within_float32_noise_passes_and_beyond_fails():
    ev = evaluate(far_scene())
    # a renderer whose float32 scene sits a little off: the image sampled a fraction of the
    # float32 radius away from the centres (radius ≈ 0.08 px here)
    soup = raster.soup(far_scene().objects)
    tri = ev.triangle[ev.coverage]
    radius = raster.float32_pixels(far_scene().camera, soup, tri, soup.world[tri, 0])
    assert 0.05 < radius.min() and radius.max() < 0.2
    for shift, passes in ((0.5 * radius.min(), True), (5 * radius.max(), False)):
        sc = far_scene()
        sc.camera.shift_x = shift / sc.camera.resolution_x
        m = compare.compare(evaluate(sc).image, ev, compare.CYCLES_MAX_ABS)
        assert m.passed() is passes, (shift, m.summary())
        if passes:       # matched by the float32 ranges, asked for where points did not match
            assert m.second_by_kind.get("float32 range", 0) > 100, m.summary()
    # near the origin the same shift is far beyond float32 noise (~1e-5 px): it fails
    near = evaluate(far_scene(offset_x=0.0))
    sc = far_scene(offset_x=0.0)
    sc.camera.shift_x = 0.5 * radius.min() / sc.camera.resolution_x
    assert not compare.compare(evaluate(sc).image, near, compare.CYCLES_MAX_ABS).passed()


# --- anti-aliasing: the filter envelope -----------------------------------------------------


@pytest.mark.parametrize("cam", [
    dict(type="PERSP", sensor_fit="AUTO", resolution_x=48, resolution_y=36),
    dict(type="PERSP", sensor_fit="AUTO", resolution_x=30, resolution_y=44),
    dict(type="PERSP", sensor_fit="VERTICAL", shift_x=0.1, shift_y=-0.05, pixel_aspect_y=1.5,
         resolution_x=40, resolution_y=30),
    dict(type="ORTHO", ortho_scale=3.0, shift_x=0.2, resolution_x=40, resolution_y=30,
         resolution_percentage=50)])
def test_the_expanded_camera_frames_the_same_pixels(cam):
    from blender_phong.evaluate import expanded_camera

    sc = torus_scene("phong")
    sc.camera = Camera(matrix_world=sc.camera.matrix_world, **cam)
    ev = evaluate(sc)
    wide = torus_scene("phong")
    wide.camera = expanded_camera(sc.camera, 3)
    big = evaluate(wide)
    w, h = transform.image_size(sc.camera)
    assert big.image.shape == (h + 6, w + 6, 3)
    np.testing.assert_array_equal(big.triangle[3:-3, 3:-3], ev.triangle)
    np.testing.assert_allclose(big.image[3:-3, 3:-3], ev.image, atol=1e-12)


def _aa_scene(mode, engine="cycles", size=(64, 48), samples=16):
    sc = torus_scene(mode, size)
    sc.render.aa_samples, sc.render.engine = samples, engine
    return sc


@pytest.mark.parametrize("engine", ["cycles", "eevee"])
def test_any_filtered_mix_of_samples_within_the_footprint_passes(engine):
    """A renderer's AA pixel is a weighted mean, with non-negative weights, of samples taken
    anywhere within its filter's footprint: made here from 40 random sample positions per
    pixel (each an evaluation with the camera shifted by that offset) and random weights."""
    from blender_phong.evaluate import AA_FOOTPRINT

    sc = _aa_scene("phong", engine)
    ev = evaluate(sc)
    rng = np.random.default_rng(3)
    reach = AA_FOOTPRINT[engine]
    w, h = sc.camera.size
    acc, total = np.zeros((h, w, 3)), 0.0
    for _ in range(40):
        dx, dy = rng.uniform(-reach, reach, size=2)
        one = torus_scene("phong", (w, h))
        one.camera.shift_x = dx / w      # shift in units of the fitted (horizontal) extent
        one.camera.shift_y = dy / w
        weight = rng.uniform(0.0, 1.0)
        acc += weight * evaluate(one).image
        total += weight
    m = compare.compare(acc / total, ev, compare.default_tolerance(engine))
    assert m.passed(), m.summary()


def test_anti_aliased_flat_faces_are_judged_exactly_where_the_footprint_sees_one_colour():
    import verdict_scenes

    sc = verdict_scenes.scene("border", (160, 120), "flat")     # a floor of large faces
    sc.render.aa_samples = 16
    ev = evaluate(sc)
    lo, hi = ev.candidates.bounds("image")
    narrow = np.flatnonzero(((hi - lo).max(axis=1) == 0.0) & ev.coverage.reshape(-1))
    assert len(narrow) > 100                 # inside large flat faces the envelope is a point
    y, x = divmod(int(narrow[len(narrow) // 2]), sc.camera.size[0])
    render = ev.image.copy()
    render[y, x, 0] += 2 * compare.CYCLES_MAX_ABS
    m = compare.compare(render, ev, compare.CYCLES_MAX_ABS)
    assert m.counts()[0] == 1 and m.worst == (x, y)
    # and the wrong mode fails anti-aliased too
    phong = verdict_scenes.scene("border", (160, 120), "phong")
    phong.render.aa_samples = 16
    assert compare.compare(evaluate(phong).image, ev,
                           compare.CYCLES_MAX_ABS).rule() == "beyond_tolerance"


def test_failing_aovs_do_not_change_the_verdict_of_the_combined_image():
    # Wrong AOVs fail as diagnostics, and must not make the combined image's verdict ask for
    # float32 ranges (nine evaluations per pixel) or change its numbers; OSL renders write black
    # AOVs, which are named as not written and not judged
    ev = evaluate(torus_scene("phong"))
    render = ev.image.astype(np.float32).astype(np.float64)
    alone = compare.compare(render, ev, compare.CYCLES_MAX_ABS)
    wrong = {name: np.full_like(render, 0.5) for name in ("ambient", "diffuse", "specular")}
    with_aovs = compare.compare(render, ev, compare.CYCLES_MAX_ABS, aovs=wrong)
    assert with_aovs.max_abs == alone.max_abs > 0
    assert with_aovs.summary() == alone.summary()
    assert not with_aovs.aovs["ambient"].passed()
    black = {name: np.zeros_like(render) for name in ("ambient", "diffuse", "specular")}
    with_black = compare.compare(render, ev, compare.CYCLES_MAX_ABS, aovs=black)
    assert with_black.summary() == alone.summary() and with_black.aovs == {}
    assert with_black.unwritten_aovs == ["ambient", "diffuse", "specular"]
