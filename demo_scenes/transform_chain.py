"""Demo: the transform chain p' = D P C⁻¹ M p for one vertex, marked on the render.

M (object → world), C (camera → world), P (camera → clip/NDC) and D (NDC → pixels) come from
the scene file the study render exported, through ``blender_phong.transform``; each step is
printed. The projected pixel is marked on the render, and checked two ways: against Blender's
own ``world_to_camera_view``, and against the render (the pixel and its neighbours show the
object).

    blender --background --python demo_scenes/transform_chain.py -- --out DIR [--resolution W H]
    blender-phong demo transform_chain -o DIR
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as demo  # noqa: E402
import numpy as np  # noqa: E402

NAME = "transform_chain"
ZOOM_PX = 15  # side of the zoomed crop around the vertex, in render pixels


def _show(name, m):
    print(f"{name} =")
    print(np.array2string(np.asarray(m), precision=4, suppress_small=True, max_line_width=100))


def main():
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    from blender_phong import transform
    from blender_phong.scene import Scene

    args = demo.parse_args(NAME, __doc__.split("\n\n")[0], resolution=(480, 360))
    scene = demo.new_scene()
    box = demo.mesh_object(scene, "Box", [(x, y, z) for x in (-1, 1) for y in (-1, 1)
                                          for z in (-1, 1)],
                           [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6),
                            (0, 2, 6, 4), (1, 5, 7, 3)], smooth=False)
    box.location = (0.3, 0.2, 0.1)
    box.rotation_euler = (0.35, -0.25, 0.7)
    box.scale = (1.0, 0.7, 0.5)
    demo.give_material(box, demo.material("Sand", (0.75, 0.6, 0.35)))
    demo.point_light(scene, "Key", (3.0, -4.0, 4.0), (1.0, 1.0, 1.0))
    demo.sun_light(scene, "Fill", (1.1, 0.2, -0.6), (0.25, 0.25, 0.3))
    cam = demo.camera(scene, (1.5, -5.5, 2.4), (0.2, 0.1, 0.0), lens=45,
                      resolution=args.resolution)
    demo.apply_study(scene, [box], mode="PHONG", ambient=(0.04, 0.04, 0.04),
                     specular=(0.3, 0.3, 0.3), exponent=20.0)
    out = os.path.join(args.out, "render")
    checks = []
    result = demo.study_render(scene, out, "phong", checks)

    # The chain, from the files the evaluator reads (the same numbers it projects with).
    exported = Scene.load(result["scene"])
    obj = next(o for o in exported.objects if o.name == "Box")
    camera = exported.camera
    M, C = obj.matrix_world, camera.matrix_world
    C_inv = transform.camera_inverse(C)
    P, D = transform.P_matrix(camera), transform.D_matrix(camera)
    # The vertex nearest the camera: on a convex box it is always visible and never on the
    # outline, so the pixel under it must show the box.
    world = transform.transform_points(M, obj.positions)
    index = int(np.argmin(np.linalg.norm(world - camera.position, axis=1)))
    p = np.append(obj.positions[index], 1.0)
    print(f"vertex {index} of '{obj.name}', object space p = {p}")
    for name, m in (("M", M), ("C", C), ("C⁻¹", C_inv), ("P", P), ("D", D)):
        _show(name, m)
    steps = [("world  M p", M @ p), ("camera C⁻¹ M p", C_inv @ M @ p),
             ("clip   P C⁻¹ M p", P @ C_inv @ M @ p)]
    for label, v in steps:
        print(f"{label:20s} = {np.array2string(v, precision=5, suppress_small=True)}")
    clip = steps[-1][1]
    ndc = np.append(clip[:3] / clip[3], 1.0)
    window = D @ ndc
    print(f"{'NDC    (÷ w)':20s} = {np.array2string(ndc, precision=5)}")
    print(f"{'window D · NDC':20s} = {np.array2string(window, precision=5)}  (pixels from the "
          "bottom-left)")
    chained, _ = transform.project(camera, M, obj.positions[index])
    demo.check("project() = the steps above", np.allclose(chained, window[:3], atol=1e-9),
               checks, difference_px=float(np.abs(chained[:2] - window[:2]).max()))

    # Independent: Blender's own projection of the same world point.
    w, h = transform.image_size(camera)
    ours_world = Vector(tuple(world[index]))
    blender_world = bpy.data.objects["Box"].matrix_world @ bpy.data.objects["Box"].data \
        .vertices[index].co
    ndc_b = world_to_camera_view(scene, cam, blender_world)
    blender_px = np.array([ndc_b.x * w, ndc_b.y * h])
    gap = float(np.abs(blender_px - window[:2]).max())
    demo.check("Blender's world_to_camera_view agrees", gap <= 1e-3, checks,
               blender_px=blender_px.round(4).tolist(), ours_px=window[:2].round(4).tolist(),
               difference_px=gap, world_difference=float((ours_world - blender_world).length))

    layers = demo.read_layers(result["render"])
    rgb = layers["Combined"][..., :3]
    # One convention in the picture and its labels: window coordinates, x to the right and y up
    # from the image's bottom-left corner, as D gives them; pixel (x, y) spans [x, x+1) × [y, y+1).
    # ``row`` is only where that pixel sits in the top-down array.
    col, y_px = int(np.floor(window[0])), int(np.floor(window[1]))
    row = h - 1 - y_px
    around = demo.covered(rgb)[max(row - 1, 0):row + 2, max(col - 1, 0):col + 2]
    demo.check("the marked pixel and its 8 neighbours show the box",
               around.size == 9 and bool(np.all(around)), checks, pixel=[col, y_px],
               covered=int(around.sum()))

    marked = demo.mark(rgb, col, row, radius=max(4, args.resolution[0] // 60))
    half = ZOOM_PX // 2
    padded = np.pad(rgb, ((half, half), (half, half), (0, 0)))
    crop = padded[row:row + ZOOM_PX, col:col + ZOOM_PX]
    scale = max(1, min(h // ZOOM_PX, w // ZOOM_PX))
    zoom = np.repeat(np.repeat(crop, scale, axis=0), scale, axis=1)
    canvas = np.zeros_like(rgb)
    zh, zw = zoom.shape[:2]
    oy, ox = (h - zh) // 2, (w - zw) // 2
    canvas[oy:oy + zh, ox:ox + zw] = zoom
    canvas = demo.mark(canvas, ox + half * scale + scale // 2, oy + half * scale + scale // 2,
                       radius=max(2, scale // 2 + 1))
    tiles = [(marked, [f"p' = D P C⁻¹ M p = ({window[0]:.2f}, {window[1]:.2f})",
                       f"vertex {index}; Blender agrees to {gap:.1e} px"]),
             (canvas, [f"pixel (x, y) = ({col}, {y_px}), {scale}× zoom",
                       "the vertex sits on the marked pixel"])]
    images = []
    demo.write_sheet(os.path.join(args.out, f"{NAME}.png"), [tiles],
                     title="The transform chain for one vertex (window coordinates: pixels "
                     "from the bottom-left)", log=images)
    facts = {"vertex": index, "object_point": p, "M": M, "C": C, "C_inv": C_inv, "P": P, "D": D,
             "window": window[:3], "blender_px": blender_px, "pixel": [col, y_px]}
    return demo.write_record(args.out, NAME, images, checks, facts=facts)


if __name__ == "__main__":
    demo.run(main)
