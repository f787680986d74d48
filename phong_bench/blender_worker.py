"""Blender side of ``blender-phong bench``: render many cells in one warm Blender process.

Run in a bpy interpreter by ``phong_cli.blender_runner.run_module`` (the one module of the
bench that imports bpy; it uses the add-on, which never uses it)::

    python -m phong_bench.blender_worker JOB.json

JOB.json (written by ``phong_bench.runner``)::

    {"engine": "CYCLES" | "EEVEE", "backend": "NODES" | "OSL", "repeats": 3,
     "progress": "/abs/progress.jsonl", "results": "/abs/results.json",
     "cells": [{"id": "...", "kind": "study" | "default" | "pathtraced",
                "scene": "/abs/scene.json", "mode": "FLAT" | "GOURAUD" | "PHONG",
                "exponent": 8.0, "samples": null, "out": "/abs/render.exr"}, ...]}

Every cell builds its scene from a ``blender_phong`` scene file (camera, lights, meshes with
their corner normals as custom normals, so Blender and the evaluator shade the same surface),
then:

- ``study``: built by the add-on's importer (``scene_import.import_scene``: study materials,
  ``build_study``) and rendered with its study settings (``configure_study_render``);
- ``default``: what a user gets without the add-on: a Principled BSDF approximating the material,
  lights in watts, and Blender's default Cycles settings (samples, adaptive sampling, bounces,
  denoiser) untouched;
- ``pathtraced``: the same default path tracer, as the global-illumination reference.

Timings per cell, in seconds of wall-clock time (``time.perf_counter``):
``build_s`` (creating objects and materials through the Python API, ``build_study`` included;
for study cells also the depsgraph updates the importer runs, which evaluate the geometry-nodes
lighting of flat and Gouraud), ``sync_s`` (one more depsgraph update after the render settings
are applied: what is left to evaluate before a render), ``first_render_s`` (the warm-up
render: shader compilation and kernel loading land here), ``render_s`` (each timed render
after the warm-up; a render re-evaluates the render depsgraph and re-syncs the engine, as F12
does).
Beside each study render, ``<render>.corner_normals.npz`` holds the corner normals Blender
decoded from the custom normals (they are stored compressed: up to 4e-4 rad off on a dense
sphere, measured), so the evaluator can be checked on exactly Blender's surface.
After each cell one JSON line goes to the progress file; results.json is rewritten with all
cells so far. A cell that fails records its error and the worker goes on with the next one.
"""

import json
import math
import os
import statistics
import sys
import time
import traceback
from dataclasses import replace

import bpy
import numpy as np
from mathutils import Matrix
from phong_study import headless, properties, scene_import
from phong_study.render_settings import configure_study_render, eevee_engine_id

from blender_phong.scene import Scene


def _fresh_file():
    """Blender's factory-empty file, so every cell starts from Blender's defaults: a study
    cell's settings must not leak into the next default-settings cell. The add-on's property
    groups are registered on the types, not in the file, so they stay."""
    bpy.ops.wm.read_factory_settings(use_empty=True)


def _link(ob):
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _principled_material(spec, cell):
    """A Principled BSDF standing in for the Phong material: base colour k_d, specular tint from
    k_s, roughness from p by the usual Phong ↔ Beckmann match α = √(2 / (p + 2))."""
    mat = bpy.data.materials.new(spec.name + " (Principled)")
    if mat.node_tree is None:
        mat.use_nodes = True
    bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (*map(float, spec.diffuse), 1.0)
    p = float(cell.get("exponent", spec.exponent))
    alpha = math.sqrt(2.0 / (p + 2.0))
    bsdf.inputs["Roughness"].default_value = math.sqrt(alpha)  # Blender squares roughness
    ks = float(max(spec.specular))
    if "Specular IOR Level" in bsdf.inputs:
        bsdf.inputs["Specular IOR Level"].default_value = min(1.0, ks)
    return mat


def _physical_light(spec, distance):
    """A light in watts, chosen so a white diffuse surface ``distance`` away sees about the
    formula's c_l · k_d · n·L (``scene_import.physical_energy``: the study's own Power-to-c_l
    mapping, scaled by distance²). Only an approximation: Cycles' light falls off with distance,
    the study's unattenuated light does not."""
    data = bpy.data.lights.new(spec.name, spec.type)
    data.color = tuple(map(float, spec.color))
    data.energy = scene_import.physical_energy(spec.type, spec.intensity, distance)
    if spec.type != "SUN":
        data.shadow_soft_size = 0.0
    ob = _link(bpy.data.objects.new(spec.name, data))
    ob.matrix_world = Matrix(spec.matrix_world.tolist())
    return ob


def build_cell(scene_spec, cell, backend):
    """Build the cell's scene in the (fresh) current file. Returns the mesh objects.

    Study cells are built by the add-on's own importer (``scene_import.import_scene``: camera,
    lights, study materials, meshes with their corner normals as custom normals, then
    ``build_study``), the way hard cases and demos build theirs. The other cells reuse its
    camera and mesh builders but light the scene physically and shade it with Principled."""
    scene = bpy.context.scene
    if cell["kind"] == "study":
        mats = [replace(m, shading=(cell.get("mode") or m.shading).lower(),
                        exponent=float(cell.get("exponent", m.exponent)))
                for m in scene_spec.materials]
        spec = Scene(camera=scene_spec.camera, lights=scene_spec.lights, materials=mats,
                     objects=scene_spec.objects, render=scene_spec.render)
        return scene_import.import_scene(spec, scene, backend=backend)
    scene_import.build_camera(scene, scene_spec.camera)
    centre = np.mean([o.matrix_world[:3, 3] for o in scene_spec.objects], axis=0)
    for light in scene_spec.lights:
        _physical_light(light, float(np.linalg.norm(light.position - centre)))
    materials = [_principled_material(m, cell) for m in scene_spec.materials]
    objects = []
    for ob_spec in scene_spec.objects:
        ob = scene_import.build_mesh_object(scene, ob_spec)
        for index in ob_spec.materials:
            ob.data.materials.append(materials[index])
        objects.append(ob)
    return objects


def _default_render_settings(scene, out):
    """Blender's defaults for everything that changes the picture; only the engine (Cycles),
    the device (CPU: the only one here) and the output file format are set."""
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    _exr_output(scene, out)


def _exr_output(scene, out):
    im = scene.render.image_settings
    if hasattr(im, "media_type"):
        im.media_type = "MULTI_LAYER_IMAGE"
    im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    scene.render.filepath = out


def _save_corner_normals(objects, out):
    """The corner normals Blender shades with, as it decoded them from the custom normals
    (object space, one per loop = triangle corner), so the evaluator can check the render
    against the formula on exactly Blender's normals. Written beside the render."""
    arrays = {}
    for i, ob in enumerate(objects):
        cn = np.zeros(len(ob.data.loops) * 3, dtype=np.float32)
        ob.data.corner_normals.foreach_get("vector", cn)
        arrays[f"objects.{i}"] = cn.reshape(-1, 3, 3).astype(np.float64)
    path = os.path.splitext(out)[0] + ".corner_normals.npz"
    np.savez(path, **arrays)
    return path


_CPU = []  # process CPU seconds (all threads) of each _render() call, in call order


def _render():
    """One render; returns its wall-clock seconds and appends its CPU seconds to _CPU (CPU time
    is what the render itself used, less disturbed than wall time when others load the
    machine)."""
    c0, t0 = time.process_time(), time.perf_counter()
    bpy.ops.render.render(write_still=False)
    _CPU.append(time.process_time() - c0)
    return time.perf_counter() - t0


def _save(out):
    os.makedirs(os.path.dirname(out), exist_ok=True)
    bpy.data.images["Render Result"].save_render(out, scene=bpy.context.scene)


def run_cell(job, cell):
    """Build, warm up, time and save one cell. Returns its result dict."""
    engine, backend, repeats = job["engine"], job["backend"], int(job["repeats"])
    spec = Scene.load(cell["scene"])
    _fresh_file()
    scene = bpy.context.scene
    t0 = time.perf_counter()
    objects = build_cell(spec, cell, backend)
    build_s = time.perf_counter() - t0
    if cell["kind"] == "study":
        configure_study_render(scene, engine, 1)
        scene.render.filepath = cell["out"]
    else:
        _default_render_settings(scene, cell["out"])
        if cell.get("samples"):
            scene.cycles.samples = int(cell["samples"])
    t0 = time.perf_counter()
    bpy.context.view_layer.update()
    sync_s = time.perf_counter() - t0
    _CPU.clear()
    if cell["kind"] == "study":
        first_render_s = _render()
        times = [_render() for _ in range(repeats)]
    else:
        # The warm-up at one sample loads the kernels and compiles the shaders; the timed render
        # is the real one, once (at default samples it takes seconds to minutes).
        samples = scene.cycles.samples
        scene.cycles.samples = 1
        first_render_s = _render()
        scene.cycles.samples = samples
        times = [_render()]
    _save(cell["out"])
    normals = _save_corner_normals(objects, cell["out"]) if cell["kind"] == "study" else None
    return {
        "id": cell["id"], "kind": cell["kind"], "engine": engine if cell["kind"] == "study"
        else "CYCLES", "backend": backend if cell["kind"] == "study" else "PRINCIPLED",
        "engine_id": scene.render.engine, "blender": bpy.app.version_string,
        "triangles": int(sum(len(o.data.polygons) for o in objects)),
        "build_s": build_s, "sync_s": sync_s, "first_render_s": first_render_s,
        "render_s": times, "render_median_s": statistics.median(times),
        "render_cpu_s": _CPU[1:], "render_cpu_median_s": statistics.median(_CPU[1:]),
        "loadavg": list(os.getloadavg()),
        "samples": (scene.cycles.samples if scene.render.engine == "CYCLES"
                    else scene.eevee.taa_render_samples),
        "denoise": bool(scene.cycles.use_denoising) if scene.render.engine == "CYCLES"
        else False,
        "max_bounces": int(scene.cycles.max_bounces), "out": cell["out"],
        "corner_normals": normals,
    }


def main(argv):
    if len(argv) != 1:
        print("usage: python -m phong_bench.blender_worker JOB.json", file=sys.stderr)
        return 2
    with open(argv[0], encoding="utf-8") as f:
        job = json.load(f)
    if job["engine"] == "EEVEE":
        eevee_engine_id()  # fail early on a Blender without EEVEE
    _fresh_file()
    properties.register()
    results = []
    for cell in job["cells"]:
        try:
            result = run_cell(job, cell)
        except Exception as exc:  # one broken cell must not lose the others' hours
            result = {"id": cell["id"], "kind": cell["kind"],
                      "error": f"{type(exc).__name__}: {exc}",
                      "traceback": traceback.format_exc()}
        results.append(result)
        with open(job["progress"], "a", encoding="utf-8") as f:
            f.write(json.dumps({"id": cell["id"], "error": result.get("error")}) + "\n")
        tmp = job["results"] + ".tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(results, f, indent=1)
        os.replace(tmp, job["results"])
    return 0


if __name__ == "__main__":
    headless.finish(main(sys.argv[1:]))
