"""A small independent renderer of a handout, as a student would write one: numpy only, from
scene.json and the OBJ files alone (it imports nothing from blender_phong), with each of the
grader's catalogued mistakes as a switch.

It rasterises in screen space (edge functions of the projected corners, perspective-correct
barycentrics from 1/w, a z-buffer) — a different method from the evaluator's camera-space ray
test — and shades in float32, as a GPU would.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: The mistakes this renderer can make (the grader's names for them).
MISTAKES = (
    "normals-by-M", "not-renormalised", "blinn-for-phong", "unclamped-diffuse",
    "unclamped-specular", "specular-unlit", "constant-eye", "lights-in-camera-space",
    "ambient-once", "no-ambient", "no-diffuse", "no-specular", "integer-centres",
    "flat-first-vertex", "gouraud-for-flat", "phong-for-flat", "flat-for-gouraud",
    "phong-for-gouraud", "flat-for-phong", "gouraud-for-phong", "flipped",
)


def read_obj(path):
    v, vn, faces = [], [], []
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(x) for x in parts[1:4]])
        elif parts[0] == "vn":
            vn.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            faces.append([[int(i) - 1 for i in c.split("//")] for c in parts[1:4]])
    f = np.array(faces)
    return np.array(v)[f[..., 0]], np.array(vn)[f[..., 1]]   # (m, 3, 3) corners, normals


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def srgb(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def render(folder, mistakes=()):
    """The handout in ``folder`` rendered with ``mistakes`` (names from MISTAKES): (H, W, 3)
    float32 linear RGB, top row first."""
    mistakes = set(mistakes)
    doc = json.loads((Path(folder) / "scene.json").read_text())
    W, H = doc["image"]["width"], doc["image"]["height"]
    cam = doc["camera"]
    C, P, D = (np.array(cam[k], dtype=np.float64) for k in "CPD")
    eye_at = np.array(cam["position"])
    chain = D @ P @ np.linalg.inv(C)
    blinn = (doc["model"]["specular"] == "blinn") != ("blinn-for-phong" in mistakes)
    lights = []
    for light in doc["lights"]:
        if light["type"] == "point":
            pos = np.array(light["position"])
            if "lights-in-camera-space" in mistakes:
                pos = C[:3, :3] @ pos + C[:3, 3]
            lights.append(("point", pos, np.array(light["color"])))
        else:
            d = np.array(light["direction"])
            if "lights-in-camera-space" in mistakes:
                d = C[:3, :3] @ d
            lights.append(("directional", d, np.array(light["color"])))

    # geometry: every triangle in world space with its normals, material and mode
    corners, normals, faces, owner = [], [], [], []
    for k, ob in enumerate(doc["objects"]):
        pos, nor = read_obj(Path(folder) / ob["mesh"])
        M = np.array(ob["M"])
        N = M[:3, :3] if "normals-by-M" in mistakes else np.linalg.inv(M[:3, :3]).T
        corners.append(pos @ M[:3, :3].T + M[:3, 3])
        normals.append(_unit(nor @ N.T))
        faces.append(_unit(np.cross(pos[:, 1] - pos[:, 0], pos[:, 2] - pos[:, 0])
                           @ np.linalg.inv(M[:3, :3])))   # (M⁻¹)ᵀ applied to row vectors
        owner.append(np.full(len(pos), k))
    corners, normals, faces = (np.concatenate(x) for x in (corners, normals, faces))
    owner = np.concatenate(owner)

    # rasterise: pixel (i, j from the top) sampled at window (i + 0.5, H - j - 0.5)
    off = 0.0 if "integer-centres" in mistakes else 0.5
    homo = np.concatenate([corners, np.ones(corners.shape[:2] + (1,))], axis=2) @ chain.T
    wclip = homo[..., 3]
    win = homo[..., :3] / wclip[..., None]
    tri_of = np.full((H, W), -1)
    zbuf = np.full((H, W), np.inf)
    bary = np.zeros((H, W, 3))
    for t in range(len(win)):
        (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = win[t]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area == 0 or np.any(wclip[t] <= 0):
            continue
        i0 = max(int(np.floor(min(x0, x1, x2) - off)), 0)
        i1 = min(int(np.ceil(max(x0, x1, x2) - off)), W - 1)
        r0 = max(int(np.floor(min(y0, y1, y2) - off)), 0)   # window rows, from the bottom
        r1 = min(int(np.ceil(max(y0, y1, y2) - off)), H - 1)
        if i0 > i1 or r0 > r1:
            continue
        xs, ys = np.meshgrid(np.arange(i0, i1 + 1) + off, np.arange(r0, r1 + 1) + off)
        l0 = ((x1 - xs) * (y2 - ys) - (x2 - xs) * (y1 - ys)) / area
        l1 = ((x2 - xs) * (y0 - ys) - (x0 - xs) * (y2 - ys)) / area
        l2 = 1.0 - l0 - l1
        inside = (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        z = l0 * z0 + l1 * z1 + l2 * z2
        rows = H - 1 - (ys - off).astype(int)
        cols = (xs - off).astype(int)
        closer = inside & (z < zbuf[rows, cols]) & (z >= 0) & (z <= 1)
        rr, cc = rows[closer], cols[closer]
        zbuf[rr, cc] = z[closer]
        tri_of[rr, cc] = t
        q = np.stack([l0[closer] / wclip[t, 0], l1[closer] / wclip[t, 1],
                      l2[closer] / wclip[t, 2]], axis=1)
        bary[rr, cc] = q / q.sum(axis=1, keepdims=True)

    f32 = np.float32
    image = np.empty((H, W, 3), f32)
    image[:] = np.array(doc["background"], f32)
    view_axis = _unit(C[:3, 2]).astype(f32)

    def eye(points):
        if "constant-eye" in mistakes or np.all(P[3] == (0, 0, 0, 1)):
            return np.broadcast_to(view_axis, points.shape)
        return _unit(eye_at.astype(f32) - points)

    def formula(points, n, e, mat):
        ka, kd, ks = (np.array(mat[k], f32) for k in ("ka", "kd", "ks"))
        p = f32(mat["p"])
        amb, dif, spe = (np.zeros(points.shape, f32) for _ in range(3))
        for kind, where, colour in lights:
            c = colour.astype(f32)
            L = _unit(where.astype(f32) - points) if kind == "point" else \
                np.broadcast_to(where.astype(f32), points.shape)
            ndl = np.sum(n * L, axis=-1)
            amb += c * ka
            dif += c * kd * (ndl if "unclamped-diffuse" in mistakes
                             else np.maximum(ndl, 0))[..., None]
            if blinn:
                base = np.sum(n * _unit(L + e), axis=-1)
            else:
                base = np.sum((2 * ndl[..., None] * n - L) * e, axis=-1)
            if "unclamped-specular" not in mistakes:
                base = np.maximum(base, 0)
            with np.errstate(invalid="ignore"):
                power = base ** p
            lit = (ndl > 0) | ("specular-unlit" in mistakes)
            spe += c * ks * np.where(lit, power, 0)[..., None]
        if "ambient-once" in mistakes:
            amb = np.broadcast_to(ka, points.shape).copy()
        terms = {"ambient": amb, "diffuse": dif, "specular": spe}
        for name in ("ambient", "diffuse", "specular"):
            if f"no-{name}" in mistakes:
                terms[name] = 0 * terms[name]
        return terms["ambient"] + terms["diffuse"] + terms["specular"]

    swaps = {m.split("-for-")[1]: m.split("-for-")[0] for m in mistakes if "-for-" in m
             and "blinn" not in m}
    for k, ob in enumerate(doc["objects"]):
        mode = swaps.get(ob["shading"], ob["shading"])
        at = (tri_of >= 0) & (owner[np.maximum(tri_of, 0)] == k)
        t = tri_of[at]
        b = bary[at].astype(f32)
        cw, cn = corners[t].astype(f32), normals[t].astype(f32)
        point = np.einsum("kc,kcx->kx", b, cw)
        if mode == "phong":
            e = eye(point)
            n = np.einsum("kc,kcx->kx", b, cn)
            if "not-renormalised" not in mistakes:
                n = _unit(n)
            back = np.sum(faces[t].astype(f32) * e, axis=-1) < 0
            n = np.where(back[:, None], -n, n)
            colour = formula(point, n, e, ob["material"])
        elif mode == "gouraud":
            per = formula(cw, cn, eye(cw), ob["material"])
            colour = np.einsum("kc,kcx->kx", b, per)
        else:
            first = ob["flat_point"] == "first_vertex" or "flat-first-vertex" in mistakes
            where = cw[:, 0] if first else cw.mean(axis=1)
            n = cn[:, 0] if first else faces[t].astype(f32)
            colour = formula(where, n, eye(where), ob["material"])
        image[at] = colour
    if "flipped" in mistakes:
        image = image[::-1].copy()
    return image


def write(path, image, encoding="srgb", bits=8):
    """Write ``image`` (linear, top row first): .exr (float), .pfm (bottom row first), .png
    or .ppm (``bits`` 8 or 16, rounded to nearest, ``encoding`` srgb, linear, or srgb-twice)."""
    import OpenImageIO as oiio

    path = Path(path)
    if path.suffix == ".pfm":
        h, w = image.shape[:2]
        with open(path, "wb") as f:
            f.write(f"PF\n{w} {h}\n-1.0\n".encode())
            f.write(np.ascontiguousarray(image[::-1], "<f4").tobytes())
        return path
    if path.suffix == ".exr":
        data, fmt = np.ascontiguousarray(image, np.float32), oiio.FLOAT
    else:
        shown = {"srgb": srgb, "linear": lambda x: np.clip(x, 0, 1),
                 "srgb-twice": lambda x: srgb(srgb(x))}[encoding](image.astype(np.float64))
        levels = 255 if bits == 8 else 65535
        data = np.round(shown * levels).astype(np.uint8 if bits == 8 else np.uint16)
        fmt = oiio.UINT8 if bits == 8 else oiio.UINT16
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(image.shape[1], image.shape[0], 3, fmt))
    out.write_image(data)
    out.close()
    return path
