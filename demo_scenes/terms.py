"""Demo: the three terms of the Phong model as separate images — ambient Σ c_l k_a, diffuse
Σ c_l k_d max(n·L, 0), specular Σ c_l k_s max(R·e, 0)^p — and their sum, all from the AOVs of
one render. Two lights: a white Key point light (front right: the round highlight) and a warm
Rim sun from behind (the crescent on the right edge); the ambient term is one light's c_l k_a
plus the other's, so it is uniform.

The node backend writes each term to its own AOV beside the emission, so one render gives all
four images; the demo checks that ambient + diffuse + specular equals the combined image and
verifies every pass against the evaluator.

    blender --background --python demo_scenes/terms.py -- --out DIR [--resolution W H]
    blender-phong demo terms -o DIR
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as demo  # noqa: E402
import numpy as np  # noqa: E402

NAME = "terms"


def main():
    args = demo.parse_args(NAME, __doc__.split("\n\n")[0], resolution=(240, 240))
    scene = demo.new_scene()
    sphere = demo.uv_sphere(scene, "Sphere", segments=32, rings=16)
    sphere.rotation_euler = (0.0, 0.0, 0.13)  # keep meridians off the pixel-centre grid
    demo.give_material(sphere, demo.material("Blue", (0.15, 0.3, 0.75)))
    demo.point_light(scene, "Key", (2.5, -3.0, 3.0), (1.0, 0.95, 0.9))
    demo.sun_light(scene, "Rim", (1.2, 0.0, 2.6), (0.35, 0.3, 0.2))
    demo.camera(scene, (0.1, -4.4, 0.9), (0.0, 0.0, 0.0), lens=60, resolution=args.resolution)
    demo.apply_study(scene, [sphere], mode="PHONG", backend="NODES",
                     ambient=(0.08, 0.08, 0.1), specular=(0.7, 0.7, 0.7), exponent=24.0)
    out = os.path.join(args.out, "render")
    checks = []
    result = demo.study_render(scene, out, "phong, combined and the three AOVs", checks)
    layers = demo.read_layers(result["render"])
    combined = layers["Combined"][..., :3]
    missing = [t for t in ("ambient", "diffuse", "specular") if t not in layers]
    if missing:
        raise OSError(f"{result['render']}: no AOV pass {', '.join(missing)} (the node backend "
                      "writes them; the OSL backend cannot)")
    total = layers["ambient"] + layers["diffuse"] + layers["specular"]
    gap = float(np.max(np.abs(total - combined)))
    demo.check("ambient + diffuse + specular = combined", gap <= 1e-5, checks,
               max_abs_difference=gap)
    tiles = [(layers["ambient"], ["ambient  Σ c_l k_a", "(Key + Rim: uniform)"]),
             (layers["diffuse"], ["diffuse  Σ c_l k_d max(n·L,0)", "(mostly the Key)"]),
             (layers["specular"], ["specular  Σ c_l k_s max(R·e,0)^p",
                                   "Key: highlight, Rim: crescent"]),
             (combined, ["sum = the render", "(combined pass)"])]
    images = []
    demo.write_sheet(os.path.join(args.out, f"{NAME}.png"), [tiles],
                     title="One render, four passes; lights: white Key point (front right), "
                     "warm Rim sun (behind)", log=images)
    return demo.write_record(args.out, NAME, images, checks)


if __name__ == "__main__":
    demo.run(main)
