"""Demo: local versus global illumination — the study's Phong render beside a path-traced
render of the same box (coloured walls), with both render times.

The lecture's model is local: each point sees the lights directly, nothing else, so the white
floor stays white and shadows do not exist (ambient k_a stands in for all indirect light). A
path tracer follows light as it bounces: the red and green walls bleed colour onto the floor
and the spheres, and the spheres cast shadows. That costs many samples per pixel; the study
needs one.

The study light uses attenuation 1/(0.01 + d²) and the path tracer's point light is given
the power that makes direct light on a diffuse surface agree (Cycles: L = ρ P / (4π² d²)), so
the difference left is what local illumination gives up.

    blender --background --python demo_scenes/local_global.py -- --out DIR [--resolution W H]
        [--samples N]
    blender-phong demo local_global -o DIR
"""

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as demo  # noqa: E402

from blender_phong import cost  # noqa: E402

NAME = "local_global"
LIGHT_INTENSITY = 6.0
#: The study's attenuation is 1/(k_c + k_l d + k_q d²) with k_c > 0 (finite at the light);
#: 0.01 differs from the path tracer's 1/d² by at most 1% (the ceiling, 1 m above the lamp).
K_C = 0.01
WALLS = {  # name: (corners, colour)
    "Floor": ([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], (0.75, 0.75, 0.75)),
    "Ceiling": ([(-2, -2, 4), (-2, 2, 4), (2, 2, 4), (2, -2, 4)], (0.75, 0.75, 0.75)),
    "Back": ([(-2, 2, 0), (2, 2, 0), (2, 2, 4), (-2, 2, 4)], (0.75, 0.75, 0.75)),
    "Left": ([(-2, -2, 0), (-2, 2, 0), (-2, 2, 4), (-2, -2, 4)], (0.7, 0.08, 0.06)),
    "Right": ([(2, -2, 0), (2, -2, 4), (2, 2, 4), (2, 2, 0)], (0.1, 0.55, 0.12)),
}


def path_trace(scene, path, samples):
    """Render ``scene`` with the path tracer (bounces, many samples, Blender's denoiser) to the
    EXR ``path``; returns the seconds the render took."""
    import bpy

    cy = scene.cycles
    cy.samples = samples
    cy.use_adaptive_sampling = False
    cy.use_denoising = True
    cy.max_bounces, cy.diffuse_bounces, cy.glossy_bounces = 8, 4, 4
    cy.filter_width = 1.5
    cy.use_light_tree = True
    scene.render.filepath = path
    t0 = time.perf_counter()
    with demo.quiet(os.path.join(os.path.dirname(path), "blender.log")):
        bpy.ops.render.render(write_still=True, scene=scene.name)
    return time.perf_counter() - t0


def main():
    extra = [(("--samples",), {"type": int, "default": 32, "metavar": "N",
                               "help": "path-tracing samples per pixel (default 32)"})]
    args = demo.parse_args(NAME, __doc__.split("\n\n")[0], resolution=(320, 320), extra=extra)
    if args.samples < 1:
        print(f"demo {NAME}: error: --samples: expected a whole number >= 1", file=sys.stderr)
        return demo.BAD_INPUT
    scene = demo.new_scene()
    objects = []
    for name, (corners, colour) in WALLS.items():
        ob = demo.mesh_object(scene, name, corners, [(0, 1, 2, 3)], smooth=False)
        objects.append(demo.give_material(ob, demo.material(name, colour)))
    for name, loc, radius, colour in (("Ball", (-0.7, 0.6, 0.8), 0.8, (0.8, 0.8, 0.8)),
                                      ("Small", (0.9, -0.4, 0.5), 0.5, (0.3, 0.4, 0.85))):
        ob = demo.uv_sphere(scene, name, 32, 16, radius=radius, location=loc)
        objects.append(demo.give_material(ob, demo.material(name, colour)))
    light = demo.point_light(scene, "Lamp", (0.0, -0.3, 3.0), (1.0, 0.95, 0.85),
                             intensity=LIGHT_INTENSITY, attenuation=(K_C, 0.0, 1.0))
    # the study's light falls off as 1/d² (k_q = 1), as Cycles' does: one power matches at
    # every distance
    light.data.energy = demo.addon("scene_import").physical_energy("POINT", LIGHT_INTENSITY)
    light.data.shadow_soft_size = 0.05
    demo.camera(scene, (0.02, -7.4, 2.0), (0.0, 0.0, 1.95), lens=38, resolution=args.resolution)
    demo.apply_study(scene, objects, mode="PHONG", ambient=(0.02, 0.02, 0.02),
                     specular=(0.25, 0.25, 0.25), exponent=40.0)
    checks = []
    out_local = os.path.join(args.out, "local")
    local = demo.study_render(scene, out_local, "local (study, Phong)", checks,
                              warm=cost.WARM_RENDERS)
    local_seconds = cost.median_seconds(local["warm_seconds"])
    local_rgb = demo.read_layers(local["render"])["Combined"][..., :3]

    # The same objects with their own (Principled) materials back, path traced.
    for level, text in demo.addon("study").restore_study(objects):
        if level != "INFO":
            print(f"{level.lower()}: {text}", file=sys.stderr)
    out_global = os.path.join(args.out, "global")
    os.makedirs(out_global, exist_ok=True)
    global_path = os.path.join(out_global, "render.exr")
    global_seconds = path_trace(scene, global_path, args.samples)
    global_rgb = demo.read_layers(global_path)["Combined"][..., :3]
    ratio = global_seconds / local_seconds
    print(f"times: local (study) {local_seconds:.2f} s (median of {cost.WARM_RENDERS} warm "
          f"renders), global (path traced, {args.samples} samples) {global_seconds:.2f} s (one "
          f"render): {ratio:.0f}× longer")
    tiles = [(local_rgb, ["local: Phong, 1 sample",
                          f"{local_seconds:.2f} s: median of {cost.WARM_RENDERS} warm renders"]),
             (global_rgb, [f"global: path traced, {args.samples} samples",
                           f"{global_seconds:.2f} s: one render ({ratio:.0f}×)"])]
    images = []
    demo.write_sheet(os.path.join(args.out, f"{NAME}.png"), [tiles],
                     title="Local illumination (the lecture's model) vs global", log=images)
    facts = {"local_seconds": local_seconds, "global_seconds": global_seconds,
             "samples": args.samples, "ratio": ratio}
    return demo.write_record(args.out, NAME, images, checks, facts=facts)


if __name__ == "__main__":
    demo.run(main)
