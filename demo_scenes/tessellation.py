"""Demo: the tessellation sweep — one sphere at six tessellation levels in each shading mode,
each tile labelled with its error against the exact sphere, its lighting evaluations (the
lecture's cost model) and its render time (median of 3 warm renders).

The ground truth is the analytic sphere (``blender_phong.rays.shade_sphere``, as the bench's):
each pixel's ray hits the sphere exactly and is lit with the exact normal, by the evaluator's
own formula (``blender_phong.lighting``). Errors are
measured where both the render and the sphere cover the pixel (RMSE and max over RGB); the
outline the inscribed mesh leaves uncovered is counted separately. At equal tessellation Phong
has the smallest error, flat the largest.

    blender --background --python demo_scenes/tessellation.py -- --out DIR [--resolution W H]
    blender-phong demo tessellation -o DIR
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as demo  # noqa: E402
import numpy as np  # noqa: E402

from blender_phong import cost, variants  # noqa: E402

NAME = "tessellation"
LEVELS = ((6, 3), (8, 4), (12, 6), (16, 8), (24, 12), (40, 20))  # (segments, rings)
MODES = tuple(c.ident for c in variants.MODES)  # FLAT, GOURAUD, PHONG
RADIUS = 1.0


def main():
    from blender_phong import rays
    from blender_phong.scene import Scene

    args = demo.parse_args(NAME, __doc__.split("\n\n")[0], resolution=(160, 160))
    scene = demo.new_scene()
    spheres = []
    for segments, rings in LEVELS:
        ob = demo.uv_sphere(scene, f"Sphere {segments}x{rings}", segments, rings, RADIUS)
        ob.rotation_euler = (0.0, 0.0, 0.11)  # meridians off the pixel grid
        spheres.append(demo.give_material(ob, demo.material(ob.name, (0.75, 0.35, 0.2))))
    demo.point_light(scene, "Key", (2.5, -3.0, 3.0), (1.0, 0.97, 0.92))
    demo.camera(scene, (0.05, -4.2, 0.6), (0.0, 0.0, 0.0), lens=60, resolution=args.resolution)
    demo.apply_study(scene, spheres, ambient=(0.03, 0.02, 0.02),
                     specular=(0.6, 0.6, 0.6), exponent=40.0)
    checks, rows, table, truth = [], [], [], None
    for mode in MODES:
        demo.set_study(scene, spheres, mode=mode)
        row = []
        for ob, (segments, rings) in zip(spheres, LEVELS):
            for other in spheres:
                other.hide_render = other is not ob
            out = os.path.join(args.out, f"{mode.lower()}_{segments}x{rings}")
            result = demo.study_render(scene, out, f"{mode.lower()} {segments}×{rings}", checks,
                                       warm=cost.WARM_RENDERS)
            if truth is None:
                exported = Scene.load(result["scene"])
                truth = rays.shade_sphere(exported.camera, exported.lights,
                                          exported.materials[0], np.zeros(3), RADIUS)
            rgb = demo.read_layers(result["render"])["Combined"][..., :3]
            both = demo.covered(rgb) & truth[1]
            diff = rgb[both] - truth[0][both]
            rmse, worst = float(np.sqrt(np.mean(diff ** 2))), float(np.abs(diff).max())
            triangles = 2 * segments * (rings - 1)
            evaluations = cost.lighting_evaluations(mode, triangles, cost.covered_pixels(rgb))
            warm = cost.median_seconds(result["warm_seconds"])
            table.append({"mode": mode.lower(), "triangles": triangles, "rmse": rmse,
                          "max_abs": worst, "render_seconds": warm,
                          "lighting_evaluations": evaluations,
                          "outline_pixels_missed": int((truth[1] & ~demo.covered(rgb)).sum())})
            print(f"{mode.lower():8s} {triangles:5d} triangles: RMSE {rmse:.4f}, max "
                  f"{worst:.3f}, {evaluations} lighting evaluations, render {warm * 1000:.0f} ms "
                  f"(median of {cost.WARM_RENDERS} warm)")
            row.append((rgb, [f"{mode.title()} {triangles} tris",
                              f"RMSE {rmse:.4f}",
                              f"{evaluations:,} evals, {warm * 1000:.0f} ms"]))
        rows.append(row)
    images = []
    demo.write_sheet(os.path.join(args.out, f"{NAME}.png"), rows,
                     title="Error against the exact sphere, lighting evaluations and warm "
                     "render time (median of 3)",
                     log=images)
    return demo.write_record(args.out, NAME, images, checks, facts={"table": table})


if __name__ == "__main__":
    demo.run(main)
