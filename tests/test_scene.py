"""Scene model: every validation error names its field; JSON + NPZ round-trips exactly."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from blender_phong import SCHEMA_VERSION
from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene, SceneError


def tri_object(name="Tri", **kw):
    return MeshObject(name=name, matrix_world=np.eye(4),
                      positions=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], triangles=[[0, 1, 2]],
                      corner_normals=np.tile([0.0, 0.0, 1.0], (1, 3, 1)), **kw)


def small_scene():
    C = np.eye(4)
    C[2, 3] = 5
    L = np.eye(4)
    L[:3, 3] = [1, 2, 3]
    return Scene(camera=Camera(matrix_world=C, resolution_x=64, resolution_y=48),
                 lights=[Light(matrix_world=L, name="Key", attenuation=[1, 0.1, 0.01]),
                         Light(matrix_world=np.eye(4), type="SUN", name="Sun",
                               color=[1, 0.9, 0.8], intensity=0.5)],
                 materials=[Material(name="A"), Material(name="B", specular_model="blinn",
                                                         shading="flat", exponent=0.0)],
                 objects=[tri_object("T1"), tri_object("T2", materials=[1])],
                 render=RenderInfo(engine="cycles", aa_samples=4))


def test_round_trip_is_exact(tmp_path):
    s = small_scene()
    path = s.save(tmp_path / "scene.json")
    assert (tmp_path / "scene.npz").exists()
    t = Scene.load(path)
    assert t.to_json_dict() == s.to_json_dict()
    for a, b in zip(s.objects, t.objects):
        for name in ("positions", "triangles", "corner_normals", "material_index"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            assert getattr(a, name).dtype == getattr(b, name).dtype


def test_json_is_plain_and_versioned(tmp_path):
    small_scene().save(tmp_path / "scene.json")
    doc = json.loads((tmp_path / "scene.json").read_text())
    assert doc["schema"] == "phong-study-scene"
    assert doc["schema_version"] == SCHEMA_VERSION
    assert doc["arrays"] == "scene.npz"


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: Material(exponent=-1), "exponent"),
        (lambda: Material(exponent=float("nan")), "exponent"),
        (lambda: Material(diffuse=[0.5, float("inf"), 0]), "diffuse"),
        (lambda: Material(ambient=[0.5, 0.5]), "ambient"),
        (lambda: Material(specular=[-0.1, 0, 0]), "specular"),
        (lambda: Material(specular_model="cook"), "specular_model"),
        (lambda: Material(shading="smooth"), "shading"),
        (lambda: Light(matrix_world=np.eye(3)), "matrix_world"),
        (lambda: Light(matrix_world=np.eye(4), intensity=-1), "intensity"),
        (lambda: Light(matrix_world=np.eye(4), type="AREA"), "type"),
        (lambda: Light(matrix_world=np.eye(4), type="SUN", attenuation=[1, 0, 0]),
         "attenuation"),
        (lambda: Light(matrix_world=np.eye(4), attenuation=[0, 1, 0]), "attenuation"),
        (lambda: Camera(matrix_world=np.diag([1, 1, 0, 1.0])), "matrix_world"),
        (lambda: Camera(matrix_world=np.full((4, 4), np.nan)), "matrix_world"),
        (lambda: Camera(matrix_world=np.eye(4), resolution_x=0), "resolution_x"),
        (lambda: Camera(matrix_world=np.eye(4), resolution_x=1, resolution_percentage=50),
         "resolution_percentage"),
        (lambda: Camera(matrix_world=np.eye(4), lens=0), "lens"),
        (lambda: Camera(matrix_world=np.eye(4), clip_start=2, clip_end=1), "clip_end"),
        (lambda: Camera(matrix_world=np.eye(4), sensor_fit="FILL"), "sensor_fit"),
        (lambda: Camera(matrix_world=np.eye(4), type="PANO"), "type"),
        (lambda: tri_object(material_index=[3]), "material_index"),
        (lambda: MeshObject("X", np.eye(4), [[0, 0, 0]], [[0, 1, 2]], np.zeros((1, 3, 3))),
         "triangles"),
        (lambda: MeshObject("X", np.eye(4), np.zeros((3, 2)), [[0, 1, 2]], np.zeros((1, 3, 3))),
         "positions"),
        (lambda: MeshObject("X", np.eye(4), np.zeros((3, 3)), [[0, 1, 2]], np.zeros((2, 3, 3))),
         "corner_normals"),
        (lambda: MeshObject("X", np.eye(4), np.full((3, 3), np.nan), [[0, 1, 2]],
                            np.zeros((1, 3, 3))), "positions"),
        (lambda: MeshObject("X", np.eye(4), np.zeros((3, 3)), [[0.5, 1, 2]],
                            np.zeros((1, 3, 3))), "triangles"),
        (lambda: RenderInfo(aa_samples=3), "aa_samples"),
    ],
)
def test_validation_names_the_field(make, field):
    with pytest.raises(SceneError, match=field):
        make()


def write(tmp_path, doc):
    p = tmp_path / "scene.json"
    p.write_text(json.dumps(doc))
    return p


def test_newer_schema_version_is_refused_with_the_version_it_reads(tmp_path):
    s = small_scene()
    s.save(tmp_path / "scene.json")
    doc = json.loads((tmp_path / "scene.json").read_text())
    doc["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(SceneError, match=rf"version {SCHEMA_VERSION + 1}.*reads version"):
        Scene.load(write(tmp_path, doc))


def test_missing_field_unknown_field_and_bad_json(tmp_path):
    small_scene().save(tmp_path / "scene.json")
    doc = json.loads((tmp_path / "scene.json").read_text())
    del doc["camera"]["lens"]
    with pytest.raises(SceneError, match="camera: missing field.*lens"):
        Scene.load(write(tmp_path, doc))
    doc = json.loads(json.dumps(doc))
    doc["camera"]["lens"] = 50
    doc["camera"]["lense"] = 50
    with pytest.raises(SceneError, match="unknown field.*lense"):
        Scene.load(write(tmp_path, doc))
    (tmp_path / "bad.json").write_text("{ not json")
    with pytest.raises(SceneError, match="not valid JSON"):
        Scene.load(tmp_path / "bad.json")
    with pytest.raises(SceneError, match="no such scene file"):
        Scene.load(tmp_path / "absent.json")


def test_npz_that_would_need_pickle_is_refused(tmp_path):
    small_scene().save(tmp_path / "scene.json")
    arrays = dict(np.load(tmp_path / "scene.npz"))
    arrays["objects.0.positions"] = np.array([object()] * 9, dtype=object).reshape(3, 3)
    np.savez(tmp_path / "scene.npz", **arrays)
    with pytest.raises(SceneError, match="pickle"):
        Scene.load(tmp_path / "scene.json")


def test_missing_or_corrupt_npz(tmp_path):
    small_scene().save(tmp_path / "scene.json")
    (tmp_path / "scene.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(SceneError, match="not a valid NPZ"):
        Scene.load(tmp_path / "scene.json")
    (tmp_path / "scene.npz").unlink()
    with pytest.raises(SceneError, match="missing"):
        Scene.load(tmp_path / "scene.json")


def test_scene_level_checks():
    s = small_scene()
    with pytest.raises(SceneError, match="index 5"):
        Scene(camera=s.camera, lights=[], materials=s.materials,
              objects=[tri_object(materials=[5])])
    with pytest.raises(SceneError, match="unique"):
        Scene(camera=s.camera, lights=[], materials=s.materials,
              objects=[tri_object(), tri_object()])


# ---- property-based round trip ---------------------------------------------------------------

coord = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
col = hnp.arrays(np.float64, (3,), elements=st.floats(0, 1e4, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(3, 20), m=st.integers(1, 30), data=st.data(), ka=col, kd=col, ks=col,
       p=st.floats(0, 1e6, allow_nan=False), shading=st.sampled_from(["flat", "gouraud", "phong"]),
       angle=st.floats(-math.pi, math.pi))
def test_round_trip_of_random_scenes(tmp_path_factory, n, m, data, ka, kd, ks, p, shading,
                                     angle):
    pos = data.draw(hnp.arrays(np.float64, (n, 3), elements=coord))
    tris = data.draw(hnp.arrays(np.int64, (m, 3), elements=st.integers(0, n - 1)))
    normals = data.draw(hnp.arrays(np.float64, (m, 3, 3), elements=st.floats(-1, 1)))
    M = np.eye(4)
    M[:2, :2] = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    scene = Scene(camera=Camera(matrix_world=np.eye(4)), lights=[Light(matrix_world=M)],
                  materials=[Material(ambient=ka, diffuse=kd, specular=ks, exponent=p,
                                      shading=shading)],
                  objects=[MeshObject("O", M, pos, tris, normals)])
    folder = tmp_path_factory.mktemp("rt")
    back = Scene.load(scene.save(folder / "scene.json"))
    assert back.to_json_dict() == scene.to_json_dict()
    np.testing.assert_array_equal(back.objects[0].positions, pos)
    np.testing.assert_array_equal(back.objects[0].corner_normals, normals)
    np.testing.assert_array_equal(back.objects[0].triangles, tris)


# --- bad input, round two (docs/bad-input.md)
# ------------------------------------------------------------


def saved(tmp_path, edit=None):
    """small_scene() saved to tmp_path; ``edit(doc)`` changes its JSON first. Returns the path."""
    path = small_scene().save(tmp_path / "scene.json")
    if edit is not None:
        doc = json.loads(path.read_text())
        edit(doc)
        path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("text, fragment", [
    ('{"schema": "a", "schema": "b"}', "the key 'schema' appears twice"),
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"schema_version": ' + "9" * 5000 + "}", "not a valid scene file"),
])
def test_json_that_python_cannot_take_at_face_value(tmp_path, text, fragment):
    (tmp_path / "scene.json").write_text(text)
    with pytest.raises(SceneError, match=fragment):
        Scene.load(tmp_path / "scene.json")


def test_an_integer_too_large_for_a_float_names_its_field(tmp_path):
    def edit(doc):
        doc["camera"]["lens"] = 10 ** 400
    with pytest.raises(SceneError, match="camera.lens: expected a finite number, got an integer "
                                         "of 401 digits"):
        Scene.load(saved(tmp_path, edit))


@pytest.mark.parametrize("arrays, fragment", [
    ("../scene.npz", "expected the name of a file beside the scene file"),
    ("/dev/zero", "expected the name of a file beside the scene file"),
    ("sub/scene.npz", "expected the name of a file beside the scene file"),
    ("", "expected the name of a file beside the scene file"),
    ("..", "expected the name of a file beside the scene file"),
    ("elsewhere.npz", "leads outside the scene's folder"),
    ("fifo.npz", "is not a regular file"),
])
def test_the_arrays_file_must_be_beside_the_json(tmp_path, arrays, fragment):
    import os

    folder = tmp_path / "study"
    folder.mkdir()
    outside = tmp_path / "outside.npz"
    small_scene().save(tmp_path / "outside.json")
    (folder / "elsewhere.npz").symlink_to(outside)
    os.mkfifo(folder / "fifo.npz")

    def edit(doc):
        doc["arrays"] = arrays
    path = small_scene().save(folder / "scene.json")
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneError, match=fragment):
        Scene.load(path)


def _npy(shape, dtype="<f8", data=b""):
    """A .npy file's bytes: a valid header declaring ``shape``, then ``data``."""
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False,
                                               "shape": tuple(shape)})
    return buf.getvalue() + data


def rewrite_npz(path, members):
    """Rewrite the NPZ at ``path`` with {array name: .npy bytes} in place of its own members."""
    import io
    import zipfile

    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    with zipfile.ZipFile(path, "w") as zf:
        for key, value in arrays.items():
            buf = io.BytesIO()
            np.save(buf, value)
            zf.writestr(key + ".npy", members.get(key, buf.getvalue()))


def test_an_npz_member_declaring_terabytes_is_refused_from_its_header(tmp_path):
    path = saved(tmp_path)
    # 24 TB declared, no data
    rewrite_npz(tmp_path / "scene.npz", {"objects.0.positions": _npy((10 ** 12, 3))})
    assert (tmp_path / "scene.npz").stat().st_size < 5000
    with pytest.raises(SceneError, match=r"scene.npz: its arrays needs 2.24e\+04 GiB"):
        Scene.load(path)


def test_an_unused_npz_member_is_never_read(tmp_path):
    import zipfile

    path = saved(tmp_path)
    # a member the scene does not use, declaring 24 TB and holding nothing: never read
    with zipfile.ZipFile(tmp_path / "scene.npz", "a") as zf:
        zf.writestr("unused.npy", _npy((10 ** 12, 3)))
    assert len(Scene.load(path).objects) == 2


def test_an_object_array_is_refused_from_its_header(tmp_path):
    path = saved(tmp_path)
    rewrite_npz(tmp_path / "scene.npz", {"objects.1.triangles": _npy((3,), "|O")})
    with pytest.raises(SceneError, match="objects.1.triangles.npy' holds Python objects"):
        Scene.load(path)


def test_attenuation_errors_speak_of_attenuation():
    with pytest.raises(SceneError, match=r"attenuation: expected finite numbers for "
                                         r"\[k_c, k_l, k_q\]"):
        Light(matrix_world=np.eye(4), attenuation=[1.0, float("nan"), 0.0])
    with pytest.raises(SceneError, match=r"attenuation: expected \[k_c, k_l, k_q\] >= 0"):
        Light(matrix_world=np.eye(4), attenuation=[1.0, -1.0, 0.0])


def test_the_formula_bound_is_where_float64_would_overflow():
    # k_a + k_d + k_s = 1 + 0 + 0 and one light: the bound is c_l / k_c exactly.
    from blender_phong import limits

    mat = Material(ambient=[1, 1, 1], diffuse=[0, 0, 0], specular=[0, 0, 0])
    ok = Light(matrix_world=np.eye(4), intensity=limits.FORMULA_MAX)
    assert limits.formula_bound([ok], [mat]) == limits.FORMULA_MAX
    Scene(camera=Camera(matrix_world=np.eye(4)), lights=[ok], materials=[mat], objects=[])
    over = Light(matrix_world=np.eye(4), intensity=limits.FORMULA_MAX, color=[1, 1, 1.001])
    with pytest.raises(SceneError, match="can reach 9e\\+307, more than float64 holds"):
        Scene(camera=Camera(matrix_world=np.eye(4)), lights=[over], materials=[mat],
              objects=[])
    # a tiny k_c multiplies the light: 1 / 1e-310 overflows on its own
    tiny = Light(matrix_world=np.eye(4), attenuation=[1e-310, 0.0, 0.0])
    assert limits.formula_bound([tiny], [mat]) == math.inf
    # an infinite light on black materials is inf · 0 = NaN in the evaluator: refused too
    black = Material(ambient=[0, 0, 0], diffuse=[0, 0, 0], specular=[0, 0, 0])
    assert limits.formula_bound([tiny], [black]) == math.inf


def test_at_the_formula_bound_the_evaluator_stays_finite():
    # The derived bound is tight enough to matter and safe: a scene right at it evaluates to a
    # finite image whose brightest value is the bound itself (n·L = 1 and k_a = k_d at the
    # pixel facing a light straight above it, no specular).
    from blender_phong import limits, meshgen
    from blender_phong.evaluate import evaluate

    L = np.eye(4)
    L[:3, 3] = [0, 0, 3]
    big = limits.FORMULA_MAX / 2
    mat = Material(ambient=[1, 1, 1], diffuse=[1, 1, 1], specular=[0, 0, 0], exponent=1)
    plane = meshgen.plane(2.0, 1)
    C = np.eye(4)
    C[2, 3] = 5
    scene = Scene(camera=Camera(matrix_world=C, resolution_x=9, resolution_y=9),
                  lights=[Light(matrix_world=L, intensity=big)], materials=[mat],
                  objects=[MeshObject("P", np.eye(4), plane.positions, plane.triangles,
                                      plane.corner_normals)])
    assert limits.formula_bound(scene.lights, scene.materials) == limits.FORMULA_MAX
    image = evaluate(scene).image
    assert np.all(np.isfinite(image))
    assert image.max() == pytest.approx(limits.FORMULA_MAX, rel=1e-12)


@pytest.mark.parametrize("scale", [1e95, 1e101])
def test_world_coordinates_within_the_bound_evaluate_finite(scale):
    # Every position scaled by `scale` (camera, light, vertices): below MAX_COORDINATE
    # (8.1e101) the image is finite and is the same picture as at scale 1 (perspective and the
    # formula are scale-free). The vertices are scaled, not M, so the normals stay unit.
    from blender_phong import limits, meshgen
    from blender_phong.evaluate import evaluate

    assert scale < limits.MAX_COORDINATE

    def scene_at(k):
        C = np.eye(4)
        C[:3, 3] = [0.1 * k, 0.05 * k, 5 * k]
        L = np.eye(4)
        L[:3, 3] = [k, 2 * k, 4 * k]
        m = meshgen.uv_sphere(12, 6)
        return Scene(camera=Camera(matrix_world=C, clip_start=0.1 * k, clip_end=8 * k,
                                   resolution_x=40, resolution_y=30),
                     lights=[Light(matrix_world=L)], materials=[Material()],
                     objects=[MeshObject("S", np.eye(4), m.positions * k, m.triangles,
                                         m.corner_normals)])
    far, near = evaluate(scene_at(scale)), evaluate(scene_at(1.0))
    assert np.all(np.isfinite(far.image))
    assert np.array_equal(far.coverage, near.coverage)
    assert np.allclose(far.image, near.image, atol=1e-9)


def test_world_coordinates_beyond_the_bound_are_refused():
    from blender_phong import limits

    M = np.diag([1e102, 1e102, 1e102, 1.0])
    with pytest.raises(SceneError, match=r"objects\['Tri'\].positions \(after matrix_world\): a "
                                         r"coordinate reaches 1e\+102, more than the 8.1e\+101"):
        MeshObject("Tri", M, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]],
                   np.tile([0.0, 0.0, 1.0], (1, 3, 1)))
    far = np.eye(4)
    far[0, 3] = 2 * limits.MAX_COORDINATE
    with pytest.raises(SceneError, match=r"camera.matrix_world \(position\)"):
        Camera(matrix_world=far)
    with pytest.raises(SceneError, match=r"lights\['Light'\].matrix_world \(position\)"):
        Light(matrix_world=far)


@pytest.mark.parametrize("make, fragment", [
    (lambda: Camera(matrix_world=np.eye(4), resolution_x=65537),
     "camera.resolution_x: expected an integer <= 65536"),
    (lambda: Camera(matrix_world=np.eye(4), resolution_x=40000, resolution_percentage=200),
     "is 80000x2160, more than 65536 pixels a side"),
    (lambda: Camera(matrix_world=np.eye(4), resolution_y=10 ** 20),
     "camera.resolution_y: expected an integer <= 65536"),
    (lambda: RenderInfo(aa_samples=8192), "more than the 4096"),
    (lambda: Camera(matrix_world=np.diag([1e-110, 1e-110, 1e-110, 1.0])), "zero scale"),
])
def test_sizes_are_bounded(make, fragment):
    with pytest.raises(SceneError, match=fragment):
        make()


def test_a_large_scale_is_not_mistaken_for_a_zero_one():
    # det = 1e600 overflows float64; the matrix itself is fine.
    ob = tri_object()
    ob2 = MeshObject("Big", np.diag([1e200, 1e200, 1e200, 1.0]), ob.positions * 1e-150,
                     ob.triangles, ob.corner_normals)
    assert np.isfinite(ob2.matrix_world).all()


@pytest.mark.parametrize("aa", [1, 4])
def test_the_memory_check_before_a_render_is_the_evaluators_own_estimate(aa):
    # limits.evaluation_refusal (used before Blender renders) must refuse exactly where
    # evaluate.check_memory (used before evaluating) would: the same estimate.
    from blender_phong import limits
    from blender_phong.limits import estimate_bytes

    scene = small_scene()
    scene.render = RenderInfo(engine="cycles", aa_samples=aa)
    need = estimate_bytes(scene)
    w, h = scene.camera.size
    tris = sum(len(ob.triangles) for ob in scene.objects)
    assert limits.evaluation_refusal(w, h, tris, aa, cap=need) is None
    assert "needs" in limits.evaluation_refusal(w, h, tris, aa, cap=need - 1)
