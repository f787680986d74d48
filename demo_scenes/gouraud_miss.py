"""Demo: the highlight Gouraud misses in the middle of a large triangle.

One big triangle, lit so that the mirror direction of the light meets the eye near its centre.
Gouraud evaluates the formula only at the three vertices, where R·e is far from 1, and
interpolates those colours: the highlight is gone. Phong evaluates it at every pixel and finds
it. The third tile is their difference: exactly the missed highlight.

    blender --background --python demo_scenes/gouraud_miss.py -- --out DIR [--resolution W H]
    blender-phong demo gouraud_miss -o DIR
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as demo  # noqa: E402
import bpy  # noqa: E402
import numpy as np  # noqa: E402

NAME = "gouraud_miss"
K_S = 0.8
DIFFUSE = (0.25, 0.35, 0.55)
AMBIENT = (0.03, 0.03, 0.04)


def main():
    args = demo.parse_args(NAME, __doc__.split("\n\n")[0], resolution=(360, 300))
    scene = demo.new_scene()
    # A triangle in the z = 0 plane; its normal is +Z at every corner.
    corners = np.array([(-2.2, -1.6, 0.0), (2.2, -1.6, 0.0), (0.1, 2.0, 0.0)])
    tri = demo.mesh_object(scene, "Triangle", corners, [(0, 1, 2)], smooth=True)
    demo.give_material(tri, demo.material("Slate", DIFFUSE))
    centre = corners.mean(axis=0)
    eye = centre + np.array([0.0, -2.6, 4.6])
    # The light mirrors the eye about the normal at the centre: R·e = 1 there.
    light = centre + np.array([0.0, 2.6, 4.6])
    demo.point_light(scene, "Key", tuple(light), (1.0, 1.0, 1.0))
    demo.camera(scene, tuple(eye), tuple(centre), lens=35, resolution=args.resolution)
    demo.apply_study(scene, [tri], ambient=AMBIENT, diffuse=DIFFUSE,
                     specular=(K_S, K_S, K_S), exponent=150.0)
    checks, renders = [], {}
    for mode in ("GOURAUD", "PHONG"):
        demo.set_study(scene, [tri], mode=mode)
        out = os.path.join(args.out, mode.lower())
        result = demo.study_render(scene, out, mode.lower(), checks)
        renders[mode] = (demo.read_layers(result["render"]), result["render_seconds"])
    g, p = renders["GOURAUD"][0], renders["PHONG"][0]
    # Read from the combined image (the AOVs are not in every Blender's EXR): the brightest
    # pixel minus the brightest the diffuse and ambient terms alone can give (k_d + k_a, the
    # light is white with intensity 1) is the specular peak, or less.
    inside = demo.covered(g["Combined"])
    floor = max(DIFFUSE) + max(AMBIENT)
    g_peak = max(0.0, float(g["Combined"][..., :3][inside].max()) - floor)
    p_peak = max(0.0, float(p["Combined"][..., :3][inside].max()) - floor)
    demo.check("Phong finds the highlight Gouraud misses", p_peak > 0.5 * K_S and g_peak < 0.05,
               checks, phong_peak_above_diffuse=p_peak, gouraud_peak_above_diffuse=g_peak,
               k_s=K_S)
    missed = np.clip(p["Combined"][..., :3] - g["Combined"][..., :3], 0.0, None)
    tiles = [(g["Combined"][..., :3], ["Gouraud (per vertex)",
                                       f"highlight {g_peak:.3f}"]),
             (p["Combined"][..., :3], ["Phong (per pixel)", f"highlight {p_peak:.3f}"]),
             (missed, ["Phong − Gouraud", "the missed highlight"])]
    images = []
    demo.write_sheet(os.path.join(args.out, f"{NAME}.png"), [tiles],
                     title="One triangle, highlight in its middle (p = 150)", log=images)
    # The scene itself, to open in Blender and probe: point at the middle of the triangle.
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(args.out, f"{NAME}.blend"), copy=True)
    return demo.write_record(args.out, NAME, images, checks,
                             facts={"phong_highlight": p_peak, "gouraud_highlight": g_peak})


if __name__ == "__main__":
    demo.run(main)
