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
