"""Blender side of the hard cases: build each case in bpy and render every variant.

Run in a bpy process (``phong_cli.blender_runner.run_script``)::

    render_cases.py OUT_DIR ENGINE VARIANTS CASE [CASE ...]

ENGINE: CYCLES or EEVEE; VARIANTS: comma-separated BACKEND:MODE (e.g. NODES:PHONG,OSL:FLAT).
For every case and variant it builds the case's pure scene (``catalogue``) in a cleared file —
meshes with the scene's corner normals as custom normals (or, for objects the case describes in
``HardCase.blender``, from polygons with Blender's own normals, sharp edges and modifiers), the
camera, the lights (colour; Power or Strength, ``livelinks.set_study_intensity``), one study
material per scene material built by ``phong_study.builders.build_study`` — and renders it with
``phong_study.render.render_study`` into OUT_DIR/CASE/ENGINE-BACKEND-MODE/ (render.exr +
scene.json/.npz exported from the evaluated depsgraph + render.json). With ``--repeat`` as the
first case name, the first variant of the first case is rendered a second time into ``repeat/``
for the bitwise-determinism test. Writes OUT_DIR/manifest-ENGINE.json.

Imports only pure blender_phong modules (never imageio/compare: PyPI OpenImageIO must not load
next to bpy).
"""

import json
import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import phong_study  # noqa: E402
from phong_study import headless, render, scene_import  # noqa: E402
from render_jobs import run_job  # noqa: E402

from hard_cases import catalogue  # noqa: E402


def build_case(case, mode, backend):
    """Build ``case`` for variant (backend, mode) in the current (cleared) file."""
    scene_import.import_scene(case.scene(mode.lower()), bpy.context.scene, backend,
                             blender_specs=case.blender)


def main(argv):
    out_dir, engine, variants = argv[0], argv[1].upper(), argv[2].split(",")
    names = argv[3:]
    repeat = bool(names) and names[0] == "--repeat"
    if repeat:
        names = names[1:]
    phong_study.register()
    manifest = {"blender": bpy.app.version_string, "engine": engine, "runs": []}
    for name in names:
        case = catalogue.BY_NAME[name]
        for variant in variants:
            backend, mode = variant.split(":")
            folder = os.path.join(out_dir, name, f"{engine.lower()}-{backend.lower()}-"
                                  f"{mode.lower()}")
            entry = {"case": name, "engine": engine.lower(), "backend": backend,
                     "mode": mode, "dir": folder}

            def work(case=case, mode=mode, backend=backend, folder=folder, again=repeat):
                build_case(case, mode, backend)
                res = render.render_study(bpy.context.scene, folder, engine)
                if again:
                    second = render.render_study(bpy.context.scene,
                                                 os.path.join(out_dir, "repeat"), engine)
                    manifest["repeat"] = {"first": res["render"], "second": second["render"]}
                return res

            run_job(entry, work, f"hard case {name} {engine} {variant}")
            repeat = False
            manifest["runs"].append(entry)
    with open(os.path.join(out_dir, f"manifest-{engine.lower()}.json"), "w",
              encoding="utf-8") as f:
        json.dump(manifest, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
    headless.finish(0)
