"""Writing a scene handout: the students' files (scene.json, the OBJ meshes, README.md) and
the instructor's references beside them (``docs/handout-format.md``).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from . import transform
from .handout_format import FORMAT, VERSION, HandoutError, instructor_folder
from .handout_read import load_handout
from .scene import Scene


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


def write_handout(scene: Scene, out_dir: Path, *, reference: bool = True,
                  progress=None) -> Path:
    """Write the handout of ``scene`` into ``out_dir`` (made if needed): scene.json, meshes/,
    README.md; with ``reference`` also the instructor's references in
    :func:`instructor_folder` (reference.exr, linear float with AOVs; reference.png, 8-bit
    sRGB; reference-linear.png, 8-bit linear). Raises :class:`HandoutError` naming what the
    handout format cannot say (spot lights, attenuation, mixed specular models). Returns the
    path of scene.json. ``progress``: evaluate()'s callback for the references' evaluation."""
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
        write_references(load_handout(path), instructor_folder(out_dir), progress)
    return path


def write_references(handout, folder, progress=None):
    """The evaluator's image of ``handout`` into ``folder``: reference.exr (linear float32 with
    the ambient/diffuse/specular AOVs), reference.png (8-bit sRGB), reference-linear.png
    (8-bit linear) and reference.pfm (linear float, bottom row first). Returns the paths."""
    from . import compare, imageio
    from .evaluate import evaluate

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ev = evaluate(handout.scene, progress=progress)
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
