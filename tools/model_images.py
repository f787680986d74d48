"""The pictures of docs/model.md: what breaks without each convention of the model.

    python -m tools.model_images [OUT_DIR]      # default docs/img/model

Each picture is two tiles of one small scene, evaluated without Blender: on the left with the
model as ``blender_phong`` defines it (the same pixels as ``blender_phong.evaluate``, which
tests/test_model_images.py checks), on the right with one convention deliberately broken. The
broken variants live only here: :func:`formula` is a second, switchable implementation of the
formula in ``blender_phong.lighting`` (point and sun lights, no attenuation), tested equal to it
with every switch in its right position; :func:`render` is a per-pixel pipeline on the
evaluator's own rasteriser whose normals, eye vectors, interpolation and flat shading point can
each be switched to a wrong one.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from blender_phong import hit_vectors, meshgen, raster, shading, transform
from blender_phong.demo import look_at, sun_matrix, trs
from blender_phong.imageio import srgb_encode, write_png
from blender_phong.lighting import Terms, dot, normalize
from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "img" / "model"
#: Size of one tile (px) and the gap between the two tiles of a picture.
TILE = (200, 150)
GAP = 6

#: Every switch of :func:`formula` and :func:`render`, in its right position.
RIGHT = dict(clamp_diffuse=True, clamp_specular=True, specular_unlit=False, zero_power=1.0,
             ambient_per_light=True, normals="inverse_transpose", eye="per_point",
             interpolation="perspective", flat_at="centroid", display="srgb")


def formula(points, n, e, material, lights, *, clamp_diffuse=True, clamp_specular=True,
            specular_unlit=False, zero_power=1.0, ambient_per_light=True):
    """Σ_l c_l (k_a + k_d max(n·L, 0) + k_s max(R·e, 0)^p), with switches to break it.

    points, n, e : (k, 3) float64 world positions, unit normals, unit vectors to the viewer
    material : scene.Material (Phong specular model); lights : scene.Light list (POINT, SUN,
        no attenuation)
    clamp_diffuse : max(n·L, 0) (False: n·L as it is, negative on the unlit side)
    clamp_specular : max(R·e, 0) before the power (False: the raw R·e; NaN for a fractional p)
    specular_unlit : also give specular where n·L ≤ 0
    zero_power : what 0^0 is (1 is the convention; 0 makes p = 0 a disc)
    ambient_per_light : c_l k_a inside the sum (False: k_a once, whatever the lights)
    returns : Terms, each (k, 3) float64 linear RGB
    """
    k_a, k_d, k_s = (np.asarray(x, dtype=np.float64) for x in
                     (material.ambient, material.diffuse, material.specular))
    p = float(material.exponent)
    out = Terms(*(np.zeros((len(points), 3)) for _ in range(3)))
    if not ambient_per_light:
        out.ambient[:] = k_a
    for light in lights:
        if light.attenuation is not None or light.type not in ("POINT", "SUN"):
            raise ValueError(f"{light.name}: the model pictures use point and sun lights only")
        L = (np.broadcast_to(light.direction, points.shape) if light.type == "SUN"
             else normalize(light.position - points))
        c = np.asarray(light.radiance, dtype=np.float64)
        if ambient_per_light:
            out.ambient[:] += c * k_a
        ndl = dot(n, L)
        lit = ndl > 0
        out.diffuse[:] += c * k_d * (np.maximum(ndl, 0.0) if clamp_diffuse else ndl)[:, None]
        base = dot(2.0 * ndl[:, None] * n - L, e)
        if clamp_specular:
            base = np.clip(base, 0.0, 1.0)
        with np.errstate(invalid="ignore"):
            spec = np.where(base == 0.0, zero_power if p == 0 else 0.0, np.power(base, p))
        if not specular_unlit:
            spec = np.where(lit, spec, 0.0)
        out.specular[:] += c * k_s * spec[:, None]
    return out


def _geometry(scene, normals):
    geom = shading.prepare(scene)
    if normals == "inverse_transpose":
        return geom
    if normals != "M":
        raise ValueError(f"normals: {normals!r}")
    # the mistake: normals transformed like points (by M's 3×3), then normalised
    corner = [normalize(ob.corner_normals @ np.asarray(ob.matrix_world)[:3, :3].T)
              for ob in scene.objects]
    return dataclasses.replace(geom, corner_normal=np.concatenate(corner))


def _eye(scene, points, eye):
    if eye == "per_point":
        return hit_vectors.eye_vectors(scene.camera, points)
    if eye != "constant":
        raise ValueError(f"eye: {eye!r}")
    # the mistake: one e for the whole image, the camera's axis (as if the viewer were far)
    return np.broadcast_to(scene.camera.view_axis, points.shape)


def render(scene, **switches):
    """The scene's image (H, W, 3) float64 linear RGB, black background, with ``switches``
    (those of :data:`RIGHT`; any left out are right). One material per scene."""
    s = {**RIGHT, **switches}
    formula_switches = {k: s[k] for k in ("clamp_diffuse", "clamp_specular", "specular_unlit",
                                          "zero_power", "ambient_per_light")}
    (material,) = scene.materials
    geom = _geometry(scene, s["normals"])
    cam = scene.camera
    rast = raster.rasterize(cam, geom.soup)
    tri = rast.triangle.reshape(-1)[rast.hit_pixel]
    bary = rast.hit_barycentric
    if s["interpolation"] == "affine":
        # the mistake: screen-space (2D) weights. From the 3D ones b_i and each corner's
        # depth w_i, the 2D weights are s_i = b_i w_i / Σ b_j w_j.
        corners = transform.transform_points(transform.camera_inverse(cam.matrix_world),
                                             geom.soup.world[tri])
        w = -corners[..., 2]
        bary = bary * w / np.sum(bary * w, axis=1, keepdims=True)
    elif s["interpolation"] != "perspective":
        raise ValueError(f"interpolation: {s['interpolation']!r}")

    def shade(points, normals):
        return formula(points, normals, _eye(scene, points, s["eye"]), material,
                       scene.lights, **formula_switches).total

    if material.shading == "phong":
        n, _ = hit_vectors.phong_normals(cam, geom, tri, bary, rast.hit_position)
        colour = shade(rast.hit_position, n)
    elif material.shading == "gouraud":
        corner = shade(geom.soup.world[tri].reshape(-1, 3),
                       geom.corner_normal[tri].reshape(-1, 3)).reshape(-1, 3, 3)
        colour = np.einsum("kc,kcx->kx", bary, corner)
    else:
        world = geom.soup.world[tri]
        if s["flat_at"] == "centroid":
            colour = shade(world.mean(axis=1), geom.face_normal[tri])
        elif s["flat_at"] == "corner":
            # the mistake: lit at one corner (the last, OpenGL's provoking vertex) with the
            # face normal, so each facet shows the light of its corner, not of its middle
            colour = shade(world[:, 2], geom.face_normal[tri])
        else:
            raise ValueError(f"flat_at: {s['flat_at']!r}")
    h, w = rast.triangle.shape
    image = np.zeros((h * w, 3))
    image[rast.hit_pixel] = colour
    return image.reshape(h, w, 3)


def display(image, how="srgb"):
    """Display values in [0, 1]: the sRGB transfer (right) or the linear values as they are."""
    if how == "srgb":
        return srgb_encode(image)
    if how != "linear":
        raise ValueError(f"display: {how!r}")
    return np.clip(np.nan_to_num(image, nan=0.0), 0.0, 1.0)


# --- the scenes -----------------------------------------------------------------------------------

def _camera(C, lens=50.0):
    return Camera(matrix_world=C, lens=lens, resolution_x=TILE[0], resolution_y=TILE[1])


def _sphere(M=None, segments=48, rings=24, shading_mode="phong"):
    mesh = meshgen.uv_sphere(segments, rings)
    return MeshObject(name="Sphere", matrix_world=trs() if M is None else M,
                      positions=mesh.positions, triangles=mesh.triangles,
                      corner_normals=mesh.corner_normals, materials=[0])


def _scene(objects, lights, material, C=None, lens=50.0):
    C = look_at((0.0, -5.0, 0.0), (0.0, 0.0, 0.0)) if C is None else C
    return Scene(camera=_camera(C, lens), lights=lights, materials=[material], objects=objects,
                 render=RenderInfo(engine="evaluator"))


def _material(shading_mode="phong", exponent=30.0, ambient=(0.04, 0.04, 0.05),
              diffuse=(0.2, 0.45, 0.8), specular=(0.6, 0.6, 0.6)):
    return Material(name="Study", ambient=list(ambient), diffuse=list(diffuse),
                    specular=list(specular), exponent=exponent, shading=shading_mode)


def _point(name, at, colour=(1.0, 1.0, 1.0), intensity=1.0):
    return Light(name=name, type="POINT", matrix_world=trs(at), color=list(colour),
                 intensity=intensity)


def _sun(name, towards, colour=(1.0, 1.0, 1.0), intensity=1.0):
    return Light(name=name, type="SUN", matrix_world=sun_matrix(towards), color=list(colour),
                 intensity=intensity)


def _plane(size, subdivisions=1):
    mesh = meshgen.plane(size, subdivisions)
    return MeshObject(name="Plane", matrix_world=trs(), positions=mesh.positions,
                      triangles=mesh.triangles, corner_normals=mesh.corner_normals,
                      materials=[0])


def scenes():
    """name → (scene, the wrong switches): one picture each, in docs/model.md's order."""
    key_fill = [_sun("Key", (-1.0, -0.1, 0.3)), _sun("Fill", (1.0, -0.3, 0.0), (0.6, 0.6, 0.6))]
    low = look_at((0.0, -2.4, 0.9), (0.0, 0.6, -0.7))
    return {
        # two suns from either side: the key's negative n·L eats the fill's light
        "clamp-diffuse": (_scene([_sphere()], key_fill, _material(specular=(0, 0, 0))),
                          dict(clamp_diffuse=False)),
        # light behind the camera, p = 4: unclamped (R·e)^4 glows where R·e ≈ −1, at the rim
        "clamp-specular": (_scene([_sphere()], [_point("Key", (0.3, -6.0, 0.4))],
                                  _material(exponent=4.0)),
                           dict(clamp_specular=False)),
        # light behind the sphere, off to one side: R·e > 0 on the unlit side near the terminator
        "specular-unlit": (_scene([_sphere()], [_sun("Back", (0.35, 1.0, 0.25))],
                                  _material(exponent=6.0)),
                           dict(specular_unlit=True)),
        # p = 0: x⁰ = 1 gives k_s on the whole lit side; 0⁰ = 0 leaves a disc with a hard edge
        "p-zero": (_scene([_sphere()], [_sun("Key", (-0.6, -1.0, 0.6))],
                          _material(exponent=0.0, specular=(0.3, 0.3, 0.3))),
                   dict(zero_power=0.0)),
        # a shiny floor under a point light, seen close: one e for the image moves the highlight
        "eye-per-point": (_scene([_plane(6.0, 8)], [_point("Key", (0.8, 0.6, 0.9))],
                                 _material(exponent=60.0),
                                 C=look_at((0.0, -2.2, 1.3), (0.0, 0.3, 0.0)), lens=24.0),
                          dict(eye="constant")),
        # an ellipsoid: normals by M tilt towards the long axis
        "normals-inverse-transpose": (
            _scene([_sphere(trs(scale=(0.5, 1.0, 1.4), rotation_z=0.7))],
                   [_point("Key", (2.5, -3.0, 3.0))], _material(exponent=40.0)),
            dict(normals="M")),
        # two warm lights from behind, upper left: the ambient of each is c_l k_a, so the unlit
        # side is warm and as bright as Σ c_l makes it; k_a alone is grey
        "ambient-per-light": (
            _scene([_sphere()],
                   [_sun("Warm", (-1.0, 0.4, 0.5), (1.0, 0.55, 0.25)),
                    _sun("Top", (-0.3, 0.7, 1.0), (0.9, 0.45, 0.2))],
                   _material(ambient=(0.12, 0.12, 0.12), diffuse=(0.5, 0.5, 0.5),
                             specular=(0, 0, 0))),
            dict(ambient_per_light=False)),
        # Gouraud on a floor of two triangles seen low and close, a light near its far corner
        "perspective-correct": (
            _scene([_plane(4.0, 1)], [_point("Key", (1.8, 1.8, 0.25))],
                   _material("gouraud", specular=(0, 0, 0), diffuse=(0.8, 0.8, 0.8)),
                   C=low, lens=18.0),
            dict(interpolation="affine")),
        # flat shading of a coarse sphere: lit at the centroid, or at one corner
        "flat-centroid": (_scene([_sphere(segments=12, rings=6)],
                                 [_point("Key", (2.5, -3.0, 3.0))], _material("flat")),
                          dict(flat_at="corner")),
        # the linear values straight to the screen: too dark, a hard terminator
        "srgb": (_scene([_sphere()], [_point("Key", (2.5, -3.0, 3.0))], _material()),
                 dict(display="linear")),
    }


def picture(scene, wrong):
    """The right tile and the wrong one side by side: (H, W + GAP + W, 3) display values."""
    right = display(render(scene))
    how = wrong.get("display", "srgb")
    bad = display(render(scene, **{k: v for k, v in wrong.items() if k != "display"}), how)
    h, w = right.shape[:2]
    sheet = np.full((h, 2 * w + GAP, 3), 0.5)
    sheet[:, :w], sheet[:, w + GAP:] = right, bad
    return sheet


def main(argv):
    out = Path(argv[0]) if argv else OUT
    out.mkdir(parents=True, exist_ok=True)
    for name, (scene, wrong) in scenes().items():
        path = out / f"{name}.png"
        write_png(str(path), picture(scene, wrong), encode=False)
        print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
