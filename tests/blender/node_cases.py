"""Blender side of test_node_backend.py: builds one small study scene, renders it with the node
backend and prints what the test needs. Run in a bpy process (blender_runner.run_script):

    node_cases.py CASE MODE ENGINE OUT_DIR

CASE: 'sun_plane' (orthographic camera over a plane, one tilted sun), 'point_plane' (a point light
2 BU over a plane, attenuation on, rendered twice with the light moved in between, no rebuild),
'triangle' (one triangle with non-uniform scale, perspective camera, point light), 'structure'
(node counts), 'mixed' (one sphere with three materials in bands, one per mode whatever MODE is:
flat, Gouraud and per-pixel on one object, non-uniform scale; rendered, then the flat band's
material edited through its property, which rebuilds it, and rendered again).
"""

import json
import math
import os
import sys

import bpy
import phong_study
from phong_study import headless, render
from phong_study.builders import build_study
from phong_study.livelinks import set_study_intensity

CASE, MODE, ENGINE, OUT = sys.argv[1:5]


def emit(obj):
    print("PHONG_RESULT " + json.dumps(obj), flush=True)


def study_material(ambient, diffuse, specular, exponent):
    mat = bpy.data.materials.new("Study")
    s = mat.phong_study
    s.ambient, s.diffuse, s.specular, s.exponent = ambient, diffuse, specular, exponent
    s.shading_mode = MODE
    s.backend = "NODES"
    s.is_study = True
    return mat


def node_identities(ob, materials):
    """Every node of the materials' trees, their groups and the object's modifier group, as
    (tree name, node name, pointer): equal lists mean nothing was rebuilt."""
    trees = [m.node_tree for m in materials]
    trees += [n.node_tree for t in list(trees) for n in t.nodes if n.type == "GROUP"]
    mod = ob.modifiers.get("Phong Study")
    if mod is not None:
        trees.append(mod.node_group)
    return sorted([t.name, n.name, n.as_pointer()] for t in trees for n in t.nodes)


def add(ob):
    bpy.context.scene.collection.objects.link(ob)
    return ob


def ortho_camera(scale, res):
    cam = add(bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam")))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = scale
    cam.location = (0.0, 0.0, 5.0)
    scene.camera = cam
    scene.render.resolution_x = scene.render.resolution_y = res


bpy.ops.wm.read_factory_settings(use_empty=True)
phong_study.register()
scene = bpy.context.scene
result = {}

if CASE in ("sun_plane", "point_plane"):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=4, y_subdivisions=4, size=2.0)
    plane = bpy.context.object
    if CASE == "sun_plane":
        sun = add(bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN")))
        sun.rotation_euler = (math.radians(30.0), 0.0, math.radians(40.0))
        sun.data.color = (1.0, 0.8, 0.6)
        set_study_intensity(sun.data, 1.5)
        mat = study_material((0.1, 0.05, 0.0), (0.5, 0.6, 0.7), (0.3, 0.3, 0.4), 4.0)
        ortho_camera(2.0, 8)
    else:
        lamp = add(bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT")))
        lamp.location = (0.0, 0.0, 2.0)
        set_study_intensity(lamp.data, 1.0)
        lamp.data.phong_study.use_attenuation = True
        lamp.data.phong_study.attenuation = (1.0, 0.5, 0.25)
        mat = study_material((0.1, 0.1, 0.1), (0.6, 0.5, 0.4), (0.2, 0.3, 0.4), 8.0)
        # 9 px over 2 BU: the centre pixel's centre is the origin, right under the light.
        ortho_camera(2.0, 9)
    plane.data.materials.append(mat)
    build_study(plane, mat, scene)
    result["first"] = render.render_study(scene, os.path.join(OUT, "first"), ENGINE)
    if CASE == "point_plane":
        # Live link: move the light, render again without calling the builder.
        lamp.location = (0.5, 0.0, 1.0)
        result["moved"] = render.render_study(scene, os.path.join(OUT, "moved"), ENGINE)
elif CASE == "triangle":
    mesh = bpy.data.meshes.new("Tri")
    mesh.from_pydata([(-0.8, -0.6, 0.0), (0.9, -0.4, 0.1), (0.1, 0.9, -0.2)], [], [(0, 1, 2)])
    tri = add(bpy.data.objects.new("Tri", mesh))
    tri.scale = (1.5, 0.7, 1.2)
    tri.rotation_euler = (0.2, -0.1, 0.3)
    lamp = add(bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT")))
    lamp.location = (0.7, -0.5, 1.6)
    set_study_intensity(lamp.data, 1.0)   # c_l = colour (Power 4π² W)
    lamp.data.color = (0.9, 1.0, 0.8)
    mat = study_material((0.05, 0.05, 0.05), (0.7, 0.4, 0.3), (0.5, 0.5, 0.5), 6.0)
    tri.data.materials.append(mat)
    cam = add(bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam")))
    cam.location = (0.3, -0.4, 4.0)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 48, 32
    build_study(tri, mat, scene)
    bpy.context.view_layer.update()
    result["matrix_world"] = [list(r) for r in tri.matrix_world]
    result["camera"] = list(cam.matrix_world.translation)
    result["first"] = render.render_study(scene, os.path.join(OUT, "first"), ENGINE)
elif CASE == "structure":
    # k_s = 0 and two lights: no specular nodes anywhere, one light block per light.
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.object
    for name, kind in (("A", "POINT"), ("B", "SUN")):
        add(bpy.data.objects.new(name, bpy.data.lights.new(name, kind)))
    mat = study_material((0.1, 0.1, 0.1), (0.5, 0.5, 0.5), (0.0, 0.0, 0.0), 16.0)
    cube.data.materials.append(mat)
    build_study(cube, mat, scene)
    trees = [mat.node_tree] + [n.node_tree for n in mat.node_tree.nodes if n.type == "GROUP"]
    mod = cube.modifiers.get("Phong Study")
    if mod is not None:
        trees.append(mod.node_group)
    result["groups"] = sum(1 for n in mat.node_tree.nodes if n.type == "GROUP")
    result["ops"] = sorted({n.operation for t in trees for n in t.nodes
                            if n.bl_idname == "ShaderNodeMath"})
    result["vops"] = sorted({n.operation for t in trees for n in t.nodes
                             if n.bl_idname == "ShaderNodeVectorMath"})
    result["stored"] = sorted(n.inputs["Name"].default_value for t in trees for n in t.nodes
                              if n.bl_idname == "GeometryNodeStoreNamedAttribute")
    result["attributes"] = sorted(n.attribute_name for n in mat.node_tree.nodes
                                  if n.bl_idname == "ShaderNodeAttribute")
    result["aovs"] = sorted(n.aov_name for n in mat.node_tree.nodes
                            if n.bl_idname == "ShaderNodeOutputAOV")
    result["drivers"] = len(mat.node_tree.animation_data.drivers) \
        if mat.node_tree.animation_data else 0
    result["modifier"] = mod is not None
elif CASE == "mixed":
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=1.0)
    ball = bpy.context.object
    bpy.ops.object.shade_smooth()
    ball.scale = (1.3, 0.8, 1.0)
    lamp = add(bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT")))
    lamp.location = (2.0, -2.5, 2.0)
    set_study_intensity(lamp.data, 1.0)
    mats = []
    for name, mode, kd, model in (("Bottom", "FLAT", (0.7, 0.2, 0.2), "PHONG"),
                                  ("Middle", "GOURAUD", (0.2, 0.7, 0.2), "BLINN"),
                                  ("Top", "PHONG", (0.2, 0.2, 0.7), "PHONG")):
        mat = bpy.data.materials.new(name)
        s = mat.phong_study
        s.ambient, s.diffuse, s.specular = (0.05, 0.05, 0.05), kd, (0.4, 0.4, 0.4)
        s.exponent, s.specular_model = 12.0, model
        s.shading_mode, s.backend = mode, "NODES"
        s.is_study = True
        ball.data.materials.append(mat)
        mats.append(mat)
    for poly in ball.data.polygons:
        z = poly.center.z
        poly.material_index = 0 if z < -0.35 else (1 if z < 0.35 else 2)
    cam = add(bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam")))
    cam.location = (0.3, -4.0, 1.2)
    cam.rotation_euler = (math.radians(74.0), 0.0, math.radians(4.3))
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    for mat in mats:
        build_study(ball, mat, scene)
    result["first"] = render.render_study(scene, os.path.join(OUT, "first"), ENGINE)
    result["nodes_before"] = node_identities(ball, mats)
    # Value-only edits (update callbacks) set sockets, no rebuild; the modifier must keep the
    # other two materials' faces right.
    mats[0].phong_study.diffuse = (0.9, 0.6, 0.1)
    mats[1].phong_study.exponent = 3.5
    mats[2].phong_study.exponent = 40.0
    mats[2].phong_study.specular = (0.6, 0.2, 0.3)
    result["nodes_after"] = node_identities(ball, mats)
    result["edited"] = render.render_study(scene, os.path.join(OUT, "edited"), ENGINE)
    # A term that goes (k_s = 0) changes what the tree holds: that one is rebuilt.
    mats[2].phong_study.specular = (0.0, 0.0, 0.0)
    result["nodes_rebuilt"] = node_identities(ball, mats)
    result["rebuilt"] = render.render_study(scene, os.path.join(OUT, "rebuilt"), ENGINE)
    mod = ball.modifiers.get("Phong Study")
    result["stored"] = sorted(n.inputs["Name"].default_value for n in mod.node_group.nodes
                              if n.bl_idname == "GeometryNodeStoreNamedAttribute")
else:
    raise SystemExit(f"unknown case {CASE}")

emit(result)
headless.finish(0)
