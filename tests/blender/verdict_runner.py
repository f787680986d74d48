"""Blender side of the verdict tests: render pure scene files as studies, many in one process.

Run in a bpy process (``phong_cli.blender_runner.run_script``)::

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

import bpy

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import phong_study  # noqa: E402
from phong_study import headless, render, scene_import  # noqa: E402
from render_jobs import run_job  # noqa: E402

from blender_phong.scene import Scene  # noqa: E402


def main(jobs_path):
    with open(jobs_path, encoding="utf-8") as f:
        jobs = json.load(f)
    phong_study.register()
    manifest = {"blender": bpy.app.version_string, "runs": []}
    for job in jobs:
        entry = dict(job)

        def work(job=job):
            scene_import.import_scene(Scene.load(job["scene"]), bpy.context.scene,
                                     job["backend"])
            return render.render_study(bpy.context.scene, job["dir"], job["engine"],
                                       int(job.get("aa_samples", 1)))

        run_job(entry, work, f"verdict job {os.path.basename(job['dir'])}")
        manifest["runs"].append(entry)
    with open(os.path.join(os.path.dirname(jobs_path), "manifest.json"), "w",
              encoding="utf-8") as f:
        json.dump(manifest, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[-1])
    headless.finish(0)
