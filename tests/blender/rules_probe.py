"""Blender side of tests/test_stability_rules.py: the formula's node graph or its OSL library at
chosen inputs. Run in a bpy process (blender_runner.run_script):

    rules_probe.py nodes|osl CASES.json OUT.json WORK_DIR

nodes: per case, a geometry-node tree on a one-vertex mesh runs the add-on's own
``builders.common.light_terms`` (the nodes every node-backend material is made of) with P, n, e,
the light and c_l as constant inputs, and stores the three terms as point attributes; the
evaluated mesh is read back.

osl: one shader holds every case: the add-on's own generated light block
(``builders.osl_source.light_block``, with the library functions it calls and the constants'
``#define`` lines) behind ``if (case == i)``, with the case's values as locals. Cycles renders it
on a plane seen by an orthographic camera, one pixel per case and term (x: the case, y: the
term), 1 sample at the pixel centre; Blender's own image reader reads the EXR back.

OUT.json: case name → [ambient, diffuse, specular], each [r, g, b].
"""

import json
import math
import os
import sys

import bpy
from phong_study import headless
from phong_study.builders import common, osl_source

BACKEND, CASES, OUT, WORK = sys.argv[1:5]
C = (1.0, 0.8, 0.5)
K = {"ambient": (0.1, 0.2, 0.3), "diffuse": (0.5, 0.4, 0.3), "specular": (0.6, 0.7, 0.8)}


def nodes_case(case, index):
    mesh = bpy.data.meshes.new(f"case{index}")
    mesh.from_pydata([(0.0, 0.0, 0.0)], [], [])
    ob = bpy.data.objects.new(f"case{index}", mesh)
    bpy.context.scene.collection.objects.link(ob)
    group = bpy.data.node_groups.new(f"rules{index}", "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    if hasattr(group, "is_modifier"):
        group.is_modifier = True
    g = common.Graph(group)

    def vector(v):
        node = g.node("FunctionNodeInputVector")
        node.vector = v
        return node.outputs[0]

    light = case["light"]
    spec = {"type": light["type"], "radiance": vector(C), "attenuation": None}
    if light["type"] == "SUN":
        spec["axis"] = vector(light["direction"])
    else:
        spec["position"] = vector(light["position"])
    out = common.light_terms(g, vector(case["P"]), vector(case["n"]), vector(case["e"]), spec,
                             K, common.TERMS, case["model"], case["exponent"], "rules")
    geometry = group.nodes.new("NodeGroupInput").outputs[0]
    for term in common.TERMS:
        store = g.node("GeometryNodeStoreNamedAttribute", data_type="FLOAT_VECTOR",
                       domain="POINT")
        store.inputs["Name"].default_value = term
        group.links.new(geometry, store.inputs["Geometry"])
        group.links.new(out[term], store.inputs["Value"])
        geometry = store.outputs["Geometry"]
    group.links.new(geometry, group.nodes.new("NodeGroupOutput").inputs[0])
    ob.modifiers.new("rules", "NODES").node_group = group
    return ob


def run_nodes(cases):
    objects = [nodes_case(c, i) for i, c in enumerate(cases)]
    depsgraph = bpy.context.evaluated_depsgraph_get()
    result = {}
    for case, ob in zip(cases, objects):
        mesh = ob.evaluated_get(depsgraph).data
        result[case["name"]] = [list(mesh.attributes[t].data[0].vector) for t in common.TERMS]
    return result


def _osl(values, kind):
    return f"{kind}({', '.join(repr(float(x)) for x in values)})"


def _euler(direction):
    """XYZ Euler angles (radians) whose +Z axis is ``direction`` (unit): no X rotation, then Y by
    the polar angle, Z by the azimuth (osl library: phong_study_euler_z)."""
    x, y, z = direction
    return (0.0, math.acos(max(-1.0, min(1.0, z))), math.atan2(y, x))


def osl_shader(cases):
    # The outputs every study shader has (osl_source.OUTPUTS, which compile_script_node checks).
    lines = ["shader phong_study_rules(output color Color = 0, output color ambient = 0,",
             "    output color diffuse = 0, output color specular = 0)", "{",
             "    int which = (int) floor(P[0]);",
             "    int row = (int) floor(P[1]);",
             "    color amb = 0, dif = 0, spe = 0;"]
    for i, case in enumerate(cases):
        light = case["light"]
        zero = case["exponent"] == 0.0
        block = osl_source.light_block(0, {"name": case["name"], "type": light["type"],
                                           "attenuation": False},
                                       common.TERMS, case["model"], zero)
        lines += [f"    {'if' if i == 0 else 'else if'} (which == {i}) {{",
                  f"        point Pe = {_osl(case['P'], 'point')};",
                  f"        normal n = {_osl(case['n'], 'normal')};",
                  f"        vector e = {_osl(case['e'], 'vector')};"]
        for term, name in osl_source.COEFFICIENT.items():
            lines.append(f"        color {name} = {_osl(K[term], 'color')};")
        lines.append(f"        float exponent = {float(case['exponent'])!r};")
        if light["type"] == "SUN":
            euler = _osl(_euler(light["direction"]), "vector")
            lines.append(f"        vector L0_rotation = {euler};")
        else:
            lines.append(f"        point L0_position = {_osl(light['position'], 'point')};")
        lines += [f"        color L0_color = {_osl(C, 'color')};",
                  "        float L0_intensity = 1.0;"]
        lines += ["        " + x for x in block] + ["    }"]
    lines += ["    ambient = amb;", "    diffuse = dif;", "    specular = spe;",
              "    Color = row == 0 ? amb : (row == 1 ? dif : spe);", "}"]
    return osl_source.assemble(["// Phong Study: the stability rules' cases"],
                               "\n".join(lines) + "\n")


def run_osl(cases):
    from phong_study.builders.osl_builder import compile_script_node

    scene = bpy.context.scene
    k = len(cases)
    mesh = bpy.data.meshes.new("plane")
    mesh.from_pydata([(0, 0, 0), (k, 0, 0), (k, 3, 0), (0, 3, 0)], [], [(0, 1, 2, 3)])
    plane = bpy.data.objects.new("plane", mesh)
    scene.collection.objects.link(plane)
    mat = bpy.data.materials.new("rules")
    if mat.node_tree is None:
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    text = bpy.data.texts.new("rules.osl")
    source = osl_shader(cases)
    text.write(source)
    with open(os.path.join(WORK, "rules.osl"), "w", encoding="utf-8") as f:
        f.write(source)
    script = tree.nodes.new("ShaderNodeScript")
    script.mode = "INTERNAL"
    script.script = text
    compile_script_node(script, mat.name)
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 1.0
    tree.links.new(script.outputs["Color"], emission.inputs["Color"])
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    mesh.materials.append(mat)

    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = float(max(k, 3))
    cam.location = (k / 2.0, 1.5, 5.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.world = None
    render = scene.render
    render.engine = "CYCLES"
    render.resolution_x, render.resolution_y, render.resolution_percentage = k, 3, 100
    render.image_settings.file_format = "OPEN_EXR"
    render.image_settings.color_depth = "32"
    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.shading_system = True
    cycles.samples = 1
    cycles.use_denoising = False
    cycles.use_adaptive_sampling = False
    cycles.filter_width = 0.01
    cycles.max_bounces = 0
    scene.view_settings.view_transform = "Standard"
    path = os.path.join(WORK, "rules.exr")
    render.filepath = path
    bpy.ops.render.render(write_still=True)

    image = bpy.data.images.load(path)
    pixels = list(image.pixels)             # bottom row first, RGBA
    result = {}
    for i, case in enumerate(cases):
        result[case["name"]] = [pixels[(row * k + i) * 4:(row * k + i) * 4 + 3]
                                for row in range(3)]
    return result


def main():
    with open(CASES, encoding="utf-8") as f:
        cases = json.load(f)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = run_nodes(cases) if BACKEND == "nodes" else run_osl(cases)
    with open(OUT, "w", encoding="utf-8") as f:
        json.dump(result, f)


main()
headless.finish(0)
