"""The hard cases of docs/hard-cases.md, each described once: a builder returning a
:class:`HardCase`.

A case's ``scene(mode)`` is a pure :class:`blender_phong.scene.Scene` with every material set to
``mode`` ("flat", "gouraud" or "phong"; for the several-objects case the modes rotate so each
object sees each mode). The evaluator-side tests evaluate it directly; the Blender runner builds
the same scene in bpy (mesh, custom corner normals, camera, lights, study materials), except that
objects named in ``blender`` are built from the polygon description there (quads, n-gons, sharp
edges, modifiers), because those cases are about Blender's own processing: the evaluator is then
run on what the add-on exports from the evaluated depsgraph.

Images are 160×120: small for CI time (a Cycles study render of one of these takes ~10 ms).
Every pixel is judged, edge pixels included (docs/verdict.md), so no case needs a size chosen
for its edges.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from blender_phong import meshgen, transform, variants
from blender_phong.demo import look_at, trs
from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene

MODES = variants.MODE_NAMES
WIDTH, HEIGHT = 160, 120


@dataclass
class HardCase:
    """One hard case.

    name : identifier (file and test names)
    title, stresses, answer : for docs/hard-cases.md: what it is, what it stresses, and what the
        right answer is
    build : () → Scene, the pure scene (materials' modes are set by :meth:`scene`)
    rotate_modes : several materials with different modes: variant ``mode`` gives material i the
        mode MODES[(MODES.index(mode) + i) % 3]
    blender : object name → Blender-side build spec (see ``scene_import.build_mesh_object``)
    eevee : part of the representative EEVEE subset (values stay ≤ 1 there: EEVEE's film is half
        float, so its absolute tolerance holds only for values ≤ 1)
    bounds : engine → (max abs error, reason): a wider bound than tolerances.py gives, with the
        measured reason; the Blender test enforces it
    check : optional (scene, evaluation, mode) → None, asserts the case's right answer
    probes : (x, y) image pixels (x right, y down from the top-left) the high-precision check
        must include (where the stressed feature is a single point)
    """

    name: str
    title: str
    stresses: str
    answer: str
    build: Callable[[], Scene]
    rotate_modes: bool = False
    blender: dict = field(default_factory=dict)
    eevee: bool = False
    bounds: dict = field(default_factory=dict)
    check: Callable | None = None
    probes: tuple = ()

    def modes_for(self, mode):
        """The shading mode of every material of the scene for variant ``mode``."""
        n = len(self.build_cached().materials)
        if self.rotate_modes:
            k = MODES.index(mode)
            return [MODES[(k + i) % 3] for i in range(n)]
        return [mode] * n

    def build_cached(self):
        if not hasattr(self, "_built"):
            self._built = self.build()
        return self._built

    def scene(self, mode):
        """A fresh pure scene for variant ``mode``."""
        sc = self.build()
        for material, m in zip(sc.materials, self.modes_for(mode)):
            material.shading = m
        return sc


# ---------------------------------------------------------------------------------------------
# building blocks


def _camera(C, **kw):
    kw.setdefault("resolution_x", WIDTH)
    kw.setdefault("resolution_y", HEIGHT)
    return Camera(matrix_world=C, **kw)


def _point(pos, name="Point", color=(1.0, 1.0, 1.0), intensity=1.0):
    return Light(name=name, type="POINT", matrix_world=trs(pos), color=color,
                 intensity=intensity)


def _sun(towards, name="Sun", color=(1.0, 1.0, 1.0), intensity=1.0):
    """A sun whose +Z axis (L, towards the light) is ``towards``, built from exact axes so that
    an axis-aligned ``towards`` stays exactly axis-aligned."""
    z = np.asarray(towards, dtype=np.float64)
    z = z / np.linalg.norm(z)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2] = x, np.cross(z, x), z
    return Light(name=name, type="SUN", matrix_world=M, color=color, intensity=intensity)


def _material(name="Study", ka=0.05, kd=(0.2, 0.5, 0.8), ks=0.5, p=32.0, model="phong"):
    def rgb(v):
        return [float(v)] * 3 if np.isscalar(v) else [float(x) for x in v]
    return Material(name=name, ambient=rgb(ka), diffuse=rgb(kd), specular=rgb(ks),
                    exponent=float(p), specular_model=model)


def _object(name, mesh, M=None, materials=(0,), material_index=None):
    return MeshObject(name=name, matrix_world=np.eye(4) if M is None else M,
                      positions=mesh.positions, triangles=mesh.triangles,
                      corner_normals=mesh.corner_normals, materials=list(materials),
                      material_index=material_index)


def _scene(camera, lights, materials, objects):
    return Scene(camera=camera, lights=lights, materials=materials, objects=objects,
                 render=RenderInfo(engine="evaluator"))


def _sphere(segments=16, rings=8, radius=1.0):
    return meshgen.uv_sphere(segments, rings, radius=radius)


def pixel_ray(camera, x, y):
    """World-space origin and unit direction of the ray through the centre of image pixel (x, y)
    (y down from the top). Construction helper for placing features at pixel centres."""
    w, h = camera.size
    xmin, xmax, ymin, ymax = transform.viewplane(camera)
    X = xmin + (x + 0.5) / w * (xmax - xmin)
    Y = ymin + (h - 1 - y + 0.5) / h * (ymax - ymin)
    C = camera.matrix_world.copy()
    R = C[:3, :3] / np.linalg.norm(C[:3, :3], axis=0)
    if camera.type == "PERSP":
        d = R @ np.array([X / camera.clip_start, Y / camera.clip_start, -1.0])
        return C[:3, 3].copy(), d / np.linalg.norm(d)
    return C[:3, 3] + R @ np.array([X, Y, 0.0]), -R[:, 2]


def _hit_plane_z0(camera, x, y):
    o, d = pixel_ray(camera, x, y)
    return o + (-o[2] / d[2]) * d


def _mirror_light(camera, point, distance):
    """A light position that puts the mirror direction R of the view ray exactly on the viewer
    at ``point`` on the plane z = 0 (normal +Z): the specular peak is at that point."""
    e = camera.position - point
    e /= np.linalg.norm(e)
    L = np.array([-e[0], -e[1], e[2]])
    return point + distance * L


def _plane_objects(size=2.0, subdivisions=4, name="Plane", material=0):
    return _object(name, meshgen.plane(size, subdivisions), materials=(material,))


# ---------------------------------------------------------------------------------------------
# checks: each asserts the case's right answer on an evaluation (named for the doc)


def _covered(ev, obj=None):
    mask = ev.coverage & ~ev.edge
    return mask if obj is None else mask & (ev.object == obj)


def _check_exponent_zero(scene, ev, mode):
    # x⁰ = 1: k_s · c on the whole lit side (diffuse > 0 there), 0 where unlit
    if mode == "gouraud":
        return
    ks = scene.materials[0].specular * scene.lights[0].radiance
    lit = _covered(ev) & (ev.diffuse[..., 2] > 0)
    unlit = _covered(ev) & (ev.diffuse[..., 2] == 0)
    assert lit.sum() > 50 and unlit.sum() > 20
    np.testing.assert_allclose(ev.specular[lit], np.broadcast_to(ks, ev.specular[lit].shape),
                               rtol=0, atol=1e-15)
    assert np.all(ev.specular[unlit] == 0)


def _peak_check(fraction):
    def check(scene, ev, mode):
        ks = scene.materials[0].specular[0] * scene.lights[0].radiance[0]
        peak = ev.specular[..., 0].max()
        assert 0 <= peak <= ks * (1 + 1e-12)
        if mode == "phong":
            # the peak sits on a pixel centre: R·e = 1 there, up to rounding
            assert peak >= fraction * ks
    return check


def _check_fractional(scene, ev, mode):
    if mode != "phong":
        return
    lit = _covered(ev, 0) & (ev.diffuse[..., 2] > 0)
    # lit pixels where R·e < 0: specular exactly 0 (clamped before the fractional pow, no NaN)
    dark = lit & (ev.specular[..., 0] == 0)
    bright = lit & (ev.specular[..., 0] > 0)
    assert dark.sum() > 20 and bright.sum() > 20


def _check_ambient_only(objects=(0,)):
    def check(scene, ev, mode):
        for o in objects:
            px = ev.coverage & (ev.object == o)
            assert px.sum() > 50
            assert np.all(ev.diffuse[px] == 0) and np.all(ev.specular[px] == 0)
            ka = scene.materials[scene.objects[o].materials[0]].ambient
            c = sum(light.radiance for light in scene.lights)
            np.testing.assert_allclose(ev.ambient[px], np.broadcast_to(ka * c,
                                                                       ev.ambient[px].shape),
                                       rtol=1e-15, atol=0)
    return check


def _check_lit_elsewhere(plane=0, other=1):
    inner = _check_ambient_only((plane,))

    def check(scene, ev, mode):
        inner(scene, ev, mode)
        assert (ev.diffuse[..., 0][ev.coverage & (ev.object == other)] > 0.005).sum() > 10
    return check


def _check_grazing(scene, ev, mode):
    px = _covered(ev)
    kd = scene.materials[0].diffuse
    np.testing.assert_allclose(ev.diffuse[px], np.broadcast_to(1e-7 * kd, ev.diffuse[px].shape),
                               rtol=1e-8)
    assert (ev.specular[px][:, 0] > 0.05).sum() > 50      # lit (n·L > 0): the highlight is on


def _check_cancel(scene, ev, mode):
    if mode != "phong":
        return
    # at the centroid the corner normals cancel: the face normal (+Z) is used, so the pixel
    # shows the straight-up normal's colour, which the probe comparison checks against the
    # reference; here: it is finite and lit
    x, y = CANCEL_PROBE
    assert ev.triangle[y, x] == 0 and ev.diffuse[y, x, 0] > 0


def _check_unnormalised(scene, ev, mode):
    from blender_phong.evaluate import evaluate
    unit = _unnormalised(False)
    unit.materials[0].shading = mode
    ref = evaluate(unit)
    np.testing.assert_allclose(ev.image, ref.image, rtol=0, atol=1e-14)


def _check_degenerate(scene, ev, mode):
    degenerate = set(range(2, len(scene.objects[0].triangles)))
    assert not degenerate & set(np.unique(ev.triangle).tolist())


def _check_over_one(scene, ev, mode):
    assert ev.image.max() > 1.0        # no clamping: the sum exceeds 1


def _check_black_light(scene, ev, mode):
    from blender_phong.evaluate import evaluate
    assert np.all(ev.specular == 0)
    without = _black_light(drop_black=True)
    without.materials[0].shading = mode
    np.testing.assert_array_equal(ev.image, evaluate(without).image)


def _check_mid_triangle(scene, ev, mode):
    ks = scene.materials[0].specular[0]
    peak = ev.specular[..., 0][_covered(ev)].max()
    if mode == "phong":
        assert peak >= 0.9 * ks            # Phong shows the highlight
    elif mode == "gouraud":
        assert peak <= 0.02 * ks           # Gouraud misses it: the corners see no highlight


def _check_materials(scene, ev, mode):
    shown = set(np.unique(ev.triangle[_covered(ev)]).tolist())
    mats = scene.objects[0].material_index
    assert {int(mats[t]) for t in shown} == {0, 1, 2}


def _check_modes(scene, ev, mode):
    assert set(np.unique(ev.object[_covered(ev)]).tolist()) == {0, 1, 2}
    assert ev.evaluations["triangles"] and ev.evaluations["corners"] and ev.evaluations["pixels"]


# ---------------------------------------------------------------------------------------------
# the cases


def _sphere_case(p=32.0, ks=0.5, light=(3.0, -1.0, 2.0), ka=0.05, eye=(0.3, -4.0, 1.5),
                 kd=(0.2, 0.5, 0.8)):
    cam = _camera(look_at(eye, (0.0, 0.0, 0.0)), lens=50.0)
    return _scene(cam, [_point(light)], [_material(ka=ka, kd=kd, ks=ks, p=p)],
                  [_object("Sphere", _sphere())])


def exponent_zero():
    return HardCase(
        "exponent_zero", "Exponent 0",
        "pow(0, 0): numpy, GLSL and OSL disagree on 0⁰ at the terminator (three.js #5222)",
        "x⁰ = 1: specular = k_s · c_l on the whole lit side (n·L > 0), 0 on the unlit side",
        lambda: _sphere_case(p=0.0, ks=0.3, light=(3.0, 1.5, 1.0), kd=(0.2, 0.3, 0.4)),
        eevee=True, check=_check_exponent_zero)


#: The pixel whose centre sees the specular peak in the exponent cases.
PEAK_PIXEL = (75, 55)


def _peak_plane(p, ks=0.8):
    cam = _camera(look_at((0.4, -2.5, 2.0), (0.0, 0.0, 0.0)), lens=35.0)
    q = _hit_plane_z0(cam, *PEAK_PIXEL)
    light = _point(_mirror_light(cam, q, 2.5))
    return _scene(cam, [light], [_material(ka=0.02, kd=(0.3, 0.3, 0.3), ks=ks, p=p)],
                  [_plane_objects(4.0, 4)])


def _f32_pow_reason(p, ks):
    # float32 R·e near 1 carries ~2 ulp = 1.2e-7 of error; d(x^p)/dx = p at the peak
    return (f"float32 shading: R·e near 1 is rounded to ~1.2e-7, and x^p amplifies that by p, "
            f"so k_s · p · 1.2e-7 = {ks * p * 1.2e-7:.2g} at the peak")


def exponent_1e4():
    return HardCase(
        "exponent_1e4", "Exponent 1e4",
        "a very narrow highlight: pow underflow, precision of R·e near 1",
        "a highlight a few pixels wide, peak k_s · c at the pixel where R = e; finite everywhere",
        lambda: _peak_plane(1e4),
        bounds={"cycles": (max(1e-4, 3 * 0.8 * 1e4 * 1.2e-7), _f32_pow_reason(1e4, 0.8))},
        check=_peak_check(0.999), probes=(PEAK_PIXEL,))


def exponent_1e6():
    return HardCase(
        "exponent_1e6", "Exponent 1e6",
        "a sub-pixel highlight: (R·e)^1e6 underflows to 0 one pixel off the peak",
        "only the peak pixel lights up (≈ k_s · c), 0 elsewhere; no NaN, no denormal trouble",
        lambda: _peak_plane(1e6),
        bounds={"cycles": (3 * 0.8 * 1e6 * 1.2e-7, _f32_pow_reason(1e6, 0.8))},
        check=_peak_check(0.99), probes=(PEAK_PIXEL,))


def fractional_exponent():
    return HardCase(
        "fractional_exponent", "Fractional exponent where R·e < 0",
        "pow(negative, 0.5) is NaN: the base must be clamped before pow",
        "specular 0 (not NaN) on lit pixels where R·e < 0; (R·e)^0.5 elsewhere",
        lambda: _sphere_case(p=0.5, ks=0.3, light=(4.0, -3.0, 1.0)),
        eevee=True, check=_check_fractional)


def light_behind():
    def build():
        cam = _camera(look_at((0.3, -3.0, 2.5), (0.0, 0.0, 0.0)), lens=35.0)
        return _scene(cam, [_point((0.0, 0.5, -1.0))],
                      [_material(ka=(0.1, 0.05, 0.02), kd=0.8, ks=10.0, p=0.5)],
                      [_plane_objects(3.0, 4)])
    return HardCase(
        "light_behind", "Light behind the surface, strong specular",
        "a highlight leaking onto the unlit side (vispy #2028): R·e > 0 although n·L < 0",
        "ambient only: diffuse = specular = 0 on every pixel, whatever k_s (10) and p (0.5)",
        build, eevee=True, check=_check_ambient_only((0,)))


def grazing_light():
    def build():
        eps = 1e-7
        cam = _camera(look_at((-2.0, -1.5, 1.5), (0.0, 0.0, 0.0)), lens=30.0)
        sun = _sun((math.sqrt(1.0 - eps * eps), 0.0, eps))
        return _scene(cam, [sun], [_material(ka=0.02, kd=1.0, ks=0.5, p=1.0)],
                      [_plane_objects(3.0, 4)])
    return HardCase(
        "grazing_light", "Grazing light, n·L = 1e-7",
        "the lit/unlit switch at n·L ≈ 0 and the precision of a tiny diffuse term",
        "diffuse = 1e-7 · k_d · c exactly (relative 1e-8); the surface counts as lit, so the "
        "specular (R·e)^1 is on",
        build, check=_check_grazing)


def _light_in_plane(light_pos):
    cam = _camera(look_at((0.5, -3.0, 2.2), (0.0, 0.0, 0.3)), lens=35.0)
    sphere = _object("Sphere", _sphere(12, 6, radius=0.4), trs((0.3, 0.4, 0.45)), materials=(1,))
    return _scene(cam, [_point(light_pos)],
                  [_material("Floor", ka=0.1, kd=0.7, ks=0.5, p=8.0),
                   _material("Ball", ka=0.05, kd=(0.8, 0.3, 0.2), ks=0.5, p=16.0)],
                  [_plane_objects(3.0, 4), sphere])


def light_at_vertex():
    return HardCase(
        "light_at_vertex", "Light exactly at a vertex",
        "L = normalise(0) at the vertex: a division by zero in Gouraud's per-corner evaluation",
        "the light lies in the floor's plane, so the floor is ambient only (n·L = 0; the corner "
        "at the light has no L at all: ambient only); the ball above is lit",
        lambda: _light_in_plane((0.0, 0.0, 0.0)), check=_check_lit_elsewhere())


def light_on_face():
    return HardCase(
        "light_on_face", "Light exactly on a face",
        "a light inside a triangle: L is in the surface's plane at every point of it",
        "the floor is ambient only (n·L = 0 exactly, so neither diffuse nor specular); the ball "
        "is lit",
        lambda: _light_in_plane((0.13, 0.07, 0.0)), check=_check_lit_elsewhere())


def camera_touching():
    def build():
        C = look_at((0.0, -0.3, 1e-3), (0.0, 1.0, -0.6))
        cam = _camera(C, lens=18.0, clip_start=1e-4, clip_end=50.0)
        return _scene(cam, [_point((0.3, 0.6, 0.4))],
                      [_material(ka=0.03, kd=0.6, ks=0.6, p=20.0)], [_plane_objects(4.0, 8)])
    return HardCase(
        "camera_touching", "Camera almost touching the surface (1e-3 above it)",
        "e = normalise(camera − P) over tiny distances; clip_start 1e-4",
        "the formula with e from the exact camera position; finite everywhere",
        build)


def orthographic():
    def build():
        C = look_at((1.0, -6.0, 3.0), (0.0, 0.0, 0.0))
        cam = _camera(C, type="ORTHO", ortho_scale=3.2)
        return _scene(cam, [_point((2.0, -2.0, 3.0))],
                      [_material(ka=0.05, kd=(0.6, 0.4, 0.2), ks=0.5, p=24.0)],
                      [_object("Sphere", _sphere())])
    return HardCase(
        "orthographic", "Orthographic camera",
        "e is the camera's +Z axis for every pixel, not camera − P; rays are parallel",
        "the formula with one constant e; highlight where R = e", build, eevee=True)


def back_faces():
    def build():
        full = _sphere(16, 8)
        keep = full.positions[full.triangles].mean(axis=1)[:, 2] > 0.0
        hemi = meshgen.Mesh(full.positions, full.triangles[keep], full.corner_normals[keep])
        cam = _camera(look_at((0.0, -2.6, 2.4), (0.0, 0.0, 0.3)), lens=40.0)
        return _scene(cam, [_point((0.6, 1.2, 3.0))],
                      [_material(ka=0.05, kd=(0.7, 0.6, 0.3), ks=0.4, p=12.0)],
                      [_object("Hemisphere", hemi)])
    return HardCase(
        "back_faces", "Visible back faces (inside of an open hemisphere)",
        "the shading normal on back faces: Cycles and EEVEE flip N towards the viewer",
        "phong: the normal is flipped where n_f · e < 0, so the inside is lit as a bowl; flat "
        "and Gouraud use the stored normals on both sides (OpenGL without two-sided lighting)",
        build, eevee=True)


#: Image pixel whose centre is the centroid of the corner-normals-cancel triangle.
CANCEL_PROBE = (80, 60)


def corner_normals_cancel():
    def build():
        cam = _camera(trs((0.0, 0.0, 5.0)), type="ORTHO", ortho_scale=4.0)
        o, _ = pixel_ray(cam, *CANCEL_PROBE)
        c = np.array([o[0], o[1], 0.0])
        pos = c + np.array([[0.0, 1.3074, 0.0], [-1.1037, -0.6537, 0.0], [1.1037, -0.6537, 0.0]])
        s = math.sqrt(3.0) / 2.0
        normals = np.array([[[0.0, 0.0, 1.0], [s, 0.0, -0.5], [-s, 0.0, -0.5]]])
        ob = MeshObject(name="Cancel", matrix_world=np.eye(4), positions=pos,
                        triangles=[[0, 1, 2]], corner_normals=normals)
        return _scene(cam, [_point((0.4, 0.8, 2.0))],
                      [_material(ka=0.05, kd=0.7, ks=0.5, p=10.0)], [ob])
    return HardCase(
        "corner_normals_cancel", "Corner normals that cancel (interpolated normal zero)",
        "normalise(0) in the per-pixel interpolation: NaN or black at the centroid",
        "where the interpolated normal is zero the face normal is used (as Cycles does); "
        "everywhere else the renormalised interpolation",
        build, check=_check_cancel, probes=(CANCEL_PROBE,))


def _unnormalised(scaled=True):
    m = _sphere(12, 6)
    normals = m.corner_normals.copy()
    if scaled:
        rng = np.random.default_rng(4)
        normals *= 10.0 ** rng.uniform(-3.0, 3.0, size=normals.shape[:2] + (1,))
    cam = _camera(look_at((0.5, -4.0, 1.0), (0.0, 0.0, 0.0)), lens=50.0)
    return _scene(cam, [_point((2.0, -2.0, 2.5))], [_material(ks=0.5, p=20.0)],
                  [_object("Sphere", meshgen.Mesh(m.positions, m.triangles, normals))])


def unnormalised_normals():
    return HardCase(
        "unnormalised_normals", "Unnormalised custom normals (lengths 1e-3 … 1e3)",
        "interpolating unnormalised normals weights corners by their length",
        "corner normals are normalised first: the image equals the unit-normal one",
        _unnormalised, check=_check_unnormalised)


def non_uniform_scale():
    def build():
        M = trs((0.0, 0.0, 0.0), (1.6, 0.5, 0.9), rotation_z=0.6)
        cam = _camera(look_at((0.4, -4.5, 1.8), (0.0, 0.0, 0.0)), lens=45.0)
        return _scene(cam, [_point((2.0, -2.5, 3.0)), _sun((-0.4, -0.5, 1.0), intensity=0.3)],
                      [_material(ks=0.5, p=30.0)], [_object("Ellipsoid", _sphere(), M)])
    return HardCase(
        "non_uniform_scale", "Non-uniform scale",
        "normals transformed by M instead of (M⁻¹)ᵀ tilt off the surface",
        "normals by (M⁻¹)ᵀ, renormalised: the ellipsoid's true normals", build, eevee=True)


def negative_scale():
    def build():
        M = trs((0.0, 0.0, 0.0), (-1.2, 0.8, 1.0), rotation_z=0.4)
        cam = _camera(look_at((0.4, -4.5, 1.8), (0.0, 0.0, 0.0)), lens=45.0)
        return _scene(cam, [_point((2.0, -2.5, 3.0))], [_material(ks=0.5, p=30.0)],
                      [_object("Mirrored", _sphere(), M)])
    return HardCase(
        "negative_scale", "Negative (mirrored) scale",
        "det M < 0 flips the winding: face normals from world-space edges point inwards",
        "the face normal (M⁻¹)ᵀ(e1 × e2) agrees with the corner normals; the sphere looks lit "
        "from outside as without the mirror", build, eevee=True)


def degenerate_triangles():
    def build():
        pos = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0],
                        [0.0, -1.0, 0.0],                      # on the edge 0-1
                        [0.3, 0.2, 0.5], [0.3, 0.2, 0.5],      # coincident pair, in front
                        [-0.4, 0.1, 0.7], [-0.4, 0.1, 0.7], [-0.4, 0.1, 0.7],
                        [0.5, -0.5, 0.4], [-0.5, 0.5, 0.4], [0.0, 0.0, 0.4]])   # collinear
        tris = np.array([[0, 1, 2], [0, 2, 3], [0, 4, 1], [5, 6, 2], [7, 8, 9], [10, 11, 12]])
        normals = np.tile([0.0, 0.0, 1.0], (len(tris), 3, 1))
        ob = MeshObject(name="Degenerate", matrix_world=np.eye(4), positions=pos,
                        triangles=tris, corner_normals=normals)
        cam = _camera(look_at((0.3, -3.0, 2.5), (0.0, 0.0, 0.0)), lens=40.0)
        return _scene(cam, [_point((0.5, -0.5, 2.0))], [_material(ks=0.5, p=16.0)], [ob])
    return HardCase(
        "degenerate_triangles", "Degenerate zero-area triangles",
        "a zero cross product: face normal normalise(0), division by zero in barycentrics",
        "zero-area triangles (collinear, coincident corners, a point) cover no pixel and add no "
        "NaN; the square around them renders normally", build, check=_check_degenerate)


FAR = 1e5


def far_from_origin():
    def build():
        o = np.array([FAR, 0.0, 0.0])
        m = _sphere(16, 8, radius=10.0)
        cam = _camera(look_at(o + (8.0, -60.0, 15.0), o), lens=50.0, clip_end=500.0)
        return _scene(cam, [_point(o + (30.0, -30.0, 40.0))],
                      [_material(ks=0.4, p=8.0)], [_object("Far", m, trs(o))])
    reason = ("float32 world positions 1e5 from the origin are quantised to ulp(1e5)/2 = "
              "0.0039 BU, which moves P (so L and e, and the corners Gouraud lights) by up to "
              "0.0039/distance rad; measured max 2.8e-3 (4.5 and 5.3), bound 4e-3")
    return HardCase(
        "far_from_origin", "Object 1e5 units from the origin",
        "float32 positions far from the origin (Cycles and EEVEE shade in world space)",
        "the formula evaluated in float64 world space; Blender's float32 world positions differ "
        "by half an ulp of 1e5", build, bounds={"cycles": (4e-3, reason)})


def tiny_object():
    def build():
        r = 1e-4
        cam = _camera(look_at((0.5 * r, -4.0 * r, 1.5 * r), (0.0, 0.0, 0.0)), lens=50.0,
                      clip_start=1e-6, clip_end=1.0)
        return _scene(cam, [_point((3 * r, -2 * r, 4 * r))], [_material(ks=0.5, p=20.0)],
                      [_object("Tiny", _sphere(16, 8, radius=r))])
    return HardCase(
        "tiny_object", "A 1e-4-unit object",
        "tiny edge vectors: cross products ~1e-8, squared lengths ~1e-16 near thresholds",
        "the same picture as a unit sphere seen from 4 units (lighting is scale-invariant)",
        build)


def sixteen_lights():
    def build():
        lights = []
        for k in range(16):
            a = 2 * math.pi * k / 16
            rgb = (0.5 + 0.5 * math.cos(a), 0.5 + 0.5 * math.cos(a + 2.1),
                   0.5 + 0.5 * math.cos(a + 4.2))
            lights.append(_point((3 * math.cos(a), 3 * math.sin(a) - 1.0, 2.5),
                                 name=f"Point.{k:02d}", color=rgb, intensity=0.3))
        cam = _camera(look_at((0.3, -4.0, 1.5), (0.0, 0.0, 0.0)), lens=50.0)
        return _scene(cam, lights, [_material(ka=0.02, kd=0.8, ks=0.4, p=16.0)],
                      [_object("Sphere", _sphere())])
    return HardCase(
        "sixteen_lights", "16 lights whose sum exceeds 1",
        "one light block per light (16), and values > 1 that must not be clamped",
        "Σ over 16 lights; pixels above 1 stay above 1 (linear EXR)", build,
        check=_check_over_one)


def _black_light(drop_black=False):
    cam = _camera(look_at((0.3, -4.0, 1.5), (0.0, 0.0, 0.0)), lens=50.0)
    lights = [_point((2.0, -2.0, 2.5), name="White")]
    if not drop_black:
        lights.append(_point((-2.0, -2.0, 1.0), name="Black", color=(0.0, 0.0, 0.0)))
    return _scene(cam, lights, [_material(ka=0.05, kd=(0.6, 0.5, 0.4), ks=0.0, p=20.0)],
                  [_object("Sphere", _sphere())])


def black_light_no_specular():
    return HardCase(
        "black_light_no_specular", "A black light and k_s = 0",
        "zero terms the builders leave out; a light that contributes nothing",
        "specular exactly 0; the image equals the one without the black light", _black_light,
        check=_check_black_light)


def intensity_1e4():
    def build():
        cam = _camera(look_at((0.3, -4.0, 1.5), (0.0, 0.0, 0.0)), lens=50.0)
        return _scene(cam, [_point((2.0, -2.0, 2.5), intensity=1e4)],
                      [_material(ka=2e-6, kd=(6e-5, 5e-5, 4e-5), ks=4e-5, p=20.0)],
                      [_object("Sphere", _sphere())])
    return HardCase(
        "intensity_1e4", "A light of intensity 1e4",
        "c_l = 1e4 times coefficients ~1e-5: products spanning 9 decades, no clamp of intensity",
        "the formula's O(1) values; nothing clamps the intensity", build)


def sun_parallel():
    def build():
        cam = _camera(look_at((3.0, -2.0, 2.0), (0.0, 0.0, 0.3)), lens=35.0)
        sphere = _object("Sphere", _sphere(12, 6, radius=0.5), trs((0.0, 0.3, 0.6)),
                         materials=(1,))
        return _scene(cam, [_sun((1.0, 0.0, 0.0))],
                      [_material("Floor", ka=0.1, kd=0.7, ks=0.5, p=8.0),
                       _material("Ball", ka=0.05, kd=(0.8, 0.3, 0.2), ks=0.5, p=16.0)],
                      [_plane_objects(3.0, 4), sphere])
    return HardCase(
        "sun_parallel", "Sun parallel to the surface",
        "n·L = 0 exactly on a whole surface: the lit test on the boundary",
        "the floor is ambient only; the ball is lit on its +X half", build,
        check=_check_lit_elsewhere())


# -- cases about Blender's own processing: polygon descriptions for the Blender side ----------


def _newell(points):
    n = np.zeros(3)
    for i in range(len(points)):
        a, b = points[i], points[(i + 1) % len(points)]
        n += np.array([(a[1] - b[1]) * (a[2] + b[2]), (a[2] - b[2]) * (a[0] + b[0]),
                       (a[0] - b[0]) * (a[1] + b[1])])
    return n / np.linalg.norm(n)


def _triangulate(polygons):
    """Quads as Blender splits them, (a, b, c) and (a, c, d); n-gons (convex here) as a fan."""
    tris, owner = [], []
    for f, poly in enumerate(polygons):
        for k in range(1, len(poly) - 1):
            tris.append([poly[0], poly[k], poly[k + 1]])
            owner.append(f)
    return np.array(tris, dtype=np.int64), np.array(owner, dtype=np.int64)


def _flat_polygon_object(name, positions, polygons, M=None):
    """Flat-shaded polygons: every corner gets its polygon's (Newell) normal, as Blender does."""
    positions = np.asarray(positions, dtype=np.float64)
    tris, owner = _triangulate(polygons)
    pn = np.array([_newell(positions[p]) for p in polygons])
    normals = np.repeat(pn[owner][:, None, :], 3, axis=1)
    return _object(name, meshgen.Mesh(positions, tris, normals), M)


def _quads_ngons_data():
    # a 3 × 2 grid of non-planar quads (heights alternate), and a pentagon and a hexagon
    xs, ys = np.linspace(-1.5, 0.3, 4), np.linspace(-1.0, 1.0, 3)
    grid = np.array([[x, y, 0.35 * ((i + j) % 2)] for j, y in enumerate(ys)
                     for i, x in enumerate(xs)])
    quads = [[j * 4 + i, j * 4 + i + 1, (j + 1) * 4 + i + 1, (j + 1) * 4 + i]
             for j in range(2) for i in range(3)]
    base = len(grid)
    pent = [[1.1 + 0.5 * math.cos(a), 0.5 + 0.5 * math.sin(a), 0.1 * math.cos(2 * a)]
            for a in np.linspace(0, 2 * math.pi, 6)[:-1] + 0.3]
    hexa = [[1.1 + 0.55 * math.cos(a), -0.6 + 0.45 * math.sin(a), 0.15 * math.sin(3 * a)]
            for a in np.linspace(0, 2 * math.pi, 7)[:-1]]
    positions = np.vstack([grid, pent, hexa])
    polygons = quads + [list(range(base, base + 5)), list(range(base + 5, base + 11))]
    return positions, polygons


def quads_ngons():
    def build():
        positions, polygons = _quads_ngons_data()
        cam = _camera(look_at((0.0, -3.2, 2.8), (0.0, 0.0, 0.1)), lens=35.0)
        return _scene(cam, [_point((1.0, -2.0, 3.0)), _sun((-0.5, -0.2, 1.0), intensity=0.3)],
                      [_material(ka=0.05, kd=(0.5, 0.6, 0.7), ks=0.4, p=12.0)],
                      [_flat_polygon_object("Polygons", positions, polygons)])
    positions, polygons = _quads_ngons_data()
    return HardCase(
        "quads_ngons", "Quads and n-gons (triangulation must match Blender's)",
        "non-planar quads (the diagonal changes the shape and the face normals) and non-planar "
        "n-gons, triangulated by Blender",
        "the evaluator uses Blender's loop triangles (exported): quads split (a, b, c), (a, c, "
        "d); flat corners carry the polygon normal",
        build, blender={"Polygons": {"positions": positions, "polygons": polygons,
                                     "smooth": False}})


def _cylinder_data(n=8, r=0.8, h=1.4):
    a = 2 * math.pi * np.arange(n) / n
    ring = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    positions = np.vstack([np.c_[ring, np.zeros(n)], np.c_[ring, np.full(n, h)]])
    sides = [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
    cap = [n + i for i in range(n)]
    sharp = [(n + i, n + (i + 1) % n) for i in range(n)]
    return positions, sides, cap, sharp


def sharp_edges():
    def build():
        positions, sides, cap, _ = _cylinder_data()
        tris, owner = _triangulate(sides + [cap])
        n = len(cap)
        radial = positions.copy()
        radial[:, 2] = 0.0
        radial /= np.linalg.norm(radial, axis=1, keepdims=True)
        normals = radial[tris].copy()
        normals[owner == len(sides)] = [0.0, 0.0, 1.0]
        ob = _object("Cylinder", meshgen.Mesh(positions, tris, normals),
                     trs((0.0, 0.0, -0.7)))
        assert n == 8
        cam = _camera(look_at((0.8, -3.5, 2.2), (0.0, 0.0, 0.0)), lens=40.0)
        return _scene(cam, [_point((2.0, -2.0, 3.0))],
                      [_material(ka=0.05, kd=(0.3, 0.6, 0.4), ks=0.5, p=20.0)], [ob])
    positions, sides, cap, sharp = _cylinder_data()
    return HardCase(
        "sharp_edges", "Sharp edges and split normals",
        "corner normals that differ per face at one vertex (the cap's rim is marked sharp)",
        "the side corners carry the radial smooth normal, the cap's corners +Z: split normals "
        "from mesh.corner_normals",
        build, blender={"Cylinder": {"positions": positions, "polygons": sides + [cap],
                                     "smooth": True, "sharp_edges": sharp}})


def _cube_data():
    positions = np.array([[x, y, z] for z in (-0.7, 0.7) for y in (-0.7, 0.7)
                          for x in (-0.7, 0.7)])
    polygons = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2],
                [1, 3, 7, 5]]
    return positions, polygons


def subdivision_surface():
    def build():
        positions, polygons = _cube_data()
        ob = _flat_polygon_object("Subsurf", positions, polygons, trs(rotation_z=0.5))
        cam = _camera(look_at((0.6, -3.5, 2.0), (0.0, 0.0, 0.0)), lens=45.0)
        return _scene(cam, [_point((2.0, -2.0, 3.0))],
                      [_material(ka=0.05, kd=(0.7, 0.5, 0.3), ks=0.5, p=24.0)], [ob])
    positions, polygons = _cube_data()
    return HardCase(
        "subdivision_surface", "Subdivision-surface modifier",
        "geometry made by a modifier: only the evaluated depsgraph has the triangles",
        "the evaluator reproduces the render from the exported subdivided mesh (levels 2, "
        "smooth); the pure scene is the cage",
        build, blender={"Subsurf": {"positions": positions, "polygons": polygons,
                                    "smooth": True, "subsurf": 2}})


def several_materials():
    def build():
        m = _sphere(16, 8)
        centroid_z = m.positions[m.triangles].mean(axis=1)[:, 2]
        index = np.digitize(centroid_z, [-0.35, 0.35]).astype(np.int64)
        cam = _camera(look_at((0.3, -4.0, 1.2), (0.0, 0.0, 0.0)), lens=50.0)
        mats = [_material("Bottom", kd=(0.7, 0.2, 0.2), ks=0.3, p=8.0),
                _material("Middle", ka=0.1, kd=(0.2, 0.7, 0.2), ks=0.6, p=40.0),
                _material("Top", kd=(0.2, 0.2, 0.7), ks=0.0, p=1.0, model="blinn")]
        return _scene(cam, [_point((2.0, -2.5, 2.0))], mats,
                      [_object("Banded", m, materials=(0, 1, 2), material_index=index)])
    return HardCase(
        "several_materials", "Several materials on one object",
        "material_index per triangle, one study material per slot (one Blinn, one k_s = 0)",
        "each band shaded with its own material", build, check=_check_materials)


def several_objects_modes():
    def build():
        materials = [_material(f"Mat.{i}", kd=kd, ks=0.5, p=30.0)
                     for i, kd in enumerate(((0.7, 0.3, 0.2), (0.2, 0.7, 0.3), (0.3, 0.2, 0.7)))]
        objects = [_object(f"Sphere.{i}", _sphere(12, 6, radius=0.9),
                           trs((2.1 * (i - 1), 0.0, 0.0)), materials=(i,)) for i in range(3)]
        cam = _camera(look_at((0.0, -7.5, 1.5), (0.0, 0.0, 0.0)), lens=45.0)
        return _scene(cam, [_point((0.0, -4.0, 3.0))], materials, objects)
    return HardCase(
        "several_objects_modes", "Several objects with different modes in one scene",
        "flat, Gouraud and Phong side by side: per-material modes in one render",
        "each object in its own mode (the modes rotate with the variant)", build,
        rotate_modes=True, eevee=True, check=_check_modes)


def highlight_mid_triangle():
    def build():
        cam = _camera(look_at((0.3, -2.6, 2.4), (0.0, 0.0, 0.0)), lens=35.0)
        plane = meshgen.plane(5.0, 1)
        tri = plane.positions[plane.triangles[0]]
        q = tri.mean(axis=0)
        light = _point(_mirror_light(cam, q, 2.0))
        return _scene(cam, [light], [_material(ka=0.03, kd=(0.3, 0.3, 0.35), ks=0.8, p=60.0)],
                      [_object("Big", plane)])
    return HardCase(
        "highlight_mid_triangle", "Highlight in the middle of one large triangle",
        "the lecture's point: Gouraud interpolates corner colours and misses an interior "
        "highlight",
        "Phong shows the highlight (peak ≈ k_s); Gouraud does not (corners see (R·e)^60 ≈ 0); "
        "flat, evaluated at the centroid where the peak is, lights the whole triangle",
        build, eevee=True, check=_check_mid_triangle)


def near_clip():
    def build():
        cam = _camera(look_at((0.0, -1.6, 0.3), (0.0, 0.0, 0.0)), lens=24.0, clip_start=0.9)
        return _scene(cam, [_point((1.0, -1.0, 2.0))], [_material(ks=0.5, p=20.0)],
                      [_object("Sphere", _sphere(16, 8))])
    return HardCase(
        "near_clip", "Object crossing the near clip plane",
        "triangles cut by clip_start: the rasteriser must clip by planar depth, like Cycles",
        "nothing nearer than clip_start (planar depth); the inside shows through the cut as back "
        "faces", build)


def sensor_shift_aspect():
    def build():
        C = look_at((0.5, -5.0, 2.0), (0.0, 0.0, 0.3))
        cam = _camera(C, lens=40.0, sensor_fit="VERTICAL", sensor_width=36.0,
                      sensor_height=20.0, shift_x=0.12, shift_y=-0.08, pixel_aspect_x=1.0,
                      pixel_aspect_y=1.5)
        return _scene(cam, [_point((2.0, -3.0, 3.0)), _sun((0.3, -0.6, 1.0), intensity=0.3)],
                      [_material(ks=0.5, p=24.0), _material("Floor", kd=0.5, ks=0.0, p=1.0)],
                      [_object("Sphere", _sphere(), trs((0.0, 0.0, 1.0))),
                       _plane_objects(6.0, 4, material=1)])
    return HardCase(
        "sensor_shift_aspect", "Vertical sensor fit, lens shift, non-square pixels",
        "the projection P from Blender's camera parameters (viewplane)",
        "pixels where Blender's viewplane puts them (VERTICAL fit on sensor_height, shift in "
        "units of the fitted dimension, pixel aspect 1:1.5)", build, eevee=True)


#: Every case, in the order of docs/hard-cases.md.
CASES = [f() for f in (
    exponent_zero, exponent_1e4, exponent_1e6, fractional_exponent, light_behind, grazing_light,
    light_at_vertex, light_on_face, camera_touching, orthographic, back_faces,
    corner_normals_cancel, unnormalised_normals, non_uniform_scale, negative_scale,
    degenerate_triangles, far_from_origin, tiny_object, sixteen_lights, black_light_no_specular,
    intensity_1e4, sun_parallel, quads_ngons, sharp_edges, subdivision_surface,
    several_materials, several_objects_modes, highlight_mid_triangle, near_clip,
    sensor_shift_aspect)]

BY_NAME = {c.name: c for c in CASES}
