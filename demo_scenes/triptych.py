"""Demo: flat, Gouraud and Phong shading side by side on one low-poly sphere (a triptych).

Flat lights each triangle once (at its centroid, with the face normal): facets. Gouraud lights
each vertex and interpolates the colours: smooth, but the highlight smears along the edges.
Phong interpolates the normals and lights every pixel: a round highlight. Two lights: the white
Key point light (upper right) and a dim blue Fill sun, whose small second highlight shows at the
upper left. Each tile is its own study render, verified against the evaluator, and labelled with
its mode, its lighting evaluations (the lecture's cost) and its render time (median of warm
renders, which hardly depends on the mode: docs/accuracy-vs-time.md).

    blender --background --python demo_scenes/triptych.py -- --out DIR [--resolution W H]
    blender-phong demo triptych -o DIR
"""

import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as demo  # noqa: E402

from blender_phong import cost, variants  # noqa: E402

NAME = "triptych"
MODES = tuple(c.ident for c in variants.MODES)  # FLAT, GOURAUD, PHONG


def main():
    args = demo.parse_args(NAME, __doc__.split("\n\n")[0], resolution=(320, 320))
    scene = demo.new_scene()
    sphere = demo.uv_sphere(scene, "Sphere", segments=12, rings=6)
    demo.give_material(sphere, demo.material("Clay", (0.8, 0.3, 0.15)))
    demo.point_light(scene, "Key", (2.5, -3.0, 3.0), (1.0, 0.97, 0.92))
    demo.sun_light(scene, "Fill", (0.9, 0.0, -2.2), (0.15, 0.18, 0.25))
    demo.camera(scene, (0.0, -5.2, 1.2), (0.0, 0.0, 0.0), lens=60, resolution=args.resolution)
    demo.apply_study(scene, [sphere], ambient=(0.04, 0.02, 0.02),
                     specular=(0.6, 0.6, 0.6), exponent=40.0)
    checks, tiles = [], []
    n_triangles = demo.triangles([sphere])
    for mode in MODES:
        demo.set_study(scene, [sphere], mode=mode)
        out = os.path.join(args.out, mode.lower())
        result = demo.study_render(scene, out, mode.lower(), checks, warm=cost.WARM_RENDERS)
        rgb = demo.read_layers(result["render"])["Combined"][..., :3]
        tiles.append((rgb, demo.cost_lines(mode.title(), mode, result, rgb, n_triangles)))
    images = []
    demo.write_sheet(os.path.join(args.out, f"{NAME}.png"), [tiles],
                     title=f"{len(sphere.data.polygons)} faces ({n_triangles} triangles); "
                     "white Key light upper right, dim blue Fill sun upper left",
                     log=images)
    # The scene itself, to open in Blender (with the extension installed) and explore: switch
    # modes in the sidebar's Phong tab, move the light, Render Comparison.
    demo.set_study(scene, [sphere], mode="PHONG")
    blend = os.path.join(args.out, f"{NAME}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    print(f"wrote {blend}")
    return demo.write_record(args.out, NAME, images, checks)


if __name__ == "__main__":
    demo.run(main)
