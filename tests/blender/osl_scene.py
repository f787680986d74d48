"""Blender side of the OSL backend tests: build one small scene from a JSON spec, build its OSL
study material, render it with Cycles, and write what the test needs to check it by hand.

Run in a bpy interpreter by ``phong_cli.blender_runner.run_script`` (never imported by
pytest):  osl_scene.py SPEC.json OUT_DIR

SPEC keys: mesh {vertices, faces, smooth, custom_normals (per face corner, optional)},
matrix_world (4×4 rows), material {ambient, diffuse, specular, exponent, specular_model,
shading_mode}, lights [{name, type, matrix_world, color, intensity, attenuation|null}],
camera {type, matrix_world, ortho_scale, lens, sensor_width}, resolution [w, h],
renders: list of light edits applied before each render ({light_index: {matrix_world, ...}}),
and material edits through its properties ({"material": {exponent, diffuse, ...}}).

OUT_DIR receives render_K.exr per render, shader.osl (the generated text), mesh.npz (the
evaluated mesh: object-space positions, loop triangles, object-space corner normals, the OSL
prep attributes and the "Phong Study" modifier's world corner normals when present) and
info.json.
"""

import json
import os
import sys

import bpy
import numpy as np
from mathutils import Matrix


def _properties():
    try:
        from phong_study import properties
    except ImportError as exc:
        raise SystemExit(f"phong_study.properties is not importable: {exc}") from exc
    return properties


def _mesh_object(spec):
    mesh = bpy.data.meshes.new("TestMesh")
    mesh.from_pydata([tuple(v) for v in spec["vertices"]], [], [tuple(f) for f in spec["faces"]])
    mesh.update()
    mesh.shade_smooth() if spec.get("smooth", True) else mesh.shade_flat()
    if spec.get("custom_normals"):
        # One normal per face corner, in the mesh's loop order.
        mesh.normals_split_custom_set([tuple(n) for n in spec["custom_normals"]])
    ob = bpy.data.objects.new("TestObject", mesh)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _light(spec):
    from phong_study.livelinks import set_study_intensity

    data = bpy.data.lights.new(spec["name"], spec["type"])
    data.color = spec.get("color", (1.0, 1.0, 1.0))
    set_study_intensity(data, spec.get("intensity", 1.0))
    if spec.get("attenuation") is not None:
        data.phong_study.attenuation = spec["attenuation"]
        data.phong_study.use_attenuation = True
    ob = bpy.data.objects.new(spec["name"], data)
    bpy.context.scene.collection.objects.link(ob)
    ob.matrix_world = Matrix(spec["matrix_world"])
    return ob


def _camera(spec):
    data = bpy.data.cameras.new("TestCamera")
    data.type = spec["type"]
    data.ortho_scale = spec.get("ortho_scale", 2.0)
    data.lens = spec.get("lens", 50.0)
    data.sensor_width = spec.get("sensor_width", 36.0)
    data.sensor_fit = "HORIZONTAL"
    data.clip_start = 0.01
    data.clip_end = 1000.0
    ob = bpy.data.objects.new("TestCamera", data)
    bpy.context.scene.collection.objects.link(ob)
    ob.matrix_world = Matrix(spec["matrix_world"])
    bpy.context.scene.camera = ob
    return ob


def _export_mesh(ob, path):
    """World-space loop-triangle corners and corner normals of the evaluated mesh."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    mesh.calc_loop_triangles()
    mw = np.array(ev.matrix_world)
    pos = np.array([v.co for v in mesh.vertices], dtype=np.float64)
    tris = np.array([t.vertices[:] for t in mesh.loop_triangles], dtype=np.int64)
    loops = np.array([t.loops[:] for t in mesh.loop_triangles], dtype=np.int64)
    cn = np.array([tuple(c.vector) for c in mesh.corner_normals], dtype=np.float64)
    arrays = {"matrix_world": mw, "positions": pos, "triangles": tris,
              "corner_normals": cn[loops]}
    for name in ("phong_study_p0", "phong_study_p1", "phong_study_p2",
                 "phong_study_n0", "phong_study_n1", "phong_study_n2"):
        attr = mesh.attributes.get(name)
        if attr is not None:
            arrays[name] = np.array([tuple(d.vector) for d in attr.data], dtype=np.float64)
            arrays["loop_triangle_polygons"] = np.array(
                [t.polygon_index for t in mesh.loop_triangles], dtype=np.int64)
    normal = mesh.attributes.get("phong_study_normal")
    if normal is not None and normal.domain == "CORNER":
        # The "Phong Study" modifier's unit world corner normals, per loop-triangle corner.
        arrays["phong_study_normal"] = np.array(
            [tuple(d.vector) for d in normal.data], dtype=np.float64)[loops]
    ev.to_mesh_clear()
    np.savez(path, **arrays)


def main(spec_path, out_dir):
    with open(spec_path, encoding="utf-8") as f:
        spec = json.load(f)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    properties = _properties()
    properties.register()
    try:
        _study(spec, out_dir)
    finally:
        # A bpy process that exits with the study properties still registered hangs (4.5).
        bpy.ops.wm.read_factory_settings(use_empty=True)
        properties.unregister()


def _compile_error(out_dir):
    """Compile a broken shader through the builder's check; write the error it raises."""
    from phong_study.builders.osl_builder import OSLBuildError, compile_script_node

    material = bpy.data.materials.new("Broken")
    if material.node_tree is None:
        material.use_nodes = True
    text = bpy.data.texts.new("broken.osl")
    text.write("shader broken(output color Color = 0) { Color = undefined_thing; }\n")
    node = material.node_tree.nodes.new("ShaderNodeScript")
    node.mode = "INTERNAL"
    node.script = text
    try:
        compile_script_node(node, material.name)
        message = "no error"
    except OSLBuildError as exc:
        message = str(exc)
    with open(os.path.join(out_dir, "compile_error.txt"), "w", encoding="utf-8") as f:
        f.write(message)


def _study(spec, out_dir):
    if spec.get("compile_error"):
        _compile_error(out_dir)
        return
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = spec["resolution"]
    scene.render.resolution_percentage = 100

    ob = _mesh_object(spec["mesh"])
    ob.matrix_world = Matrix(spec["matrix_world"])
    lights = [_light(s) for s in spec["lights"]]
    _camera(spec["camera"])

    material = bpy.data.materials.new("OSL Study")
    ps = material.phong_study
    m = spec["material"]
    ps.ambient, ps.diffuse, ps.specular = m["ambient"], m["diffuse"], m["specular"]
    ps.exponent = m["exponent"]
    ps.specular_model = m.get("specular_model", "PHONG")
    ps.shading_mode = m["shading_mode"]
    ps.backend = "OSL"
    ob.data.materials.append(material)

    from phong_study import render_settings
    from phong_study.builders import build_study
    from phong_study.builders.osl_builder import TEXT_PREFIX

    # Marked by item assignment, so the property callbacks do not build it before this does;
    # build_study (not build_osl alone) so per-pixel mode gets the "Phong Study" modifier's
    # corner normals. render_settings switches OSL on because a study material uses it.
    ps["is_study"] = True
    build_study(ob, material, scene)
    text = bpy.data.texts[TEXT_PREFIX + material.name]
    render_settings.configure_study_render(scene, "CYCLES", 1)
    with open(os.path.join(out_dir, "shader.osl"), "w", encoding="utf-8") as f:
        f.write(text.as_string())
    _export_mesh(ob, os.path.join(out_dir, "mesh.npz"))

    built = []
    for k, edits in enumerate(spec.get("renders", [{}])):
        for index, changes in edits.items():
            if index == "material":
                # Through the properties, as the UI sets them (their update callbacks).
                for name, value in changes.items():
                    setattr(ps, name, value)
                continue
            light = lights[int(index)]
            if "matrix_world" in changes:
                light.matrix_world = Matrix(changes["matrix_world"])
            if "color" in changes:
                light.data.color = changes["color"]
            if "intensity" in changes:
                from phong_study.livelinks import set_study_intensity

                set_study_intensity(light.data, changes["intensity"])
        scene.render.filepath = os.path.join(out_dir, f"render_{k}.exr")
        bpy.ops.render.render(write_still=True)
        script = material.node_tree.nodes["Phong Study OSL"]
        built.append({"node": script.as_pointer(), "bytecode_hash": script.bytecode_hash,
                      "source": text.as_string()})

    info = {"blender": bpy.app.version_string,
            "modifiers": [(md.name, md.type) for md in ob.modifiers],
            "inputs": [s.name for s in material.node_tree.nodes["Phong Study OSL"].inputs],
            "drivers": len(material.node_tree.animation_data.drivers)
            if material.node_tree.animation_data else 0,
            "built": built}
    with open(os.path.join(out_dir, "info.json"), "w", encoding="utf-8") as f:
        json.dump(info, f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
