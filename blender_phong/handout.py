"""The scene handout: a study scene as plain files any student renderer can read.

``write_handout(scene, DIR)`` writes, for students, ``DIR/scene.json`` (the matrices of the
lecture's chain p' = D P C⁻¹ M p, the lights, the model and the materials;
``docs/handout-format.md``), ``DIR/meshes/NAME.obj`` (triangles, object space, corner normals)
and ``DIR/README.md`` (the conventions in plain words); for the instructor only, the reference
images in the sibling folder ``DIR-instructor/`` (never inside DIR: a folder handed out whole
must not carry the answer).

``load_handout(DIR)`` reads the student files back into a :class:`blender_phong.scene.Scene`
(the camera rebuilt from P, checked to give P again), so the grader judges exactly what the
students were given, from nothing else.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import transform
from .scene import Camera, Light, Material, MeshObject, RenderInfo, Scene, SceneError

FORMAT = "phong-study-handout"
VERSION = 1

#: The instructor's folder beside the handout folder DIR: DIR.parent / (DIR.name + SUFFIX).
INSTRUCTOR_SUFFIX = "-instructor"

#: A matrix read back from a handout must equal the one its parameters rebuild to this relative
#: precision (JSON keeps float64 exactly; the rebuild costs a few ulps).
MATRIX_AGREEMENT = 1e-9

FLAT_POINTS = ("centroid", "first_vertex")
SPECULAR_MODELS = ("phong", "blinn")


class HandoutError(SceneError):
    """A scene cannot be handed out, or a handout file is invalid; the message says why."""


@dataclass
class Handout:
    """A handout read by :func:`load_handout`.

    scene : the evaluator's Scene (one material per handout object, in the handout's order)
    path : the handout's scene.json; folder : its folder
    doc : the parsed scene.json
    width, height : the image size; specular : "phong" or "blinn"
    object_names : the handout objects' names, in order (scene.objects has the same)
    """

    scene: Scene
    path: Path
    doc: dict
    width: int
    height: int
    specular: str
    object_names: tuple
    cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def folder(self):
        return self.path.parent

    @property
    def instructor_folder(self):
        """Where :func:`write_handout` put the references (it may not exist)."""
        return instructor_folder(self.folder)


def instructor_folder(out_dir):
    out_dir = Path(out_dir)
    return out_dir.parent / (out_dir.absolute().name + INSTRUCTOR_SUFFIX)


# ---------------------------------------------------------------------------------------------
# writing


def _refusals(scene):
    """Why ``scene`` cannot be handed out (the handout format has no such thing), or []."""
    out = []
    for light in scene.lights:
        if light.type == "SPOT":
            out.append(f"light {light.name!r} is a spot light (the handout has point and "
                       f"directional lights only)")
        if light.attenuation is not None:
            out.append(f"light {light.name!r} has attenuation (the handout's formula has none)")
    models = {m.specular_model for m in scene.materials}
    if len(models) > 1:
        out.append("materials use both the Phong and the Blinn specular model (the handout has "
                   "one model)")
    return out


def _file_stem(name, taken):
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "object"
    base, k = stem, 2
    while stem.lower() in taken:
        stem, k = f"{base}_{k}", k + 1
    taken.add(stem.lower())
    return stem


def _orthonormal_camera(C):
    """C with its axes normalised: a camera's scale does not zoom it (camera_inverse)."""
    C = np.array(C, dtype=np.float64)
    C[:3, :3] /= np.linalg.norm(C[:3, :3], axis=0)
    return C


def _parts(scene):
    """The handout objects: (name, MeshObject, material, triangle selection) — an object with
    several materials becomes one handout object per material it uses."""
    parts = []
    for ob in scene.objects:
        mats = ob.triangle_materials
        used = list(dict.fromkeys(mats.tolist()))
        for mi in used:
            name = ob.name if len(used) == 1 else f"{ob.name}.{scene.materials[mi].name}"
            parts.append((name, ob, scene.materials[mi], np.flatnonzero(mats == mi)))
    return parts


def _obj_text(ob, sel, rotate):
    """OBJ text of triangles ``sel`` of ``ob``: positions, one unit normal per corner, faces
    ``a//na b//nb c//nc``. A stored normal without a direction becomes the face normal in object
    space (the evaluator falls back to it). ``rotate``: corners (a, b, c) written as (c, a, b),
    so a last provoking corner becomes the first."""
    tris = ob.triangles[sel]
    cn = np.array(ob.corner_normals[sel], dtype=np.float64)
    p = ob.positions
    face = np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])
    flen = np.linalg.norm(face, axis=1)
    face = np.where(flen[:, None] > 0, face / np.where(flen > 0, flen, 1.0)[:, None],
                    (0.0, 0.0, 1.0))
    clen = np.linalg.norm(cn, axis=2)
    from .tolerances import DEGENERATE_NORMAL_SQ

    bad = clen ** 2 < DEGENERATE_NORMAL_SQ
    cn = np.where(bad[..., None], face[:, None, :], cn / np.where(bad, 1.0, clen)[..., None])
    if rotate:
        tris = tris[:, [2, 0, 1]]
        cn = cn[:, [2, 0, 1]]
    used, local = np.unique(tris, return_inverse=True)
    local = local.reshape(tris.shape)
    lines = ["# Phong Study handout mesh: object space, triangles, one normal per corner"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in p[used].tolist()]
    lines += [f"vn {x!r} {y!r} {z!r}" for x, y, z in cn.reshape(-1, 3).tolist()]
    for t, (a, b, c) in enumerate(local.tolist()):
        k = 3 * t + 1
        lines.append(f"f {a + 1}//{k} {b + 1}//{k + 1} {c + 1}//{k + 2}")
    return "\n".join(lines) + "\n"


def handout_doc(scene, mesh_names):
    """The handout's scene.json as a dict (``mesh_names``: one file stem per handout object)."""
    cam = scene.camera
    w, h = cam.size
    lights = []
    for light in scene.lights:
        colour = [float(x) for x in light.radiance]
        if light.type == "SUN":
            lights.append({"type": "directional", "direction": [float(x) for x in
                                                                light.direction],
                           "color": colour})
        else:
            lights.append({"type": "point", "position": [float(x) for x in light.position],
                           "color": colour})
    objects = []
    for (name, ob, material, _), stem in zip(_parts(scene), mesh_names):
        objects.append({
            "name": name, "mesh": f"meshes/{stem}.obj", "M": _rows(ob.matrix_world),
            "shading": material.shading,
            "flat_point": "first_vertex" if material.flat_at == "provoking" else "centroid",
            "material": {"ka": [float(x) for x in material.ambient],
                         "kd": [float(x) for x in material.diffuse],
                         "ks": [float(x) for x in material.specular],
                         "p": float(material.exponent)}})
    models = {m.specular_model for m in scene.materials} or {"phong"}
    return {
        "format": FORMAT, "version": VERSION,
        "image": {"width": int(w), "height": int(h)},
        "background": [float(x) for x in scene.render.background],
        "camera": {"C": _rows(_orthonormal_camera(cam.matrix_world)),
                   "P": _rows(transform.P_matrix(cam)), "D": _rows(transform.D_matrix(cam)),
                   "position": [float(x) for x in cam.position]},
        "lights": lights,
        "model": {"specular": models.pop(), "ambient": "per_light"},
        "objects": objects,
    }


def _rows(m):
    return [[float(x) for x in row] for row in np.asarray(m, dtype=np.float64)]


def write_handout(scene: Scene, out_dir: Path, *, reference: bool = True) -> Path:
    """Write the handout of ``scene`` into ``out_dir`` (made if needed): scene.json, meshes/,
    README.md; with ``reference`` also the instructor's references in
    :func:`instructor_folder` (reference.exr, linear float with AOVs; reference.png, 8-bit
    sRGB; reference-linear.png, 8-bit linear). Raises :class:`HandoutError` naming what the
    handout format cannot say (spot lights, attenuation, mixed specular models). Returns the
    path of scene.json."""
    reasons = _refusals(scene)
    if reasons:
        raise HandoutError("cannot hand out this scene: " + "; ".join(reasons))
    out_dir = Path(out_dir)
    parts = _parts(scene)
    taken: set = set()
    stems = [_file_stem(name, taken) for name, *_ in parts]
    doc = handout_doc(scene, stems)
    (out_dir / "meshes").mkdir(parents=True, exist_ok=True)
    for (_, ob, material, sel), stem in zip(parts, stems):
        text = _obj_text(ob, sel, rotate=material.flat_at == "provoking")
        (out_dir / "meshes" / f"{stem}.obj").write_text(text, encoding="utf-8")
    path = out_dir / "scene.json"
    path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    (out_dir / "README.md").write_text(readme_text(doc), encoding="utf-8")
    if reference:
        write_references(load_handout(path), instructor_folder(out_dir))
    return path


def write_references(handout, folder):
    """The evaluator's image of ``handout`` into ``folder``: reference.exr (linear float32 with
    the ambient/diffuse/specular AOVs), reference.png (8-bit sRGB), reference-linear.png
    (8-bit linear) and reference.pfm (linear float, bottom row first). Returns the paths."""
    from . import compare, imageio
    from .evaluate import evaluate

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ev = evaluate(handout.scene)
    handout.cache["evaluation"] = ev
    out = [folder / "reference.exr", folder / "reference.png", folder / "reference-linear.png",
           folder / "reference.pfm"]
    imageio.write_exr(out[0], ev.image, compare.evaluation_aovs(ev))
    imageio.write_png(out[1], ev.image)
    imageio.write_png(out[2], ev.image, encode=False)
    write_pfm(out[3], ev.image)
    (folder / "README.md").write_text(
        "# Instructor only: do not hand this folder out\n\n"
        f"References of the handout `{handout.folder.name}/` (the evaluator's image of its "
        f"scene.json): `reference.exr` (linear float32, with ambient/diffuse/specular "
        f"layers), `reference.pfm` (linear, bottom row first), `reference.png` (8-bit sRGB), "
        f"`reference-linear.png` (8-bit linear).\n\nGrade a student's image with "
        f"`blender-phong grade {handout.folder.name} IMAGE` (docs/grading.md).\n",
        encoding="utf-8")
    return out


def write_pfm(path, image):
    """Write linear (H, W, 3) ``image`` (top row first) as a colour PFM: its specification's
    row order, bottom row first; little-endian float32."""
    arr = np.ascontiguousarray(np.asarray(image, dtype="<f4")[::-1])
    h, w = arr.shape[:2]
    with open(path, "wb") as f:
        f.write(f"PF\n{w} {h}\n-1.0\n".encode("ascii"))
        f.write(arr.tobytes())


# ---------------------------------------------------------------------------------------------
# reading


def _need(d, name, keys, optional=()):
    if not isinstance(d, dict):
        raise HandoutError(f"{name}: expected an object, got {type(d).__name__}")
    missing = [k for k in keys if k not in d]
    if missing:
        raise HandoutError(f"{name}: missing {', '.join(missing)} (docs/handout-format.md)")
    unknown = [k for k in d if k not in keys and k not in optional]
    if unknown:
        raise HandoutError(f"{name}: unknown key(s) {', '.join(unknown)} "
                           f"(docs/handout-format.md)")


def _vec(value, name, n=3):
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise HandoutError(f"{name}: expected {n} numbers") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise HandoutError(f"{name}: expected {n} finite numbers, got {value!r:.60}")
    return arr


def _mat(value, name):
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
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
    :class:`HandoutError` naming the field."""
    path = Path(path)
    if path.is_dir():
        path = path / "scene.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise HandoutError(f"{path}: no such handout (give the folder `blender-phong handout` "
                           f"wrote, or its scene.json)") from None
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
    background = _vec(doc["background"], "background")
    cam = doc["camera"]
    _need(cam, "camera", ("C", "P", "D", "position"))
    C, P, D = (_mat(cam[k], f"camera.{k}") for k in "CPD")
    camera = camera_from_matrices(C, P, D, w, h)
    if not np.allclose(_vec(cam["position"], "camera.position"), C[:3, 3], rtol=1e-12,
                       atol=1e-12):
        raise HandoutError("camera.position: expected the translation of C")
    model = doc["model"]
    _need(model, "model", ("specular", "ambient"))
    if model["specular"] not in SPECULAR_MODELS:
        raise HandoutError(f"model.specular: expected 'phong' or 'blinn', got "
                           f"{model['specular']!r:.40}")
    if model["ambient"] != "per_light":
        raise HandoutError(f"model.ambient: expected 'per_light', got {model['ambient']!r:.40}")
    if not isinstance(doc["lights"], list) or not isinstance(doc["objects"], list):
        raise HandoutError("lights, objects: expected lists")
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
        mesh = _mesh_path(path.parent, d["mesh"], f"{name}.mesh")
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
    scene = Scene(camera=camera, lights=lights, materials=materials, objects=objects,
                  render=RenderInfo(engine="evaluator", aa_samples=1, background=background))
    return Handout(scene=scene, path=path, doc=doc, width=w, height=h,
                   specular=model["specular"], object_names=tuple(names))


def _mesh_path(folder, rel, name):
    if not isinstance(rel, str) or not rel or rel.startswith("/") or ".." in Path(rel).parts:
        raise HandoutError(f"{name}: expected a path inside the handout folder, like "
                           f"'meshes/NAME.obj'")
    return folder / rel


# ---------------------------------------------------------------------------------------------
# the students' README


def readme_text(doc):
    """DIR/README.md: what the student's program must compute, in plain words."""
    w, h = doc["image"]["width"], doc["image"]["height"]
    objects = "\n".join(f"| {o['name']} | `{o['mesh']}` | {o['shading']} | {o['flat_point']} |"
                        for o in doc["objects"])
    lights = ", ".join(f"{x['type']}" for x in doc["lights"]) or "none"
    return f"""# Rendering assignment: flat, Gouraud and Phong shading

Render the scene in `scene.json` with your own program and hand in one image of
**{w} × {h}** pixels. It is graded pixel by pixel against the formula below
(`blender-phong grade`): every pixel must be right, except that where a pixel centre lies
within 0.01 pixel of a triangle edge either triangle is accepted.

## The files

- `scene.json`: the image size, the background colour, the camera's matrices C, P and D, the
  lights ({lights}), the specular model (`"{doc['model']['specular']}"`) and the objects.
  Every 4×4 matrix is a list of 4 rows, for column vectors.
- `meshes/*.obj`: each object's triangles in object space: `v x y z` vertices, `vn x y z`
  normals, faces `f a//na b//nb c//nc` (1-based vertex // normal indices, one normal per
  corner).

| object | mesh | shading | flat_point |
|---|---|---|---|
{objects}

## Where a point lands: p' = D P C⁻¹ M p

M takes object space to world space, C⁻¹ world to camera space (the camera looks down its
−z axis, +y up), P camera space to normalised device coordinates (OpenGL: [−1, 1]³ inside the
view volume, divide by w), D device coordinates to window coordinates: x to the right in
[0, {w}], **y up** in [0, {h}], origin at the **bottom-left** corner, z in [0, 1].

## Which pixel is which

Your image file's first row is the **top** row. The pixel in column i (from the left,
0 … {w - 1}) and row j (from the top, 0 … {h - 1}) is sampled at its **centre**, window
coordinates (i + 0.5, {h} − j − 0.5). Take one sample per pixel: the nearest triangle whose
projection covers the centre (smallest depth); where none does, the background colour.

## The formula (all in world space)

    I = Σ over lights l of  c_l · ( k_a + k_d · max(n·L, 0) + k_s · max(R·e, 0)^p )

- c_l is the light's `color`; `ka`, `kd`, `ks`, `p` are the object's material; the ambient
  term is added **once per light** (`"ambient": "per_light"`).
- L is the unit vector from the point **towards the light**: normalise(position − point) for
  a point light, the given `direction` for a directional light.
- e is the unit vector from the point **towards the camera**: normalise(camera position −
  point) — not the camera's axis.
- R = 2 (n·L) n − L{' (the Phong model)' if doc['model']['specular'] == 'phong' else ''}.
  With `"specular": "blinn"` use max(n·h, 0)^p instead, h = normalise(L + e).
- **No specular where n·L ≤ 0** (the light is behind the surface there), and clamp before
  the power: max(R·e, 0)^p. p = 0 gives k_s on the whole lit side.

## Normals

- A corner normal (`vn`) goes to world space by the **normal matrix (M⁻¹)ᵀ** (not by M: a
  non-uniform scale would tilt it), then is **normalised**.
- The face normal of a triangle p0 p1 p2 (object space) is n_f = normalise((M⁻¹)ᵀ ((p1 − p0) ×
  (p2 − p0))): counter-clockwise corners seen from the front.

## The three modes

- **flat**: evaluate the formula once per triangle, at the triangle's centroid (the mean of
  its three world-space corners) with n_f (`flat_point: "centroid"`), or at its **first**
  corner with that corner's normal (`flat_point: "first_vertex"`, OpenGL's flat with the first
  vertex provoking). Every pixel of the triangle gets that colour.
- **gouraud**: evaluate the formula at each corner (world position, its normal), then
  interpolate the three colours across the triangle **perspective-correctly** (the
  barycentric coordinates of the point the pixel sees in 3D, not in screen space).
- **phong**: interpolate the corner normals perspective-correctly with the same barycentric
  coordinates, **renormalise**, and evaluate the formula at the point the pixel sees. Where a
  pixel sees the back of a triangle (n_f · e < 0), flip the normal towards the viewer.

## What to hand in

One image, {w} × {h}, RGB (an alpha channel is ignored), first row the top row, in one of:

- **linear float**: OpenEXR (`.exr`, half or float), or PFM (`.pfm`, as its specification
  says: **bottom row first**, which is what PFM writers do) — the values of the formula as
  they are, not clipped, no sRGB;
- **8-bit PNG** (or PPM) in **sRGB** (the default): each channel round(255 · srgb(min(max(I,
  0), 1))) with the sRGB curve srgb(x) = 12.92 x for x ≤ 0.0031308, else 1.055 x^(1/2.4) −
  0.055 — round to nearest, do not truncate; or 8-bit **linear** (round(255 · clip(I))) if
  you say so when you hand it in (`--encoding linear`). 16-bit PNG likewise.

A float image is judged to 1e-4 in linear values; an 8-bit image to half a step of 255 plus
the 1e-4 carried through the sRGB curve, so a correct render always passes and any channel off
by two steps fails.
"""
