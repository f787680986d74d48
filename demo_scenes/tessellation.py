"""Demo: the tessellation sweep — one sphere at six tessellation levels in each shading mode,
each tile labelled with its error against the exact sphere and its render time.

The ground truth is the analytic sphere: each pixel's ray hits the sphere exactly and is lit
with the exact normal, by the evaluator's own formula (``blender_phong.lighting``). Errors are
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

NAME = "tessellation"
LEVELS = ((6, 3), (8, 4), (12, 6), (16, 8), (24, 12), (40, 20))  # (segments, rings)
MODES = ("FLAT", "GOURAUD", "PHONG")
RADIUS = 1.0


def analytic_sphere(exported, centre, radius):
    """The exact sphere shaded per pixel: (H, W, 3) linear RGB (top row first) and its
    coverage (H, W) bool, from the exported camera, lights and first material."""
    from blender_phong import lighting, transform

    camera = exported.camera
    w, h = transform.image_size(camera)
    x, y = np.meshgrid(np.arange(w) + 0.5, np.arange(h)[::-1] + 0.5)  # window coordinates
    ndc = np.stack([2 * x / w - 1, 2 * y / h - 1, -np.ones_like(x), np.ones_like(x)], axis=-1)
    cam_pts = ndc @ np.linalg.inv(transform.P_matrix(camera)).T
    cam_pts = cam_pts[..., :3] / cam_pts[..., 3:]
    C = np.linalg.inv(transform.camera_inverse(camera.matrix_world))
    origin = C[:3, 3]
    direction = cam_pts @ C[:3, :3].T
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    oc = origin - centre
    b = direction @ oc
    disc = b * b - (oc @ oc - radius * radius)
    hit = disc >= 0
    t = -b - np.sqrt(np.where(hit, disc, 0.0))
    points = origin + t[..., None] * direction
    normals = (points - centre) / radius
    eye = origin - points
    terms = lighting.shade_material(points[hit], normals[hit], eye[hit],
                                    exported.materials[0], exported.lights)
    image = np.zeros((h, w, 3))
    image[hit] = terms.total
    return image, hit


def main():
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
    materials = demo.apply_study(scene, spheres, ambient=(0.03, 0.02, 0.02),
                                 specular=(0.6, 0.6, 0.6), exponent=40.0)
    checks, rows, table, truth = [], [], [], None
    for mode in MODES:
        for mat in materials:
            demo.set_study(mat, mode=mode)
        row = []
        for ob, (segments, rings) in zip(spheres, LEVELS):
            for other in spheres:
                other.hide_render = other is not ob
            demo.rebuild(scene, [ob])
            out = os.path.join(args.out, f"{mode.lower()}_{segments}x{rings}")
            result = demo.study_render(scene, out)
            demo.verify(out, f"{mode.lower()} {segments}×{rings}", checks)
            if truth is None:
                truth = analytic_sphere(Scene.load(result["scene"]), np.zeros(3), RADIUS)
            rgb = demo.read_layers(result["render"])["Combined"][..., :3]
            both = demo.covered(rgb) & truth[1]
            diff = rgb[both] - truth[0][both]
            rmse, worst = float(np.sqrt(np.mean(diff ** 2))), float(np.abs(diff).max())
            triangles = 2 * segments * (rings - 1)
            table.append({"mode": mode.lower(), "triangles": triangles, "rmse": rmse,
                          "max_abs": worst, "render_seconds": result["render_seconds"],
                          "outline_pixels_missed": int((truth[1] & ~demo.covered(rgb)).sum())})
            print(f"{mode.lower():8s} {triangles:5d} triangles: RMSE {rmse:.4f}, max "
                  f"{worst:.3f}, render {result['render_seconds'] * 1000:.0f} ms")
            row.append((rgb, [f"{mode.title()} {triangles} tris",
                                        f"RMSE {rmse:.4f}",
                                        f"{result['render_seconds'] * 1000:.0f} ms"]))
        rows.append(row)
    images = []
    demo.write_sheet(os.path.join(args.out, f"{NAME}.png"), rows,
                     title="Error against the exact sphere, and render time, per tessellation",
                     log=images)
    return demo.write_record(args.out, NAME, images, checks, facts={"table": table})


if __name__ == "__main__":
    demo.run(main)
