"""Make the README's comparison image with the add-on's own Render Comparison operator.

    python tools/comparison_image.py docs/img/comparison.png

Runs in a bpy child process (blender_phong.blender_runner): builds the headless demo scene,
selects its meshes, Apply Study, then ``bpy.ops.phong.render_comparison``, and copies the
labelled three-mode image it writes to the given path.
"""

import os
import shutil
import sys
import tempfile


def child(dest):
    import bpy
    import phong_study
    from phong_study import headless

    scene = headless.build_demo_sphere()
    phong_study.register()
    try:
        for ob in scene.objects:
            ob.select_set(ob.type == "MESH")
        bpy.context.view_layer.objects.active = bpy.data.objects["Sphere"]
        assert bpy.ops.phong.apply_study() == {"FINISHED"}
        scene.phong_study.output_dir = tempfile.mkdtemp(prefix="phong-comparison-")
        assert bpy.ops.phong.render_comparison() == {"FINISHED"}
        shutil.copy(bpy.path.abspath(scene.phong_study.comparison_path), dest)
        print(f"wrote {dest}")
    finally:
        phong_study.unregister()


def main(argv):
    if len(argv) != 1:
        print("usage: python tools/comparison_image.py OUT.png", file=sys.stderr)
        return 2
    from blender_phong import blender_runner

    dest = os.path.abspath(argv[0])
    proc = blender_runner.run_script(__file__, ["--child", dest], capture=True, timeout=600)
    sys.stdout.write(proc.stdout.splitlines()[-1] + "\n" if proc.stdout else "")
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr[-3000:])
    return proc.returncode


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        status = 0
        try:
            child(sys.argv[2])
        except Exception as exc:  # report it in one line; the parent shows stderr
            print(f"comparison image: {type(exc).__name__}: {exc}", file=sys.stderr)
            status = 1
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)   # a bpy 4.5 process can hang at exit after a render
    sys.exit(main(sys.argv[1:]))
