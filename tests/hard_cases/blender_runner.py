"""Blender side of the hard cases: build each case in bpy and render every variant.

Run in a bpy process (``blender_phong.blender_runner.run_script``)::

    blender_runner.py OUT_DIR ENGINE VARIANTS CASE [CASE ...]

ENGINE: CYCLES or EEVEE; VARIANTS: comma-separated BACKEND:MODE (e.g. NODES:PHONG,OSL:FLAT).
For every case and variant it builds the case's pure scene (``catalogue``) in a cleared file —
meshes with the scene's corner normals as custom normals (or, for objects the case describes in
``HardCase.blender``, from polygons with Blender's own normals, sharp edges and modifiers), the
camera, the lights (colour, ``light.data.phong_study.intensity``), one study material per scene
material built by ``phong_study.builders.build_study`` — and renders it with
``phong_study.render.render_study`` into OUT_DIR/CASE/ENGINE-BACKEND-MODE/ (render.exr +
scene.json/.npz exported from the evaluated depsgraph + render.json). With ``--repeat`` as the
first case name, the first variant of the first case is rendered a second time into ``repeat/``
for the bitwise-determinism test. Writes OUT_DIR/manifest-ENGINE.json.

Imports only pure blender_phong modules (never imageio/compare: PyPI OpenImageIO must not load
next to bpy).
"""

import json
import os
import sys
import time
import traceback

import bpy
from mathutils import Matrix

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import phong_study  # noqa: E402
from phong_study import render  # noqa: E402
from phong_study.builders import build_study  # noqa: E402

from hard_cases import catalogue  # noqa: E402


def _clear():
    """Remove every data-block a case creates, so each variant starts from the same file."""
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.lights,
                       bpy.data.cameras, bpy.data.node_groups, bpy.data.texts):
        for block in list(collection):
            collection.remove(block)


def _link(ob):
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _matrix(m):
    return Matrix([list(map(float, row)) for row in m])


def build_object(ob, spec):
    """A mesh object from a scene object (``spec`` None: its triangles, with its corner normals
    as custom normals) or from a Blender spec: positions, polygons, smooth (bool), sharp_edges
    [(a, b)], subsurf (levels)."""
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
    obj = _link(bpy.data.objects.new(ob.name, mesh))
    obj.matrix_world = _matrix(ob.matrix_world)
    if spec is not None and spec.get("subsurf"):
        mod = obj.modifiers.new("Subdivision", "SUBSURF")
        mod.levels = mod.render_levels = int(spec["subsurf"])
    return obj


def build_case(case, mode, backend):
    """Build ``case`` for variant (backend, mode) in the current (cleared) file."""
    sc = case.scene(mode.lower())
    scene = bpy.context.scene
    cam = sc.camera
    r = scene.render
    r.resolution_x, r.resolution_y = cam.resolution_x, cam.resolution_y
    r.resolution_percentage = cam.resolution_percentage
    r.pixel_aspect_x, r.pixel_aspect_y = cam.pixel_aspect_x, cam.pixel_aspect_y
    cdata = bpy.data.cameras.new("Camera")
    cdata.type = cam.type
    cdata.lens, cdata.sensor_width, cdata.sensor_height = cam.lens, cam.sensor_width, \
        cam.sensor_height
    cdata.sensor_fit = cam.sensor_fit
    cdata.shift_x, cdata.shift_y = cam.shift_x, cam.shift_y
    cdata.ortho_scale = cam.ortho_scale
    cdata.clip_start, cdata.clip_end = cam.clip_start, cam.clip_end
    cob = _link(bpy.data.objects.new("Camera", cdata))
    cob.matrix_world = _matrix(cam.matrix_world)
    scene.camera = cob
    for light in sc.lights:
        data = bpy.data.lights.new(light.name, light.type)
        data.color = tuple(map(float, light.color))
        data.phong_study.intensity = float(light.intensity)
        if light.attenuation is not None:
            data.phong_study.use_attenuation = True
            data.phong_study.attenuation = tuple(map(float, light.attenuation))
        lob = _link(bpy.data.objects.new(light.name, data))
        lob.matrix_world = _matrix(light.matrix_world)
    materials = []
    for m in sc.materials:
        mat = bpy.data.materials.new(m.name)
        s = mat.phong_study
        s.ambient, s.diffuse, s.specular = (tuple(map(float, getattr(m, k)))
                                            for k in ("ambient", "diffuse", "specular"))
        s.exponent = float(m.exponent)
        s.specular_model = m.specular_model.upper()
        s.shading_mode = m.shading.upper()
        s.backend = backend
        s.is_study = True          # last: the update callbacks rebuild only study materials
        materials.append(mat)
    pairs = []
    for ob in sc.objects:
        obj = build_object(ob, case.blender.get(ob.name))
        for k in ob.materials:
            obj.data.materials.append(materials[k])
            pairs.append((obj, materials[k]))
    bpy.context.view_layer.update()
    for obj, mat in dict.fromkeys(pairs):
        build_study(obj, mat, scene)
    bpy.context.view_layer.update()


def main(argv):
    out_dir, engine, variants = argv[0], argv[1].upper(), argv[2].split(",")
    names = argv[3:]
    repeat = bool(names) and names[0] == "--repeat"
    if repeat:
        names = names[1:]
    phong_study.register()
    manifest = {"blender": bpy.app.version_string, "engine": engine, "runs": []}
    for name in names:
        case = catalogue.BY_NAME[name]
        for variant in variants:
            backend, mode = variant.split(":")
            folder = os.path.join(out_dir, name, f"{engine.lower()}-{backend.lower()}-"
                                  f"{mode.lower()}")
            entry = {"case": name, "engine": engine.lower(), "backend": backend,
                     "mode": mode, "dir": folder}
            t0 = time.perf_counter()
            try:
                _clear()
                build_case(case, mode, backend)
                res = render.render_study(bpy.context.scene, folder, engine)
                entry["render_seconds"] = res["render_seconds"]
                if repeat:
                    again = render.render_study(bpy.context.scene,
                                                os.path.join(out_dir, "repeat"), engine)
                    manifest["repeat"] = {"first": res["render"], "second": again["render"]}
                    repeat = False
            except Exception as exc:       # one broken variant must not hide the others
                entry["error"] = f"{type(exc).__name__}: {exc}"
                entry["traceback"] = traceback.format_exc()
            entry["seconds"] = time.perf_counter() - t0
            manifest["runs"].append(entry)
            print(f"hard case {name} {engine} {variant}: "
                  f"{entry.get('error', 'rendered')} ({entry['seconds']:.1f} s)", flush=True)
    with open(os.path.join(out_dir, f"manifest-{engine.lower()}.json"), "w",
              encoding="utf-8") as f:
        json.dump(manifest, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
    sys.stdout.flush()
    # bpy's atexit handlers can take seconds (and crash on some builds); the work is written
    os._exit(0)
