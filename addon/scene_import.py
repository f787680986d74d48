"""Build a Blender scene from a ``blender_phong`` scene description.

The inverse of :mod:`export`: camera, lights (colour, Power or Strength, attenuation), one study
material per scene material, and mesh objects whose corner normals become custom normals. Hard
cases, benchmarks and demos describe a scene once, as a pure ``blender_phong.scene.Scene``, and
build it here, so Blender and the evaluator start from the same numbers.
"""

import bpy
from mathutils import Matrix

from . import scene_fields
from .builders import build_study
from .livelinks import LIGHT_UNITS, set_study_intensity


def _matrix(m):
    return Matrix([list(map(float, row)) for row in m])


def _link(scene, ob):
    scene.collection.objects.link(ob)
    return ob


def build_camera(scene, cam):
    """The scene's camera and render size from a ``blender_phong.scene.Camera``."""
    data = bpy.data.cameras.new("Camera")
    scene_fields.set_camera_fields(data, scene.render, cam)
    ob = _link(scene, bpy.data.objects.new("Camera", data))
    ob.matrix_world = _matrix(cam.matrix_world)
    scene.camera = ob
    return ob


def build_light(scene, light):
    """A light object from a ``blender_phong.scene.Light``: Blender's Color and Power
    (Strength) give c_l = colour × intensity (``livelinks.set_study_intensity``)."""
    data = bpy.data.lights.new(light.name, light.type)
    data.color = tuple(map(float, light.color))
    set_study_intensity(data, light.intensity)
    scene_fields.set_light_attenuation(data, light.attenuation)
    ob = _link(scene, bpy.data.objects.new(light.name, data))
    ob.matrix_world = _matrix(light.matrix_world)
    return ob


def physical_energy(kind, intensity, distance=1.0):
    """Blender's light power (W; a sun's strength in W/m²) that lights a white diffuse surface
    the way a study light of ``intensity`` does, for a path tracer rendering the same scene
    without the study (the bench's default-settings row, the local-versus-global demo).

    The study's own mapping (``livelinks.LIGHT_UNITS``) is this at ``distance`` 1: Cycles
    shows a surface of albedo ρ under a sun of strength S as ρ S (n·L) / π and under a point
    light of power P at distance d as ρ P (n·L) / (4π² d²). A point light of 4π² d² c matches
    an unattenuated study light of c at ``distance`` d.
    """
    if kind == "SUN":
        return LIGHT_UNITS["SUN"] * intensity
    return LIGHT_UNITS["POINT"] * distance ** 2 * intensity


def build_material(m, backend="NODES"):
    """A study material from a ``blender_phong.scene.Material`` (its node tree is built later,
    by :func:`build_study`, once it is on an object)."""
    mat = bpy.data.materials.new(m.name)
    s = mat.phong_study
    scene_fields.set_material_fields(s, m)
    s.backend = backend
    s.is_study = True          # last: the update callbacks rebuild only study materials
    return mat


def build_mesh_object(scene, ob, spec=None):
    """A mesh object from a ``blender_phong.scene.MeshObject`` (its triangles, with its corner
    normals as custom normals), or, with ``spec``, from Blender polygons so that Blender's own
    processing is exercised: ``positions``, ``polygons``, ``smooth`` (bool), ``sharp_edges``
    [(a, b)], ``subsurf`` (levels)."""
    mesh = bpy.data.meshes.new(ob.name)
    if spec is None:
        mesh.from_pydata(ob.positions.tolist(), [], ob.triangles.tolist())
        mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
        mesh.polygons.foreach_set("material_index", ob.material_index.tolist())
        mesh.update()
        # loops are in face order and corner order, as the triangles were given
        mesh.normals_split_custom_set([tuple(map(float, n))
                                       for n in ob.corner_normals.reshape(-1, 3)])
    else:
        mesh.from_pydata([list(map(float, p)) for p in spec["positions"]], [],
                         [list(p) for p in spec["polygons"]])
        mesh.polygons.foreach_set("use_smooth", [bool(spec.get("smooth"))] * len(mesh.polygons))
        sharp = {tuple(sorted(e)) for e in spec.get("sharp_edges", ())}
        for edge in mesh.edges:
            if tuple(sorted(edge.vertices)) in sharp:
                edge.use_edge_sharp = True
        mesh.update()
    obj = _link(scene, bpy.data.objects.new(ob.name, mesh))
    obj.matrix_world = _matrix(ob.matrix_world)
    if spec is not None and spec.get("subsurf"):
        mod = obj.modifiers.new("Subdivision", "SUBSURF")
        mod.levels = mod.render_levels = int(spec["subsurf"])
    return obj


def import_scene(sc, scene=None, backend="NODES", blender_specs=None):
    """Build all of ``sc`` (a ``blender_phong.scene.Scene``) into ``scene`` (default: the
    context's) and build every study material. ``blender_specs``: object name → polygon spec
    for :func:`build_mesh_object`. Returns the created mesh objects."""
    scene = scene or bpy.context.scene
    blender_specs = blender_specs or {}
    build_camera(scene, sc.camera)
    for light in sc.lights:
        build_light(scene, light)
    materials = [build_material(m, backend) for m in sc.materials]
    pairs, objects = [], []
    for ob in sc.objects:
        obj = build_mesh_object(scene, ob, blender_specs.get(ob.name))
        objects.append(obj)
        for k in ob.materials:
            obj.data.materials.append(materials[k])
            pairs.append((obj, materials[k]))
    bpy.context.view_layer.update()
    for obj, mat in dict.fromkeys(pairs):
        build_study(obj, mat, scene)
    bpy.context.view_layer.update()
    return objects
