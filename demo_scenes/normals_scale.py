"""Demo: normals under non-uniform scale — transformed with M (wrong) beside (M⁻¹)ᵀ (right).

A sphere squashed by M = scale (0.5, 1, 1.4) and turned becomes an ellipsoid. Its normals
must be transformed with the normal matrix (M⁻¹)ᵀ; transforming them like points, with M,
tilts them towards the long axis and the shading slides across the surface. The "wrong" tile
is a real Blender render too: its mesh carries custom normals chosen so that Blender's correct
transform yields M n. The demo measures both against the ellipsoid's exact normals.

    blender --background --python demo_scenes/normals_scale.py -- --out DIR [--resolution W H]
    blender-phong demo normals_scale -o DIR
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as demo  # noqa: E402
import numpy as np  # noqa: E402

NAME = "normals_scale"
SCALE = (0.5, 1.0, 1.4)
ROTATION = (0.0, 0.5, 0.35)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _wrong_normals(ob):
    """Give ``ob`` custom corner normals n_o' ∝ Mᵀ M n, so Blender's (M⁻¹)ᵀ n_o' ∝ M n."""
    mesh = ob.data
    M3 = np.array(ob.matrix_world.to_3x3())
    n = np.empty(len(mesh.loops) * 3)
    mesh.corner_normals.foreach_get("vector", n)
    n = n.reshape(-1, 3)
    wrong = _unit(n @ (M3.T @ M3).T)
    mesh.normals_split_custom_set([tuple(v) for v in wrong])
    mesh.update()


def _angles_to_truth(exported, name, M_inv_T_is_truth=True):
    """Max and mean angle (degrees) between the world corner normals the evaluator uses and the
    ellipsoid's exact normal (M⁻¹)ᵀ p at each corner (p on the unit sphere)."""
    from blender_phong import transform

    obj = next(o for o in exported.objects if o.name == name)
    M = obj.matrix_world
    used = _unit(transform.transform_normals(M, obj.corner_normals.reshape(-1, 3)))
    p = obj.positions[obj.triangles.reshape(-1)]
    truth = _unit(p @ np.linalg.inv(M[:3, :3]))  # (M⁻¹)ᵀ p, row vectors
    angle = np.degrees(np.arccos(np.clip(np.sum(used * truth, axis=1), -1.0, 1.0)))
    return float(angle.max()), float(angle.mean())


def main():
    from blender_phong.scene import Scene

    args = demo.parse_args(NAME, __doc__.split("\n\n")[0], resolution=(280, 320))
    scene = demo.new_scene()
    right = demo.uv_sphere(scene, "Right", segments=24, rings=12)
    wrong = demo.uv_sphere(scene, "Wrong", segments=24, rings=12)
    for ob in (right, wrong):
        ob.scale, ob.rotation_euler = SCALE, ROTATION
        demo.give_material(ob, demo.material(f"{ob.name} Clay", (0.7, 0.45, 0.25)))
    scene.view_layers[0].update()
    _wrong_normals(wrong)
    demo.point_light(scene, "Key", (3.0, -3.5, 2.0), (1.0, 0.97, 0.92))
    demo.camera(scene, (0.05, -5.5, 0.3), (0.0, 0.0, 0.0), lens=72, resolution=args.resolution)
    demo.apply_study(scene, [right, wrong], mode="PHONG", ambient=(0.03, 0.03, 0.03),
                     specular=(0.6, 0.6, 0.6), exponent=30.0)
    checks, tiles, angles = [], [], {}
    for shown, hidden, text in ((wrong, right, "wrong: n' = M n"),
                                (right, wrong, "right: n' = (M⁻¹)ᵀ n")):
        shown.hide_render, hidden.hide_render = False, True
        out = os.path.join(args.out, shown.name.lower())
        result = demo.study_render(scene, out, text, checks)
        angles[shown.name] = _angles_to_truth(Scene.load(result["scene"]), shown.name)
        rgb = demo.read_layers(result["render"])["Combined"][..., :3]
        tiles.append((rgb, [text, f"normal error max {angles[shown.name][0]:.1f}°, "
                                  f"mean {angles[shown.name][1]:.1f}°"]))
    # The right normals are off only by the tessellation (vertex normals of a 24×12 sphere);
    # the wrong ones by the squash itself.
    demo.check("(M⁻¹)ᵀ keeps normals perpendicular to the surface, M does not",
               angles["Right"][0] < 3.0 and angles["Wrong"][0] > 10.0, checks,
               right_max_deg=angles["Right"][0], wrong_max_deg=angles["Wrong"][0])
    images = []
    demo.write_sheet(os.path.join(args.out, f"{NAME}.png"), [tiles],
                     title=f"Sphere scaled by {SCALE}", log=images)
    return demo.write_record(args.out, NAME, images, checks,
                             facts={"angles_deg": {k: {"max": v[0], "mean": v[1]}
                                                   for k, v in angles.items()}})


if __name__ == "__main__":
    demo.run(main)
