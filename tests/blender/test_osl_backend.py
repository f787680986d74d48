"""The OSL backend (phong_study.builders.osl_builder) rendered by real Cycles, checked against
numbers computed here by hand: closed forms on planes, and for meshes the formula evaluated in
numpy at each triangle's centroid (flat), each corner (Gouraud) or each pixel's point (phong),
with the pixel → triangle lookup done by a tiny orthographic ray cast.

The Blender side is ``osl_scene.py`` in a bpy child process (blender_runner.run_script); this
process only writes specs and reads the EXRs (PyPI OpenImageIO, never with bpy).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from study_scenes import euler_matrix

from blender_phong.imageio import read_render
from blender_phong.tolerances import CYCLES_MAX_ABS
from phong_cli.blender_runner import run_script

SCRIPT = Path(__file__).with_name("osl_scene.py")

pytestmark = [pytest.mark.slow, pytest.mark.blender]


# --- scene helpers ---------------------------------------------------------------------------

def plane(size=2.0):
    h = size / 2
    return {"vertices": [[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], "faces": [[0, 1, 2, 3]],
            "smooth": True}


def icosahedron():
    t = (1 + 5 ** 0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
         [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    v = (np.array(v) / np.linalg.norm(v[0])).tolist()
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    return {"vertices": v, "faces": f, "smooth": True}


def light(name, kind, matrix, color=(1.0, 1.0, 1.0), intensity=1.0, attenuation=None):
    return {"name": name, "type": kind, "matrix_world": np.asarray(matrix).tolist(),
            "color": list(color), "intensity": intensity, "attenuation": attenuation}


def material(mode, ambient=(0.1, 0.05, 0.02), diffuse=(0.5, 0.4, 0.3),
             specular=(0.3, 0.35, 0.4), exponent=8.0, model="PHONG"):
    return {"shading_mode": mode, "ambient": list(ambient), "diffuse": list(diffuse),
            "specular": list(specular), "exponent": exponent, "specular_model": model}


def ortho_camera(x=0.0, y=0.0, height=5.0, scale=2.0):
    return {"type": "ORTHO", "matrix_world": euler_matrix(0, 0, 0, (x, y, height)).tolist(),
            "ortho_scale": scale}


def render(tmp_path, spec):
    """Run the Blender side; returns (list of RenderImage, generated source, mesh arrays)."""
    spec.setdefault("matrix_world", np.eye(4).tolist())
    spec.setdefault("renders", [{}])
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(spec))
    result = run_script(SCRIPT, [str(spec_path), str(tmp_path)], capture=True, timeout=600)
    assert result.returncode == 0, (result.stdout[-2000:], result.stderr[-4000:])
    images = [read_render(tmp_path / f"render_{k}.exr") for k in range(len(spec["renders"]))]
    return images, (tmp_path / "shader.osl").read_text(), dict(np.load(tmp_path / "mesh.npz"))


# --- the formula, written out once more for these checks ------------------------------------

def unit(a):
    a = np.asarray(a, dtype=np.float64)
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return np.divide(a, n, out=np.zeros_like(a), where=n > 0)


def light_vectors(spec_light, points):
    """(L unit towards the light, whole-light factor c_l · a_l) at points (..., 3)."""
    m = np.asarray(spec_light["matrix_world"])
    c = np.asarray(spec_light["color"]) * spec_light["intensity"]
    if spec_light["type"] == "SUN":
        L = np.broadcast_to(unit(m[:3, 2]), points.shape)
        return L, np.broadcast_to(c, points.shape)
    d = m[:3, 3] - points
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    factor = np.ones_like(dist)
    if spec_light["attenuation"] is not None:
        kc, kl, kq = spec_light["attenuation"]
        factor = 1.0 / (kc + kl * dist + kq * dist * dist)
    return d / dist, c * factor


def phong_terms(points, normals, eye, mat, lights):
    """ambient, diffuse, specular (..., 3) by the lecture's formula (unit normals and eye)."""
    ka, kd, ks = (np.asarray(mat[k]) for k in ("ambient", "diffuse", "specular"))
    p = mat["exponent"]
    out = [np.zeros(points.shape) for _ in range(3)]
    for spec_light in lights:
        L, c = light_vectors(spec_light, points)
        ndl = np.sum(normals * L, axis=-1, keepdims=True)
        if mat["specular_model"] == "BLINN":
            base = np.sum(normals * unit(L + eye), axis=-1, keepdims=True)
        else:
            base = np.sum((2 * ndl * normals - L) * eye, axis=-1, keepdims=True)
        lobe = np.where(ndl > 0, np.clip(base, 0, 1) ** p, 0.0)
        out[0] += c * ka
        out[1] += c * kd * np.maximum(ndl, 0)
        out[2] += c * ks * lobe
    return out


def ortho_pixel_points(cam, w, h, z=0.0):
    """World points on the plane z of each pixel centre of an orthographic top view, (h, w, 3)."""
    m = np.asarray(cam["matrix_world"])
    s = cam["ortho_scale"]
    i = (np.arange(w) + 0.5) / w - 0.5
    j = 0.5 - (np.arange(h) + 0.5) / h
    x = m[0, 3] + i[None, :] * s + 0 * j[:, None]
    y = m[1, 3] + j[:, None] * s * h / w + 0 * i[None, :]
    return np.stack([x, y, np.full_like(x, z)], axis=-1)


def ortho_raycast(points_xy, tri_world, margin=1e-3):
    """For an orthographic camera looking down −Z: the front-most triangle under each pixel.

    points_xy : (h, w, 3) pixel centres (only x, y used); tri_world : (m, 3, 3)
    Returns (index (h, w) int, −1 where no hit or within ``margin`` of an edge; barycentrics
    (h, w, 3); hit points (h, w, 3)).
    """
    h, w = points_xy.shape[:2]
    q = points_xy[..., :2].reshape(-1, 2)
    a, b, c = tri_world[:, 0, :2], tri_world[:, 1, :2], tri_world[:, 2, :2]
    den = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    qa = q[:, None, :] - a[None]
    b1 = (qa[..., 0] * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * qa[..., 1]) / den
    b2 = ((b[:, 0] - a[:, 0]) * qa[..., 1] - qa[..., 0] * (b[:, 1] - a[:, 1])) / den
    bary = np.stack([1 - b1 - b2, b1, b2], axis=-1)               # (N, m, 3)
    inside = np.all(bary >= 0, axis=-1) & (np.abs(den) > 1e-12)
    z = np.einsum("nmk,mk->nm", bary, tri_world[:, :, 2])
    z = np.where(inside, z, -np.inf)
    best = np.argmax(z, axis=1)
    rows = np.arange(len(q))
    hit = np.isfinite(z[rows, best])
    bb = bary[rows, best]
    clear = hit & (bb.min(axis=1) > margin)
    index = np.where(clear, best, -1).reshape(h, w)
    hitp = np.einsum("nk,nkd->nd", bb, tri_world[best])
    return index, bb.reshape(h, w, 3), hitp.reshape(h, w, 3)


def world_triangles(mesh):
    m = mesh["matrix_world"]
    pos = mesh["positions"] @ m[:3, :3].T + m[:3, 3]
    return pos[mesh["triangles"]]


def normal_matrix(mesh):
    return np.linalg.inv(mesh["matrix_world"][:3, :3]).T


def face_normals(mesh):
    p = mesh["positions"][mesh["triangles"]]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return unit(cross @ normal_matrix(mesh).T)


def check(got, want, mask=None, tol=CYCLES_MAX_ABS):
    err = np.abs(got - want)
    if mask is not None:
        err = err[mask]
    assert err.size > 0
    assert err.max() <= tol, f"max abs error {err.max():.3g} > {tol}"


# --- closed forms on a plane -----------------------------------------------------------------

@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG"])
@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
def test_sun_over_plane_is_the_closed_form_everywhere(tmp_path, mode, model):
    """Orthographic top view of a plane lit by a sun: n = e = +Z and L fixed, so every pixel is
    c (k_a + k_d n·L + k_s max(R·e, 0)^p); after rotating the sun the drivers carry the new L."""
    sun0 = euler_matrix(0.3, 0.2, 0.1)
    sun1 = euler_matrix(-0.5, 0.1, 0.7)
    mat = material(mode, model=model)
    spec = {"mesh": plane(), "material": mat, "camera": ortho_camera(),
            "lights": [light("Sun", "SUN", sun0, (1.0, 0.9, 0.8), 1.5)], "resolution": [8, 8],
            "renders": [{}, {"0": {"matrix_world": sun1.tolist()}}]}
    images, source, _ = render(tmp_path, spec)
    n = np.array([0.0, 0.0, 1.0])
    for image, sun in zip(images, (sun0, sun1)):
        spec["lights"][0]["matrix_world"] = sun.tolist()
        terms = phong_terms(n[None], n[None], n[None], mat, spec["lights"])
        check(image.rgb, sum(terms)[0])
    assert source.count("// light ") == 1


def test_compiling_the_shader_leaves_nothing_in_the_temp_folder(tmp_path, monkeypatch):
    """Cycles' own compile of an internal script leaves a temporary .oso behind (it removes it
    only for external files); the study compiles in a folder of its own, so a render leaves the
    user's temp folder as it was."""
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setenv("TMPDIR", str(temp))
    spec = {"mesh": plane(), "material": material("PHONG"), "camera": ortho_camera(),
            "lights": [light("Sun", "SUN", euler_matrix(0.3, 0.2, 0.0))], "resolution": [8, 6]}
    (tmp_path / "render").mkdir()
    render(tmp_path / "render", spec)
    assert sorted(p.name for p in temp.rglob("*")) == []


def test_point_light_over_plane_perspective(tmp_path):
    """Perspective camera over a plane, attenuated point light: each pixel's world point is the
    ray/plane hit, e points back to the camera; under the light n = L, so the value there is
    c a (k_a + k_d + k_s (e·n)^p)."""
    w, h, height, lens, sensor = 16, 12, 4.0, 30.0, 36.0
    lamp = euler_matrix(0, 0, 0, (0.3, -0.2, 1.5))
    mat = material("PHONG", exponent=20.0)
    lights = [light("Lamp", "POINT", lamp, (0.9, 1.0, 0.7), 2.0, attenuation=[1.0, 0.2, 0.3])]
    cam = {"type": "PERSP", "matrix_world": euler_matrix(0, 0, 0, (0.1, 0.05, height)).tolist(),
           "lens": lens, "sensor_width": sensor}
    spec = {"mesh": plane(6.0), "material": mat, "camera": cam, "lights": lights,
            "resolution": [w, h]}
    images, source, _ = render(tmp_path, spec)
    i = (np.arange(w) + 0.5) / w - 0.5
    j = 0.5 - (np.arange(h) + 0.5) / h
    dx = np.broadcast_to(i[None, :] * sensor / lens, (h, w))
    dy = np.broadcast_to(j[:, None] * sensor * h / w / lens, (h, w))
    origin = np.array([0.1, 0.05, height])
    points = np.stack([origin[0] + height * dx, origin[1] + height * dy, np.zeros((h, w))], -1)
    eye = unit(origin - points)
    n = np.broadcast_to([0.0, 0.0, 1.0], points.shape)
    terms = phong_terms(points, n, eye, mat, lights)
    check(images[0].rgb, sum(terms))
    # The closed form at the foot of the light, by hand.
    foot = np.array([0.3, -0.2, 0.0])
    e = unit(origin - foot)
    a = 1.0 / (1.0 + 0.2 * 1.5 + 0.3 * 1.5 ** 2)
    k_sum = np.array(mat["ambient"]) + np.array(mat["diffuse"])
    by_hand = np.array([0.9, 1.0, 0.7]) * 2.0 * a * (k_sum + np.array(mat["specular"]) * e[2] ** 20)
    at_foot = phong_terms(foot[None], np.array([[0.0, 0.0, 1.0]]), e[None], mat, lights)
    assert np.allclose(sum(at_foot)[0], by_hand)
    assert "phong_study_attenuation(d, L0_attenuation)" in source


# --- meshes: flat, Gouraud and phong against the formula at the right places -------------------

SCENE_MATRIX = euler_matrix(0.4, -0.3, 0.2, (0.1, -0.05, 0.0), scale=(1.2, -0.8, 0.9))


def sphere_scene(mode, model="PHONG"):
    return {"mesh": icosahedron(), "matrix_world": SCENE_MATRIX.tolist(),
            "material": material(mode, exponent=12.0, model=model),
            "camera": ortho_camera(scale=3.0),
            "lights": [light("Lamp", "POINT", euler_matrix(0, 0, 0, (1.5, 1.0, 2.5)),
                             (1.0, 0.8, 0.6), 1.2),
                       light("Sun", "SUN", euler_matrix(0.6, -0.4, 0.0), (0.3, 0.4, 0.9), 0.8)],
            "resolution": [40, 40]}


def test_flat_is_the_formula_at_each_centroid(tmp_path):
    """Mirrored, non-uniformly scaled icosahedron: each pixel equals the formula at its
    triangle's world centroid with n_f = normalise((M⁻¹)ᵀ (p1−p0)×(p2−p0)), e = camera +Z."""
    spec = sphere_scene("FLAT")
    images, source, mesh = render(tmp_path, spec)
    tris = world_triangles(mesh)
    centroid = tris.mean(axis=1)
    eye = np.broadcast_to([0.0, 0.0, 1.0], centroid.shape)
    colour = sum(phong_terms(centroid, face_normals(mesh), eye, spec["material"], spec["lights"]))
    pts = ortho_pixel_points(spec["camera"], *spec["resolution"])
    index, _, _ = ortho_raycast(pts, tris)
    mask = index >= 0
    assert mask.sum() > 300
    check(images[0].rgb, colour[np.maximum(index, 0)], mask)
    assert "geom:trianglevertices" in source and "phong_study_p0" not in source


@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
def test_gouraud_mixes_the_corner_colours(tmp_path, model):
    """Each pixel is the barycentric mix of the formula at the triangle's three world corners
    with their world corner normals (the prep modifier's attributes must be in corner order)."""
    spec = sphere_scene("GOURAUD", model)
    images, source, mesh = render(tmp_path, spec)
    tris = world_triangles(mesh)
    normals = unit(mesh["corner_normals"] @ normal_matrix(mesh).T)
    eye = np.broadcast_to([0.0, 0.0, 1.0], tris.shape)
    corner = sum(phong_terms(tris, normals, eye, spec["material"], spec["lights"]))  # (m, 3, 3)
    pts = ortho_pixel_points(spec["camera"], *spec["resolution"])
    index, bary, _ = ortho_raycast(pts, tris)
    mask = index >= 0
    want = np.einsum("hwk,hwkc->hwc", bary, corner[np.maximum(index, 0)])
    check(images[0].rgb, want, mask)
    # The prep attributes are the loop triangles' corners, in order.
    poly = mesh["loop_triangle_polygons"]
    for k in range(3):
        assert np.allclose(mesh[f"phong_study_p{k}"][poly],
                           mesh["positions"][mesh["triangles"][:, k]], atol=1e-6)
        assert np.allclose(mesh[f"phong_study_n{k}"][poly], mesh["corner_normals"][:, k],
                           atol=1e-6)


def test_phong_interpolates_normals_per_pixel(tmp_path):
    """Each pixel: n = normalise(Σ b_k n_k) of the world corner normals at the hit point. The
    shader reads them from the "Phong Study" modifier's float32 corner attribute (Cycles 5.x's
    own N is ~3e-5 off), which holds (M⁻¹)ᵀ n normalised, in loop-triangle corner order."""
    spec = sphere_scene("PHONG")
    images, source, mesh = render(tmp_path, spec)
    tris = world_triangles(mesh)
    normals = unit(mesh["corner_normals"] @ normal_matrix(mesh).T)
    assert np.allclose(mesh["phong_study_normal"], normals, atol=1e-6)
    assert "phong_study_normal" in source and "= N;" not in source
    pts = ortho_pixel_points(spec["camera"], *spec["resolution"])
    index, bary, hit = ortho_raycast(pts, tris)
    mask = index >= 0
    n = unit(np.einsum("hwk,hwkd->hwd", bary, normals[np.maximum(index, 0)]))
    eye = np.broadcast_to([0.0, 0.0, 1.0], hit.shape)
    want = sum(phong_terms(hit, n, eye, spec["material"], spec["lights"]))
    check(images[0].rgb, want, mask)
    assert source.count("// light ") == 2


def test_value_changes_set_shader_inputs_without_recompiling(tmp_path):
    """k_d, k_s and p edited through the material's properties reach the same Script node's
    inputs: no new node, no new source, no recompile, and the render shows the new values. p
    reaching 0 drops the pow (x⁰ = 1), a new source: that one recompiles."""
    spec = sphere_scene("PHONG")
    edits = [{"diffuse": [0.2, 0.6, 0.3], "specular": [0.7, 0.5, 0.2], "exponent": 40.0},
             {"exponent": 0.0}]
    spec["renders"] = [{}] + [{"material": e} for e in edits]
    images, _, mesh = render(tmp_path, spec)
    built = json.loads((tmp_path / "info.json").read_text())["built"]
    assert built[1] == built[0]
    assert built[2]["source"] != built[1]["source"] and "pow(" not in built[2]["source"]
    tris = world_triangles(mesh)
    normals = unit(mesh["corner_normals"] @ normal_matrix(mesh).T)
    pts = ortho_pixel_points(spec["camera"], *spec["resolution"])
    index, bary, hit = ortho_raycast(pts, tris)
    mask = index >= 0
    n = unit(np.einsum("hwk,hwkd->hwd", bary, normals[np.maximum(index, 0)]))
    eye = np.broadcast_to([0.0, 0.0, 1.0], hit.shape)
    mat = dict(spec["material"])
    for image, edit in zip(images[1:], edits):
        mat.update(edit)
        check(image.rgb, sum(phong_terms(hit, n, eye, mat, spec["lights"])), mask)


def render_triangle(tmp_path, mode, verts, normals):
    """One smooth triangle with hand-set corner normals under a sun, seen from above by an
    orthographic camera at 24²: returns (spec, images, mesh) after checking that Blender kept
    the corner normals."""
    mat = material(mode, exponent=5.0)
    sun = light("Sun", "SUN", euler_matrix(0.25, -0.35, 0.0), (1.0, 1.0, 1.0), 1.0)
    spec = {"mesh": {"vertices": verts, "faces": [[0, 1, 2]], "smooth": True,
                     "custom_normals": normals.tolist()},
            "material": mat, "camera": ortho_camera(), "lights": [sun], "resolution": [24, 24]}
    images, _, mesh = render(tmp_path, spec)
    assert np.allclose(mesh["corner_normals"][0], normals, atol=1e-4)
    return spec, images, mesh


def test_phong_back_face_flips_the_interpolated_normal(tmp_path):
    """One triangle wound clockwise as the camera sees it (its normals point away, −Z), with
    hand-set corner normals: every pixel sees its back, so the shading normal is
    −normalise(Σ b_k n_k), towards the viewer, as Cycles flips N."""
    verts = [[-0.9, -0.8, 0.0], [0.1, 0.9, 0.0], [0.9, -0.7, 0.0]]
    normals = unit([[0.3, -0.2, -1.0], [0.0, 0.5, -0.8], [-0.4, 0.1, -1.0]])
    spec, images, mesh = render_triangle(tmp_path, "PHONG", verts, normals)
    mat, sun = spec["material"], spec["lights"][0]
    tris = np.array([verts], dtype=np.float64)
    pts = ortho_pixel_points(spec["camera"], 24, 24)
    index, bary, hit = ortho_raycast(pts, tris)
    mask = index >= 0
    assert mask.sum() > 100
    n = -unit(np.einsum("hwk,kd->hwd", bary, unit(mesh["corner_normals"][0])))
    assert np.all(n[mask][:, 2] > 0)
    eye = np.broadcast_to([0.0, 0.0, 1.0], hit.shape)
    check(images[0].rgb, sum(phong_terms(hit, n, eye, mat, [sun])), mask)


def test_gouraud_single_triangle_custom_normals(tmp_path):
    """One triangle with three hand-set corner normals under a sun: the pixels are the
    barycentric mix of the three corner colours computed here by hand."""
    verts = [[-0.9, -0.8, 0.0], [0.9, -0.7, 0.0], [0.1, 0.9, 0.0]]
    normals = unit([[0.3, -0.2, 1.0], [-0.4, 0.1, 1.0], [0.0, 0.5, 0.8]])
    spec, images, mesh = render_triangle(tmp_path, "GOURAUD", verts, normals)
    mat, sun = spec["material"], spec["lights"][0]
    L = unit(np.asarray(sun["matrix_world"])[:3, 2])
    e = np.array([0.0, 0.0, 1.0])
    corner = []
    for nk in unit(mesh["corner_normals"][0]):
        ndl = nk @ L
        spec_lobe = max(0.0, (2 * ndl * nk - L) @ e) ** 5.0 if ndl > 0 else 0.0
        corner.append(np.array(mat["ambient"]) + np.array(mat["diffuse"]) * max(ndl, 0.0)
                      + np.array(mat["specular"]) * spec_lobe)
    tris = np.array([verts], dtype=np.float64)
    index, bary, _ = ortho_raycast(ortho_pixel_points(spec["camera"], 24, 24), tris)
    mask = index >= 0
    want = np.einsum("hwk,kc->hwc", bary, np.array(corner))
    check(images[0].rgb, want, mask)


def test_zero_terms_are_left_out(tmp_path):
    """k_s = 0 and k_a = 0: the shader holds no specular or ambient code, and the picture is the
    diffuse term alone (sun over a plane: c k_d n·L)."""
    mat = material("PHONG", ambient=(0, 0, 0), specular=(0, 0, 0))
    sun = light("Sun", "SUN", euler_matrix(0.3, 0.2, 0.1), (1.0, 1.0, 1.0), 1.0)
    spec = {"mesh": plane(), "material": mat, "camera": ortho_camera(), "lights": [sun],
            "resolution": [4, 4]}
    images, source, _ = render(tmp_path, spec)
    for absent in ("k_s", "k_a", "pow(", "exponent", "phong_study_phong_base", "amb +="):
        assert absent not in source
    L = unit(np.asarray(sun["matrix_world"])[:3, 2])
    check(images[0].rgb, np.array(mat["diffuse"]) * L[2])


def test_compile_error_is_reported_with_the_compilers_message(tmp_path):
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps({"compile_error": True}))
    result = run_script(SCRIPT, [str(spec_path), str(tmp_path)], capture=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    message = (tmp_path / "compile_error.txt").read_text()
    assert "material 'Broken' did not compile" in message
    assert "undefined_thing" in message
