"""Export a study scene for the evaluator: scene.json + scene.npz (docs/scene-format.md).

Everything is read from the *render* depsgraph, inside ``visibility.probe`` (the depsgraph
Blender hands a render engine for the view layer that renders): the mesh instances the camera
sees (``visibility.collect``), each at its own world matrix, with the mesh as the render
evaluates it — modifiers at their render settings (the "Phong Study" modifier's triangulation
included), geometry nodes with Is Viewport false, Simplify's render values — so the evaluator
sees the triangles the renderer drew. A holdout is exported with the all-zero material
:data:`HOLDOUT`: Blender draws it as a hole of colour 0 that hides what is behind it, which is
what the formula gives with k_a = k_d = k_s = 0. Loop triangles give Blender's triangulation and
corner order; ``mesh.corner_normals`` (Blender 4.1+) gives split/sharp/custom normals exactly.
"""

import bpy
import numpy as np

from blender_phong.scene import Camera, Light, Material, MeshObject, RenderInfo, Scene

from . import render_settings, scene_fields, visibility
from .livelinks import lights_of, study_color, study_intensity, study_lights

#: The material of a holdout in the scene file: the formula gives 0 there, as Blender's hole.
HOLDOUT = "Holdout (hole in the render)"


class ExportError(ValueError):
    """The scene cannot be exported faithfully; the message names the object and what to do."""


def _matrix(m):
    return np.array([list(row) for row in m], dtype=np.float64)


def _camera(scene, depsgraph):
    cam = scene.camera.evaluated_get(depsgraph)  # preflight refused a missing or panoramic one
    data = cam.data
    r = scene.render
    border = render_settings.border_pixels(r)
    return Camera(
        border=border, crop_to_border=border is not None and r.use_crop_to_border,
        matrix_world=_matrix(cam.matrix_world), **scene_fields.camera_fields(data, r))


def _light(ob, depsgraph):
    """The evaluator's light: c_l from Blender's own controls (``livelinks.study_intensity``,
    ``study_color``: the same mapping the materials' drivers compute), attenuation from the
    study's light settings."""
    data = ob.evaluated_get(depsgraph).data
    attenuation = scene_fields.light_attenuation(ob.data)
    if attenuation is not None:
        attenuation = np.array(attenuation, dtype=np.float64)
    return Light(matrix_world=_matrix(ob.evaluated_get(depsgraph).matrix_world), type=data.type,
                 name=ob.name, color=np.array(study_color(data), dtype=np.float64),
                 intensity=study_intensity(data), attenuation=attenuation)


def _material(mat):
    return Material(name=mat.name, flat_at="centroid",
                    **scene_fields.material_fields(mat.phong_study))


def _cycles_uses_face_normals(mesh):
    """Whether Cycles shades the flat (sharp) faces of ``mesh`` with each triangle's own
    geometric normal Ng rather than with ``mesh.corner_normals`` (measured with Geometry Normal
    rendered as emission on non-planar flat quads, bpy 4.5.15 and 5.3.0):

    - normals domain FACE (every face flat, no custom normals): Ng in both versions;
    - domain CORNER with custom normals: the custom corner normals, on flat faces too, in both;
    - domain CORNER without custom normals (flat and smooth faces mixed, or sharp edges): Ng on
      the flat faces in 4.5; the corner normals (the polygon's normal) in 5.3.
    On a triangle the polygon normal is Ng, so this matters only for quads and n-gons.
    """
    domain = getattr(mesh, "normals_domain", "CORNER")
    if domain == "FACE":
        return True
    if domain == "POINT":
        return False
    return bpy.app.version < (5, 0, 0) and not mesh.has_custom_normals


def read_mesh(ob_eval):
    """(positions (n,3), triangles (m,3), corner_normals (m,3,3), material_index (m,), slot
    materials) of an evaluated mesh object, in object space: ``visibility.collect``'s
    ``read_mesh``, called while the render depsgraph holds it.

    The corner normals are the normals Cycles shades with: ``mesh.corner_normals``, except on
    the triangles of flat faces where Cycles uses the triangle's own Ng
    (:func:`_cycles_uses_face_normals`); there the triangle's normalised (p1 − p0) × (p2 − p0)
    is written to its three corners."""
    slots = [None if s.material is None else s.material.original
             for s in ob_eval.material_slots]
    mesh = ob_eval.to_mesh()
    try:
        mesh.calc_loop_triangles()
        n = len(mesh.vertices)
        positions = np.empty(n * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", positions)
        m = len(mesh.loop_triangles)
        tri_verts = np.empty(m * 3, dtype=np.int32)
        tri_loops = np.empty(m * 3, dtype=np.int32)
        mat_index = np.empty(m, dtype=np.int32)
        tri_poly = np.empty(m, dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", tri_verts)
        mesh.loop_triangles.foreach_get("loops", tri_loops)
        mesh.loop_triangles.foreach_get("material_index", mat_index)
        mesh.loop_triangles.foreach_get("polygon_index", tri_poly)
        corner = np.empty(len(mesh.loops) * 3, dtype=np.float32)
        mesh.corner_normals.foreach_get("vector", corner)
        smooth = np.empty(len(mesh.polygons), dtype=bool)
        mesh.polygons.foreach_get("use_smooth", smooth)
        face_normals = _cycles_uses_face_normals(mesh)
    finally:
        ob_eval.to_mesh_clear()
    positions = positions.reshape(n, 3).astype(np.float64)
    triangles = tri_verts.reshape(m, 3).astype(np.int64)
    normals = corner.reshape(-1, 3).astype(np.float64)[tri_loops.reshape(m, 3)]
    if face_normals:
        flat = ~smooth[tri_poly]
        p = positions[triangles[flat]]
        ng = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        length = np.linalg.norm(ng, axis=1)
        ok = length > 0.0   # a zero-area triangle covers no pixel: keep its corner normals
        rows = np.nonzero(flat)[0][ok]
        normals[rows] = (ng[ok] / length[ok, None])[:, None, :]
    return positions, triangles, normals, mat_index.astype(np.int64), slots


def _holdout_material():
    zero = np.zeros(3)
    return Material(name=HOLDOUT, ambient=zero, diffuse=zero, specular=zero.copy(),
                    exponent=1.0, specular_model="phong", shading="flat", flat_at="centroid")


def scene_for_evaluator(depsgraph, scene, engine="cycles", aa_samples=1, seen=None,
                        study_only=False):
    """The evaluator's :class:`blender_phong.scene.Scene` of the render ``depsgraph`` (inside
    ``visibility.probe``); ``seen``: its ``visibility.collect`` with ``read_mesh``, made here
    when not given. ``study_only`` (the viewport's depsgraph, for the probe): a mesh that is
    not all study materials is left out instead of refused (the viewport also draws what the
    render hides; the probe says such an object is not in the study)."""
    if seen is None:
        seen = visibility.collect(depsgraph, scene, engine.upper(), read_mesh=read_mesh)
    materials, mat_ids, objects = [], {}, []

    def material_id(key, make):
        if key not in mat_ids:
            mat_ids[key] = len(materials)
            materials.append(make())
        return mat_ids[key]

    for d in sorted(seen.meshes, key=lambda d: d.name):
        positions, triangles, normals, mat_index, slot_materials = d.mesh
        if d.holdout:
            slots = [material_id(HOLDOUT, _holdout_material)]
        else:
            if study_only and not (slot_materials and all(
                    m is not None and m.phong_study.is_study for m in slot_materials)):
                continue
            slots = []
            for i, mat in enumerate(slot_materials):
                if mat is None or not mat.phong_study.is_study:
                    raise ExportError(
                        f"object '{d.name}' slot {i + 1} holds "
                        f"{'no material' if mat is None else repr(mat.name)}, not a study "
                        "material: apply the Phong Study to it or hide it from renders")
                slots.append(material_id(mat.name, lambda mat=mat: _material(mat)))
            if not slots:
                raise ExportError(f"object '{d.name}' has no material slot: apply the Phong "
                                  "Study to it or hide it from renders")
        # Blender draws an index past the last slot with the last slot's material.
        mat_index = np.clip(mat_index, 0, len(slots) - 1)
        objects.append(MeshObject(name=d.name, matrix_world=np.array(d.matrix_world),
                                  positions=positions, triangles=triangles,
                                  corner_normals=normals, material_index=mat_index,
                                  materials=slots))
    # the render's own lights where this is the render depsgraph; the viewport's depsgraph
    # (the probe tool) draws lights the render hides, so there the render's answer
    lights = [_light(ob, depsgraph)
              for ob in (study_lights(scene) if study_only else lights_of(seen.lights))]
    return Scene(camera=_camera(scene, depsgraph), lights=lights, materials=materials,
                 objects=objects,
                 render=RenderInfo(engine=engine.lower(), aa_samples=int(aa_samples),
                                   background=np.zeros(3)))


def render_scene(scene, engine="cycles", aa_samples=1, layer=None):
    """The evaluator's scene for a final render of ``scene`` as it is set up now (its view
    layer ``layer``, default ``visibility.render_layer``), read from the render depsgraph."""
    return visibility.probe(
        scene, lambda depsgraph: scene_for_evaluator(depsgraph, scene, engine, aa_samples),
        layer)


def export_scene(scene, json_path, engine="cycles", aa_samples=1, layer=None):
    """Write ``json_path`` (scene.json) and the NPZ beside it for a final render of ``scene``
    (:func:`render_scene`). Returns the json path."""
    return render_scene(scene, engine, aa_samples, layer).save(json_path)
