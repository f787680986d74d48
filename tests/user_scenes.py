"""A catalogue of users' own scenes (docs/scenes.md): the kinds of .blend people bring, each saved
by this script and rendered by the tests with ``blender-phong render`` (tests/blender/
test_user_scenes.py): every scene either PASSes Verify or is refused with its named reason.

Run in Blender (bpy): ``python tests/user_scenes.py OUT_DIR [NAME ...] [--settings JSON]``
writes ``OUT_DIR/NAME.blend`` for each scene (all when no name is given). ``--settings`` writes
one scene, ``toggles``, with the render settings in JSON (``{"render.use_border": true, ...}``,
see :data:`TOGGLES`) set on the base scene: the property test's input.

Imported without bpy (the tests), it gives :data:`EXPECTED` and :data:`TOGGLES`.

Every scene starts from :func:`base`: a camera, a point light, a smooth sphere with the user's
own Principled material, at 48 × 36 pixels; then its one kind of content or setting.
"""

import json
import math
import os
import sys

#: name → None (renders and PASSes Verify) or the fragments of its one refusal line.
EXPECTED = {
    "several_collections": None,
    "excluded_collection": None,
    "parent_disabled_for_render": None,
    "second_view_layer": None,
    "single_layer_render": None,
    "camera_ray_invisible": None,
    "holdout_object": None,
    "holdout_collection": None,
    "indirect_only_collection": None,
    "shadow_catcher": ("'Floor' is a shadow catcher", "Shadow Catcher"),
    "light_linking": ("Light 'Lamp' lights only the collection 'OnlyThese' (Light Linking)",
                      "clear its Light Linking receiver collection"),
    "border": None,
    "border_crop": None,
    "empty_border": ("The render border of scene 'Scene' covers 0x17 pixels",
                     "Render Region"),
    "freestyle": None,
    "stamp": None,
    "simplify": None,
    "gn_is_viewport": None,
    "render_levels": None,
    "collection_instance": None,
    "gn_instances": None,
    "particles": None,
    "modifiers": None,
    "custom_normals": None,
    "linked_duplicates": None,
    "constraints": None,
    "layer_samples_and_override": None,
    "production_settings": None,
    "hidden_in_viewport": None,
}

#: The render settings the property test toggles on the base scene: setting → the value it
#: gets when toggled (the base scene has Blender's defaults).
TOGGLES = {
    "render.use_border": True,
    "render.use_crop_to_border": True,
    "render.use_freestyle": True,
    "render.use_stamp": True,
    "render.use_simplify": True,
    "render.use_motion_blur": True,
    "render.film_transparent": True,
    "render.resolution_percentage": 50,
    "render.pixel_aspect_x": 2.0,
    "render.use_compositing": True,
    "render.dither_intensity": 5.0,
    "view_settings.view_transform": "Filmic",
    "view_settings.exposure": 1.5,
    "cycles.use_denoising": True,
    "cycles.samples": 7,
    "cycles.use_layer_samples": "USE",
    "view_layer.samples": 3,
    "view_layer.material_override": True,
    "render.use_multiview": True,
    "cycles.feature_set": "EXPERIMENTAL",
    "camera.dof.use_dof": True,
}

SIZE = (48, 36)


def _build(out, names, settings):  # noqa: C901 -- one short recipe per scene
    import bpy

    def base():
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        scene.render.resolution_x, scene.render.resolution_y = SIZE
        scene.render.resolution_percentage = 100
        sphere = mesh("Sphere", "uv_sphere", location=(0.0, 0.0, 0.0), smooth=True,
                      segments=12, ring_count=6, radius=1.0)
        sphere.data.materials.append(principled("Clay", (0.8, 0.35, 0.2)))
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        scene.collection.objects.link(cam)
        cam.location = (0.0, -7.0, 0.0)
        cam.rotation_euler = (math.pi / 2, 0.0, 0.0)
        scene.camera = cam
        lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
        lamp.location = (2.0, -3.0, 3.0)
        scene.collection.objects.link(lamp)
        return scene

    def principled(name, colour):
        mat = bpy.data.materials.new(name)
        if mat.node_tree is None:
            mat.use_nodes = True
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (
            *colour, 1.0)
        return mat

    def mesh(name, kind, location, smooth=False, collection=None, **kw):
        getattr(bpy.ops.mesh, f"primitive_{kind}_add")(location=location, **kw)
        ob = bpy.context.object
        ob.name = name
        if smooth:
            for p in ob.data.polygons:
                p.use_smooth = True
        if collection is not None:
            for c in list(ob.users_collection):
                c.objects.unlink(ob)
            collection.objects.link(ob)
        return ob

    def collection(name, parent=None):
        col = bpy.data.collections.new(name)
        (parent or bpy.context.scene.collection).children.link(col)
        return col

    def layer_collection(name, layer=None):
        def find(lc):
            if lc.name == name:
                return lc
            for child in lc.children:
                if (got := find(child)) is not None:
                    return got
            return None
        return find((layer or bpy.context.view_layer).layer_collection)

    def cube(name, location, size=0.8, **kw):
        ob = mesh(name, "cube", location, size=size, **kw)
        ob.data.materials.append(principled(name + "Paint", (0.2, 0.5, 0.8)))
        return ob

    def save(name):
        bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, name + ".blend"))

    def node_group(name):
        tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        return tree, tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")

    recipes = {}

    def recipe(fn):
        recipes[fn.__name__] = fn
        return fn

    @recipe
    def several_collections():
        props = collection("Props")
        inner = collection("Shelf", props)
        cube("Box", (1.6, 0.0, 0.8), collection=inner)
        cube("Crate", (-1.6, 0.0, -0.8), collection=props)

    @recipe
    def excluded_collection():
        # a mesh with the user's own material in a collection excluded from the view layer
        cube("Hidden", (1.6, 0.0, 0.0), collection=collection("Archive"))
        layer_collection("Archive").exclude = True

    @recipe
    def parent_disabled_for_render():
        parent = collection("Backstage")
        cube("Prop", (1.6, 0.0, 0.0), collection=collection("Props", parent))
        parent.hide_render = True

    @recipe
    def second_view_layer():
        # the second layer shows another object; the active (first) layer renders
        cube("OnlyInSecond", (1.6, 0.0, 0.0), collection=collection("Extras"))
        scene = bpy.context.scene
        first = scene.view_layers[0]
        second = scene.view_layers.new("Second")
        layer_collection("Extras", first).exclude = True
        layer_collection("Extras", second).exclude = False
        bpy.context.window.view_layer = first

    @recipe
    def single_layer_render():
        second_view_layer()
        bpy.context.scene.render.use_single_layer = True

    @recipe
    def camera_ray_invisible():
        cube("Ghost", (0.0, -2.0, 0.0)).visible_camera = False

    @recipe
    def holdout_object():
        cube("Mask", (0.6, -2.0, 0.3), size=0.6).is_holdout = True

    @recipe
    def holdout_collection():
        cube("Mask", (0.6, -2.0, 0.3), size=0.6, collection=collection("Masks"))
        layer_collection("Masks").holdout = True

    @recipe
    def indirect_only_collection():
        cube("Bounce", (0.6, -2.0, 0.3), size=0.6, collection=collection("Indirect"))
        layer_collection("Indirect").indirect_only = True

    @recipe
    def shadow_catcher():
        floor = mesh("Floor", "plane", (0.0, 0.0, -1.0), size=6.0)
        floor.is_shadow_catcher = True

    @recipe
    def light_linking():
        only = collection("OnlyThese")
        bpy.data.objects["Lamp"].light_linking.receiver_collection = only

    @recipe
    def border():
        r = bpy.context.scene.render
        r.use_border = True
        r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = 0.3, 0.81, 0.17, 0.66

    @recipe
    def border_crop():
        border()
        bpy.context.scene.render.use_crop_to_border = True

    @recipe
    def empty_border():
        border()
        r = bpy.context.scene.render
        r.border_max_x = r.border_min_x + 0.001  # 48 px x 0.001: no pixel

    @recipe
    def freestyle():
        bpy.context.scene.render.use_freestyle = True
        bpy.context.scene.render.line_thickness = 3.0

    @recipe
    def stamp():
        r = bpy.context.scene.render
        r.use_stamp = True
        r.use_stamp_note = True
        r.stamp_note_text = "take 3"

    @recipe
    def simplify():
        sphere = bpy.data.objects["Sphere"]
        sub = sphere.modifiers.new("Subdivision", "SUBSURF")
        sub.levels, sub.render_levels = 2, 2
        r = bpy.context.scene.render
        r.use_simplify = True
        r.simplify_subdivision = 0
        r.simplify_subdivision_render = 1

    @recipe
    def gn_is_viewport():
        # viewport: the sphere as it is; render: the sphere moved up by 0.4
        sphere = bpy.data.objects["Sphere"]
        tree, gi, go = node_group("Draft")
        switch = tree.nodes.new("GeometryNodeSwitch")
        switch.input_type = "GEOMETRY"
        is_viewport = tree.nodes.new("GeometryNodeIsViewport")
        move = tree.nodes.new("GeometryNodeTransform")
        move.inputs["Translation"].default_value = (0.0, 0.0, 0.4)
        tree.links.new(gi.outputs[0], move.inputs[0])
        tree.links.new(is_viewport.outputs[0], switch.inputs["Switch"])
        tree.links.new(move.outputs[0], switch.inputs["False"])
        tree.links.new(gi.outputs[0], switch.inputs["True"])
        tree.links.new(switch.outputs[0], go.inputs[0])
        sphere.modifiers.new("Draft", "NODES").node_group = tree

    @recipe
    def render_levels():
        mod = bpy.data.objects["Sphere"].modifiers.new("Smooth", "SUBSURF")
        mod.levels, mod.render_levels = 1, 2

    @recipe
    def collection_instance():
        trees = bpy.data.collections.new("Trees")
        cube("Trunk", (0.0, 0.0, 0.0), size=0.5, collection=trees)
        for k, x in enumerate((-1.7, 1.7)):
            grove = bpy.data.objects.new(f"Grove{k}", None)
            grove.instance_type, grove.instance_collection = "COLLECTION", trees
            grove.location = (x, -0.5, 0.4 * k)
            grove.rotation_euler = (0.3, 0.2 * k, 0.5)
            bpy.context.scene.collection.objects.link(grove)

    @recipe
    def gn_instances():
        pebble = cube("Pebble", (0.0, 3.0, 5.0), size=0.25)
        pebble.hide_render = False
        grid = mesh("Grid", "grid", (0.0, -1.5, -0.9), x_subdivisions=3, y_subdivisions=2,
                    size=2.5)
        tree, gi, go = node_group("Scatter")
        iop = tree.nodes.new("GeometryNodeInstanceOnPoints")
        info = tree.nodes.new("GeometryNodeObjectInfo")
        info.inputs["Object"].default_value = pebble
        info.inputs["As Instance"].default_value = True
        tree.links.new(gi.outputs[0], iop.inputs["Points"])
        tree.links.new(info.outputs["Geometry"], iop.inputs["Instance"])
        tree.links.new(iop.outputs[0], go.inputs[0])
        grid.modifiers.new("Scatter", "NODES").node_group = tree

    @recipe
    def particles():
        pebble = cube("Pebble", (0.0, 3.0, 5.0), size=0.25)
        emitter = mesh("Emitter", "plane", (0.0, -1.5, -0.9), size=2.5)
        emitter.modifiers.new("Scatter", "PARTICLE_SYSTEM")
        ps = emitter.particle_systems[0].settings
        ps.count, ps.frame_start, ps.frame_end = 6, 1, 1
        ps.physics_type = "NO"
        ps.particle_size = 1.0
        ps.render_type, ps.instance_object = "OBJECT", pebble
        ps.display_percentage = 100
        emitter.show_instancer_for_render = False

    @recipe
    def modifiers():
        box = cube("Box", (1.5, 0.0, 0.0), size=0.6)
        box.modifiers.new("Bevel", "BEVEL").width = 0.1
        arr = box.modifiers.new("Array", "ARRAY")
        arr.count, arr.relative_offset_displace = 2, (0.0, 0.0, 1.5)
        sphere = bpy.data.objects["Sphere"]
        sphere.modifiers.new("Subdivision", "SUBSURF").levels = 1
        sphere.modifiers["Subdivision"].render_levels = 1

    @recipe
    def custom_normals():
        box = cube("Box", (1.5, 0.0, 0.0), size=0.8)
        box.rotation_euler = (0.4, 0.3, 0.2)
        n = len(box.data.loops)
        box.data.normals_split_custom_set([(0.3, -0.8, 0.5)] * n)

    @recipe
    def linked_duplicates():
        sphere = bpy.data.objects["Sphere"]
        for k, x in enumerate((-1.8, 1.8)):
            twin = sphere.copy()  # shares the mesh
            twin.name = f"Twin{k}"
            twin.location = (x, 0.5, 0.3 * k)
            twin.scale = (0.6, 0.6, 0.9)
            bpy.context.scene.collection.objects.link(twin)

    @recipe
    def constraints():
        box = cube("Follower", (0.0, 0.0, 0.0), size=0.5)
        target = bpy.data.objects.new("Target", None)
        target.location = (1.5, -0.5, 0.6)
        bpy.context.scene.collection.objects.link(target)
        c = box.constraints.new("COPY_LOCATION")
        c.target = target
        t = box.constraints.new("TRACK_TO")
        t.target = bpy.data.objects["Camera"]

    @recipe
    def layer_samples_and_override():
        scene = bpy.context.scene
        scene.cycles.use_layer_samples = "USE"
        scene.view_layers[0].samples = 3
        scene.view_layers[0].material_override = principled("Override", (0.9, 0.9, 0.9))

    @recipe
    def production_settings():
        scene = bpy.context.scene
        r = scene.render
        r.resolution_x, r.resolution_y, r.resolution_percentage = 96, 72, 50
        r.pixel_aspect_x = 1.5
        r.use_motion_blur = True
        r.film_transparent = True
        r.dither_intensity = 2.0
        scene.view_settings.view_transform = "Filmic" if bpy.app.version < (4, 0, 0) else "AgX"
        scene.view_settings.exposure = 0.7
        scene.view_settings.gamma = 1.3
        scene.cycles.samples = 64
        scene.cycles.use_denoising = True
        scene.cycles.max_bounces = 8
        scene.render.use_compositing = True
        scene.render.use_persistent_data = True
        scene.render.use_multiview = True
        if hasattr(scene.cycles, "feature_set"):  # 4.5; gone in 5.x
            scene.cycles.feature_set = "EXPERIMENTAL"
        cam = bpy.data.objects["Camera"].data
        cam.dof.use_dof = True
        cam.dof.focus_distance = 3.0
        cam.dof.aperture_fstop = 0.5
        scene.frame_current = 7
        bpy.data.objects["Sphere"].location.x = 0.3

    @recipe
    def hidden_in_viewport():
        # the eye icon hides an object in the viewport only: it still renders
        box = cube("Box", (1.5, 0.0, 0.0), size=0.7)
        box.hide_set(True)
        cube("Crate", (-1.5, 0.0, 0.0), size=0.7).hide_viewport = True

    def toggles():
        scene = bpy.context.scene
        for key, value in settings.items():
            owner, _, attr = key.rpartition(".")
            target = {"render": scene.render, "cycles": scene.cycles,
                      "view_settings": scene.view_settings,
                      "view_layer": scene.view_layers[0],
                      "camera.dof": bpy.data.objects["Camera"].data.dof}[owner]
            if key == "view_layer.material_override":
                value = principled("Override", (0.9, 0.9, 0.9)) if value else None
            if not hasattr(target, attr):
                continue  # a setting this Blender does not have
            if key == "render.use_border" and value:
                scene.render.border_min_x, scene.render.border_max_x = 0.21, 0.77
                scene.render.border_min_y, scene.render.border_max_y = 0.1, 0.6
            setattr(target, attr, value)

    if settings is not None:
        base()
        toggles()
        save("toggles")
        return
    for name in names or EXPECTED:
        base()
        recipes[name]()
        save(name)


def main(argv):
    out, rest = argv[0], argv[1:]
    settings = None
    if "--settings" in rest:
        i = rest.index("--settings")
        settings = json.loads(rest[i + 1])
        rest = rest[:i] + rest[i + 2:]
    _build(out, rest, settings)
    print("BUILT", flush=True)


if __name__ == "__main__":
    # a Blender program passes the script's arguments after "--"
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
    import bpy

    if not bpy.app.binary_path:  # the bpy wheel: end without its exit handlers
        from phong_study import headless
        headless.finish(0)
