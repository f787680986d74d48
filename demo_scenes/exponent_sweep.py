"""Demo: the specular exponent p from 1 to 1000 — the larger p, the smaller and sharper the
highlight (max(R·e, 0)^p falls off faster away from the mirror direction).

    blender --background --python demo_scenes/exponent_sweep.py -- --out DIR [--resolution W H]
    blender-phong demo exponent_sweep -o DIR
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as demo  # noqa: E402

NAME = "exponent_sweep"
EXPONENTS = (1.0, 4.0, 16.0, 64.0, 256.0, 1000.0)
K_S = 0.45  # float32 pow at p = 1000 errs by ~p·k_s·1e-7: keep it well inside 1e-4
DIFFUSE = (0.1, 0.45, 0.2)
AMBIENT = (0.02, 0.03, 0.02)


def icosphere(scene, name, subdivisions):
    import bmesh
    import bpy

    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    # Ico spheres have evenly sized triangles: no pole where edges crowd the pixels.
    bmesh.ops.create_icosphere(bm, subdivisions=subdivisions, radius=1.0)
    bm.to_mesh(mesh)
    bm.free()
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    mesh.update()
    return demo.link(scene, bpy.data.objects.new(name, mesh))


def main():
    args = demo.parse_args(NAME, __doc__.split("\n\n")[0], resolution=(200, 200))
    scene = demo.new_scene()
    sphere = icosphere(scene, "Sphere", 4)
    demo.give_material(sphere, demo.material("Green", DIFFUSE))
    demo.point_light(scene, "Key", (2.0, -3.5, 2.5), (1.0, 1.0, 1.0))
    demo.camera(scene, (0.05, -4.0, 0.3), (0.0, 0.0, 0.0), lens=60, resolution=args.resolution)
    demo.apply_study(scene, [sphere], mode="PHONG", ambient=AMBIENT, diffuse=DIFFUSE,
                     specular=(K_S, K_S, K_S), exponent=EXPONENTS[0])
    checks, tiles, areas = [], [], []
    for p in EXPONENTS:
        demo.set_study(scene, [sphere], exponent=p)
        out = os.path.join(args.out, f"p{int(p)}")
        result = demo.study_render(scene, out, f"p = {p:g}", checks)
        layers = demo.read_layers(result["render"])
        # Highlight area: pixels brighter (green) than diffuse + ambient can make them by more
        # than half of k_s (read from the combined image: not every Blender writes the AOVs).
        floor = DIFFUSE[1] + AMBIENT[1]
        areas.append(int((layers["Combined"][..., 1] > floor + 0.5 * K_S).sum()))
        tiles.append((layers["Combined"][..., :3],
                      [f"p = {p:g}", f"{areas[-1]} px above k_s/2"]))
    shrinking = all(a >= b for a, b in zip(areas, areas[1:])) and areas[0] > areas[-1]
    demo.check("the highlight shrinks as p grows", shrinking, checks,
               pixels_above_half_k_s=areas)
    images = []
    demo.write_sheet(os.path.join(args.out, f"{NAME}.png"), [tiles],
                     title="k_s max(R·e, 0)^p for p = 1 … 1000", log=images)
    return demo.write_record(args.out, NAME, images, checks,
                             facts={"exponents": list(EXPONENTS), "highlight_pixels": areas})


if __name__ == "__main__":
    demo.run(main)
