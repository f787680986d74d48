"""Blender side, shared by the test runners that render many pure scenes in one bpy process
(``tests/hard_cases/render_cases.py``, ``tests/blender/verdict_runner.py``).

Imports only bpy and the standard library: PyPI OpenImageIO must not load next to bpy.
"""

import time
import traceback

import bpy


def clear_file():
    """Remove every data-block a job creates, so each job starts from the same file."""
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.lights,
                       bpy.data.cameras, bpy.data.node_groups, bpy.data.texts):
        for block in list(collection):
            collection.remove(block)


def run_job(entry, work, label):
    """Clear the file and run ``work()`` (build and render one job; returns
    ``phong_study.render.render_study``'s result) for the manifest ``entry``, which gains
    "render_seconds" and "seconds", or "error" and "traceback" when the job failed: one broken
    job must not hide the others. Prints one line; returns work()'s result or None."""
    t0 = time.perf_counter()
    result = None
    try:
        clear_file()
        result = work()
        entry["render_seconds"] = result["render_seconds"]
    except Exception as exc:
        entry["error"] = f"{type(exc).__name__}: {exc}"
        entry["traceback"] = traceback.format_exc()
    entry["seconds"] = time.perf_counter() - t0
    print(f"{label}: {entry.get('error', 'rendered')} ({entry['seconds']:.1f} s)", flush=True)
    return result
