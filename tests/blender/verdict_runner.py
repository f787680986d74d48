"""Blender side of the verdict tests: render pure scene files as studies, many in one process.

Run in a bpy process (``blender_phong.blender_runner.run_script``)::

    verdict_runner.py JOBS.json

JOBS.json is a list of {"scene": path of a scene.json, "dir": output folder, "engine": CYCLES |
EEVEE, "backend": NODES | OSL, "aa_samples": N (optional, default 1)}. The scene file's
materials already carry the mode. Each job is built in a cleared file by
``phong_study.scene_import`` and rendered with ``phong_study.render.render_study`` into its
folder (render.exr + the scene.json/.npz the add-on exports from the evaluated depsgraph +
render.json). Writes JOBS.json's folder/manifest.json: the jobs with "seconds" and, where one
failed, "error".

Imports only pure blender_phong modules (never imageio/compare: PyPI OpenImageIO must not load
next to bpy).
"""

import json
import os
import sys
import time
import traceback

import bpy
import phong_study
from phong_study import render, scene_import

from blender_phong.scene import Scene


def _clear():
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.lights,
                       bpy.data.cameras, bpy.data.node_groups, bpy.data.texts):
        for block in list(collection):
            collection.remove(block)


def main(jobs_path):
    with open(jobs_path, encoding="utf-8") as f:
        jobs = json.load(f)
    phong_study.register()
    manifest = {"blender": bpy.app.version_string, "runs": []}
    for job in jobs:
        entry = dict(job)
        t0 = time.perf_counter()
        try:
            _clear()
            scene_import.import_scene(Scene.load(job["scene"]), bpy.context.scene,
                                     job["backend"])
            res = render.render_study(bpy.context.scene, job["dir"], job["engine"],
                                      int(job.get("aa_samples", 1)))
            entry["render_seconds"] = res["render_seconds"]
        except Exception as exc:       # one broken job must not hide the others
            entry["error"] = f"{type(exc).__name__}: {exc}"
            entry["traceback"] = traceback.format_exc()
        entry["seconds"] = time.perf_counter() - t0
        manifest["runs"].append(entry)
        print(f"verdict job {os.path.basename(job['dir'])}: {entry.get('error', 'rendered')} "
              f"({entry['seconds']:.1f} s)", flush=True)
    with open(os.path.join(os.path.dirname(jobs_path), "manifest.json"), "w",
              encoding="utf-8") as f:
        json.dump(manifest, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[-1])
    sys.stdout.flush()
    # bpy's atexit handlers can take seconds (and crash on some builds); the work is written
    os._exit(0)
