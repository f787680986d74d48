"""``python -m phong_study.handout_child SCENE.blend OUT.json`` in Blender: open the .blend and
export its study scene; ``blender-phong handout SCENE.blend`` runs this, then hands the scene
out (docs/handout-format.md). Exit 0, or 2 with one line naming the problem.
"""

import os

from . import export


def main(argv=None):
    """Open ``argv[0]`` and export its study scene to ``argv[1]``."""
    import sys

    import bpy

    from . import headless

    argv = sys.argv[1:] if argv is None else argv
    try:
        if len(argv) != 2:
            raise ValueError("usage: python -m phong_study.handout_child SCENE.blend OUT.json")
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(argv[0]))
        headless._register()
        export.export_scene(bpy.context.scene, argv[1])  # what the render shows
        code = 0
    except (export.ExportError, RuntimeError, OSError, ValueError) as exc:
        print(f"blender-phong: error: {headless.bad_input_line(exc)}", file=sys.stderr)
        code = 2
    headless.finish(code)


if __name__ == "__main__":
    main()
