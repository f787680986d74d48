"""Reading a scene handout back into a :class:`blender_phong.scene.Scene`: the camera rebuilt
from P and D (and checked to give them again), the OBJ meshes, every field checked with an error
that names it (``docs/handout-format.md``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from . import limits, transform
from .handout_format import (
    FLAT_POINTS,
    FORMAT,
    MATRIX_AGREEMENT,
    MAX_JSON_BYTES,
    OBJ_BYTES_FACTOR,
    SPECULAR_MODELS,
    VERSION,
    Handout,
    HandoutError,
)
from .scene import Camera, Light, Material, MeshObject, RenderInfo, Scene, SceneError, _fields


def _need(d, name, keys, optional=()):
    _fields(d, name, keys, optional, doc="docs/handout-format.md", error=HandoutError)


def _vec(value, name, n=3):
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise HandoutError(f"{name}: expected {n} finite numbers") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise HandoutError(f"{name}: expected {n} finite numbers, got {value!r:.60}")
    return arr


def _mat(value, name):
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise HandoutError(f"{name}: expected a 4x4 matrix (4 rows of 4 numbers)") from None
    if arr.shape != (4, 4) or not np.all(np.isfinite(arr)):
        raise HandoutError(f"{name}: expected a 4x4 matrix of finite numbers (4 rows of 4)")
    return arr


def _close(a, b):
    scale = max(float(np.abs(b).max()), 1e-300)
    return float(np.abs(a - b).max()) <= MATRIX_AGREEMENT * scale


def camera_from_matrices(C, P, D, width, height):
    """The Blender-style :class:`Camera` whose P and D are the given ones (sensor fit
    horizontal, pixel aspect from the frustum's shape). Raises :class:`HandoutError` when P is
    not an OpenGL perspective or orthographic projection, D not the viewport of the image, or
    C not a rotation and a translation."""
    R = C[:3, :3]
    if not np.allclose(C[3], (0, 0, 0, 1)) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
            or np.linalg.det(R) < 0:
        raise HandoutError("camera.C: expected a rotation and a translation (orthonormal axes, "
                           "right-handed, last row 0 0 0 1)")
    ortho = P[3, 2] == 0.0 and P[3, 3] == 1.0
    persp = P[3, 2] == -1.0 and P[3, 3] == 0.0
    if not (ortho or persp) or P[0, 0] <= 0 or P[1, 1] <= 0:
        raise HandoutError("camera.P: expected an OpenGL perspective (last row 0 0 -1 0) or "
                           "orthographic (last row 0 0 0 1) projection")
    with np.errstate(all="ignore"):  # a degenerate P gives inf or NaN: refused just below
        if persp:
            a, b = P[2, 2], P[2, 3]
            near, far = b / (a - 1.0), b / (a + 1.0)
            wx, wy = 2 * near / P[0, 0], 2 * near / P[1, 1]
            cx, cy = P[0, 2] * wx / 2, P[1, 2] * wy / 2
        else:
            span = -2.0 / P[2, 2]
            total = -P[2, 3] * span
            near, far = (total - span) / 2, (total + span) / 2
            wx, wy = 2 / P[0, 0], 2 / P[1, 1]
            cx, cy = -P[0, 3] * wx / 2, -P[1, 3] * wy / 2
    if not (0 < near < far) or not all(map(math.isfinite, (near, far, wx, wy, cx, cy))):
        raise HandoutError(f"camera.P: its clip planes are not 0 < near < far (near {near:g}, "
                           f"far {far:g})")
    sensor = 36.0
    kw = dict(type="PERSP" if persp else "ORTHO", sensor_fit="HORIZONTAL", sensor_width=sensor,
              sensor_height=sensor, clip_start=near, clip_end=far, resolution_x=width,
              resolution_y=height, shift_x=cx / wx, shift_y=cy / wx, pixel_aspect_x=1.0,
              pixel_aspect_y=wy * width / (height * wx))
    if persp:
        kw["lens"] = sensor * near / wx
    else:
        kw["ortho_scale"] = wx
    try:
        camera = Camera(matrix_world=C, **kw)
    except SceneError as exc:
        raise HandoutError(f"camera: {exc}") from None
    if not _close(transform.P_matrix(camera), P):
        raise HandoutError("camera.P: not a projection this grader can reproduce (an OpenGL "
                           "frustum or orthographic box with entries P[0][1] = P[1][0] = 0)")
    if not _close(transform.D_matrix(camera), D):
        raise HandoutError(f"camera.D: expected the viewport of a {width}x{height} image "
                           f"(x to [0, {width}], y up to [0, {height}], z to [0, 1])")
    return camera


def _axis_matrix(towards):
    """A sun's world matrix whose +Z axis points along ``towards`` (unit)."""
    z = towards / np.linalg.norm(towards)
    helper = np.array((0.0, 1.0, 0.0)) if abs(z[1]) < 0.9 else np.array((1.0, 0.0, 0.0))
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2] = x, np.cross(z, x), z
    return M


def read_obj(path):
    """(positions (n, 3), triangles (m, 3), corner normals (m, 3, 3)) from a handout OBJ:
    ``v``, ``vn`` and triangular ``f a//na b//nb c//nc`` (``a/t/na`` also read). Raises
    :class:`HandoutError` naming the line."""
    v, vn, faces = [], [], []
    try:
        size = Path(path).stat().st_size
        # parsed into Python lists, a byte of OBJ text costs at most ~ OBJ_BYTES_FACTOR bytes
        if (msg := limits.memory_refusal(f"{path}: reading its {size / 2**20:.0f} MiB",
                                         size * OBJ_BYTES_FACTOR)) is not None:
            raise HandoutError(msg)
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise HandoutError(f"{path}: cannot read the mesh ({exc})") from None
    for number, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            if parts[0] == "v":
                v.append([float(x) for x in parts[1:4]])
            elif parts[0] == "vn":
                vn.append([float(x) for x in parts[1:4]])
            elif parts[0] == "f":
                if len(parts) != 4:
                    raise ValueError("faces must be triangles")
                corners = []
                for c in parts[1:]:
                    bits = c.split("/")
                    if len(bits) != 3 or not bits[2]:
                        raise ValueError("each corner needs a normal (a//na)")
                    corners.append((int(bits[0]) - 1, int(bits[2]) - 1))
                faces.append(corners)
        except ValueError as exc:
            raise HandoutError(f"{path}:{number}: {exc}") from None
    if not faces:
        raise HandoutError(f"{path}: no faces")
    f = np.asarray(faces, dtype=np.int64)
    pos = np.asarray(v, dtype=np.float64).reshape(-1, 3)
    nor = np.asarray(vn, dtype=np.float64).reshape(-1, 3)
    if f[..., 0].min() < 0 or f[..., 0].max() >= len(pos) or f[..., 1].min() < 0 \
            or f[..., 1].max() >= len(nor):
        raise HandoutError(f"{path}: a face refers to a vertex or normal that is not there")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(nor))):
        raise HandoutError(f"{path}: non-finite coordinates")
    return pos, f[..., 0].copy(), nor[f[..., 1]]


def load_handout(path: Path) -> Handout:
    """Read a handout (its folder or its scene.json) → :class:`Handout`. Raises
    :class:`HandoutError` naming the field (the fields in the order the format lists them)."""
    path, doc = _read_doc(path)
    w, h, background, camera = _image_and_camera(doc)
    model = _model(doc)
    if not isinstance(doc["lights"], list) or not isinstance(doc["objects"], list):
        raise HandoutError("lights, objects: expected lists")
    lights = _lights(doc)
    materials, objects, names = _objects(doc, path.parent, model)
    scene = Scene(camera=camera, lights=lights, materials=materials, objects=objects,
                  render=RenderInfo(engine="evaluator", aa_samples=1, background=background))
    return Handout(scene=scene, path=path, doc=doc, width=w, height=h,
                   specular=model["specular"], object_names=tuple(names))


def _read_doc(path):
    """(the scene.json's path, its parsed document), its format, version and image size
    checked."""
    path = Path(path)
    if path.is_dir():
        path = path / "scene.json"
    try:
        if path.stat().st_size > MAX_JSON_BYTES:
            raise HandoutError(f"{path}: larger than a handout's scene.json can be (at most "
                               f"{MAX_JSON_BYTES // 2**20} MiB: the meshes belong in the OBJ "
                               f"files)")
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise HandoutError(f"{path}: no such handout (give the folder `blender-phong handout` "
                           f"wrote, or its scene.json)") from None
    except HandoutError:
        raise
    except RecursionError:
        raise HandoutError(f"{path}: nested too deeply to be a handout") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise HandoutError(f"{path}: not a handout scene.json ({exc})") from None
    _need(doc, "handout", ("format", "version", "image", "background", "camera", "lights",
                           "model", "objects"))
    if doc["format"] != FORMAT:
        raise HandoutError(f"format: expected {FORMAT!r}, got {doc['format']!r:.60}")
    if doc["version"] != VERSION:
        raise HandoutError(f"version: this grader reads version {VERSION}, the file is "
                           f"{doc['version']!r:.20}")
    _need(doc["image"], "image", ("width", "height"))
    w, h = doc["image"]["width"], doc["image"]["height"]
    if not all(isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= 65536
               for x in (w, h)):
        raise HandoutError("image: width and height must be whole numbers from 1 to 65536")
    return path, doc


def _image_and_camera(doc):
    """(width, height, background (3,), Camera) of a handout's document."""
    w, h = doc["image"]["width"], doc["image"]["height"]
    background = _vec(doc["background"], "background")
    cam = doc["camera"]
    _need(cam, "camera", ("C", "P", "D", "position"))
    C, P, D = (_mat(cam[k], f"camera.{k}") for k in "CPD")
    camera = camera_from_matrices(C, P, D, w, h)
    if not np.allclose(_vec(cam["position"], "camera.position"), C[:3, 3], rtol=1e-12,
                       atol=1e-12):
        raise HandoutError("camera.position: expected the translation of C")
    return w, h, background, camera


def _model(doc):
    """The handout's lighting model (its specular model; the ambient term per light)."""
    model = doc["model"]
    _need(model, "model", ("specular", "ambient"))
    if model["specular"] not in SPECULAR_MODELS:
        raise HandoutError(f"model.specular: expected 'phong' or 'blinn', got "
                           f"{model['specular']!r:.40}")
    if model["ambient"] != "per_light":
        raise HandoutError(f"model.ambient: expected 'per_light', got {model['ambient']!r:.40}")
    return model


def _lights(doc):
    """The handout's point and directional lights as ``scene.Light`` s."""
    lights = []
    for i, d in enumerate(doc["lights"]):
        name = f"lights[{i}]"
        kind = d.get("type") if isinstance(d, dict) else None
        if kind == "point":
            _need(d, name, ("type", "position", "color"))
            M = np.eye(4)
            M[:3, 3] = _vec(d["position"], f"{name}.position")
            lights.append(Light(name=f"light {i}", type="POINT", matrix_world=M,
                                color=_vec(d["color"], f"{name}.color")))
        elif kind == "directional":
            _need(d, name, ("type", "direction", "color"))
            direction = _vec(d["direction"], f"{name}.direction")
            if abs(np.linalg.norm(direction) - 1.0) > 1e-9:
                raise HandoutError(f"{name}.direction: expected a unit vector")
            lights.append(Light(name=f"light {i}", type="SUN",
                                matrix_world=_axis_matrix(direction),
                                color=_vec(d["color"], f"{name}.color")))
        else:
            raise HandoutError(f"{name}.type: expected 'point' or 'directional'")
    return lights


def _objects(doc, folder, model):
    """(materials, mesh objects, names) of the handout's objects, their OBJ meshes read from
    ``folder``: one material per object."""
    materials, objects, names = [], [], []
    for i, d in enumerate(doc["objects"]):
        name = f"objects[{i}]"
        _need(d, name, ("name", "mesh", "M", "shading", "flat_point", "material"))
        if not isinstance(d["name"], str) or d["name"] in names:
            raise HandoutError(f"{name}.name: expected a unique string")
        if d["shading"] not in ("flat", "gouraud", "phong"):
            raise HandoutError(f"{name}.shading: expected 'flat', 'gouraud' or 'phong'")
        if d["flat_point"] not in FLAT_POINTS:
            raise HandoutError(f"{name}.flat_point: expected 'centroid' or 'first_vertex'")
        m = d["material"]
        _need(m, f"{name}.material", ("ka", "kd", "ks", "p"))
        mesh = _mesh_path(folder, d["mesh"], f"{name}.mesh")
        pos, tris, normals = read_obj(mesh)
        if d["flat_point"] == "first_vertex":
            # the evaluator's provoking corner is the last: (a, b, c) → (b, c, a), same winding
            tris, normals = tris[:, [1, 2, 0]], normals[:, [1, 2, 0]]
        p = m["p"]
        if isinstance(p, bool) or not isinstance(p, (int, float)):
            raise HandoutError(f"{name}.material.p: expected a number")
        materials.append(Material(
            name=d["name"], ambient=_vec(m["ka"], f"{name}.material.ka"),
            diffuse=_vec(m["kd"], f"{name}.material.kd"),
            specular=_vec(m["ks"], f"{name}.material.ks"), exponent=float(p),
            specular_model=model["specular"], shading=d["shading"],
            flat_at="provoking" if d["flat_point"] == "first_vertex" else "centroid"))
        objects.append(MeshObject(name=d["name"], matrix_world=_mat(d["M"], f"{name}.M"),
                                  positions=pos, triangles=tris, corner_normals=normals,
                                  materials=[i]))
        names.append(d["name"])
    return materials, objects, names


def _mesh_path(folder, rel, name):
    if not isinstance(rel, str) or not rel or rel.startswith("/") or ".." in Path(rel).parts:
        raise HandoutError(f"{name}: expected a path inside the handout folder, like "
                           f"'meshes/NAME.obj'")
    return folder / rel
