"""Run inside a real Blender (``blender --background --python blender_scene.py -- OUT.blend``):
a user's scene, saved as a .blend, for the operator and GUI checks.

Principled materials with their own base colours, a smooth UV sphere and a flat box with two
material slots (a mesh-level and an object-level material), a point and a sun light, a camera at
160x120, the default view transform (AgX in 5.x). Add-ons stay as installed (read_homefile keeps
them; read_factory_settings would switch the extension off).
"""

import sys

import bmesh
import bpy
from mathutils import Vector


def material(name, colour):
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:
        mat.use_nodes = True
    mat.diffuse_color = (*colour, 1.0)
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*colour, 1.0)
    return mat


def mesh(name, build, smooth):
    me = bpy.data.meshes.new(name)
    bm = bmesh.new()
    build(bm)
    bm.to_mesh(me)
    bm.free()
    me.polygons.foreach_set("use_smooth", [smooth] * len(me.polygons))
    me.update()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def main(path):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    sphere = mesh("Sphere", lambda bm: bmesh.ops.create_uvsphere(
        bm, u_segments=24, v_segments=12, radius=1.0), smooth=True)
    sphere.location = (-1.2, 0.0, 0.0)
    sphere.data.materials.append(material("Clay", (0.8, 0.3, 0.15)))
    box = mesh("Box", lambda bm: bmesh.ops.create_cube(bm, size=1.3), smooth=False)
    box.location = (1.3, 0.0, 0.0)
    box.rotation_euler = (0.4, 0.2, 0.7)
    box.data.materials.append(material("Blue", (0.1, 0.2, 0.9)))
    box.data.materials.append(material("Green", (0.1, 0.7, 0.2)))
    for i, poly in enumerate(box.data.polygons):
        poly.material_index = i % 2
    box.material_slots[1].link = "OBJECT"
    box.material_slots[1].material = material("Gold", (1.0, 0.8, 0.2))
    for name, kind, location, colour in (("Key", "POINT", (2.5, -3.0, 3.0), (1.0, 0.95, 0.9)),
                                         ("Fill", "SUN", (0.0, 0.0, 5.0), (0.3, 0.35, 0.5))):
        light = bpy.data.objects.new(name, bpy.data.lights.new(name, kind))
        light.location = location
        light.data.color = colour
        scene.collection.objects.link(light)
    bpy.data.objects["Fill"].rotation_euler = (0.7, -0.4, 0.3)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location = (0.0, -6.5, 2.0)
    cam.rotation_euler = (-cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    scene.render.resolution_percentage = 100
    bpy.context.view_layer.update()
    assert Vector(cam.location).length > 0
    bpy.ops.wm.save_as_mainfile(filepath=path)
    print("PHONG_RESULT {}")


main(sys.argv[sys.argv.index("--") + 1])
