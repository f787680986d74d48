"""Running a bench: the scene files and Blender jobs of a plan, one warm bpy child process per
configuration (``phong_bench.blender_worker``), then the evaluator cells and every cell's error
against the exact sphere, the extra rows (Blender's defaults, path-traced GI), and the summary.

The evaluator and the metrics run after the Blender work, so the two never compete for the
machine.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from blender_phong import imageio
from blender_phong.arguments import out_folder
from blender_phong.evaluate import evaluate
from blender_phong.progress import Progress
from blender_phong.scene import Scene
from phong_cli.blender_runner import BlenderNotFound, bpy_python, run_module

from . import metrics
from .metrics import (
    add_checks,
    analytic_sphere,
    bleeding,
    error_metrics,
    mode_evaluations,
    render_coverage,
)
from .plan import DEFAULT_ROW_LEVEL, MODES, PROG, BenchError
from .scenes import BOX_WHITE, box_scene, sphere_scene, with_material


def _cell_id(config, mode, exponent, level):
    backend, engine = config
    return f"{backend}-{engine}-{mode}-p{exponent:g}-L{level}"


def write_scenes(plan):
    """Scene files the worker builds from: one per sphere level (the cells override mode and
    exponent) and the box. Returns {level: path} and the box path."""
    folder = plan.out / "scenes"
    spheres = {}
    for level in plan.levels + ((DEFAULT_ROW_LEVEL,) if plan.extras else ()):
        if level not in spheres:
            spheres[level] = sphere_scene(level, plan.resolution).save(
                folder / f"sphere_L{level}.json").resolve()
    box = box_scene(plan.gi_resolution).save(folder / "box.json").resolve()
    return spheres, box


def make_jobs(plan, spheres, box):
    """One job per Blender configuration: {config: job dict}."""
    jobs = {}
    renders = (plan.out / "renders").resolve()
    for config in plan.configs:
        backend, engine = config
        cells = []
        for mode in plan.modes:
            if backend == "osl" and engine != "cycles":
                continue
            for exponent in plan.exponents:
                for level in plan.levels:
                    cid = _cell_id(config, mode, exponent, level)
                    cells.append({"id": cid, "kind": "study", "scene": str(spheres[level]),
                                  "mode": mode.upper(), "exponent": exponent, "level": level,
                                  "out": str(renders / f"{cid}.exr")})
        if plan.extras and config == ("nodes", "cycles"):
            for exponent in plan.exponents:
                cells.append({"id": f"default-p{exponent:g}", "kind": "default",
                              "scene": str(spheres[DEFAULT_ROW_LEVEL]), "exponent": exponent,
                              "level": DEFAULT_ROW_LEVEL, "samples": plan.default_samples,
                              "out": str(renders / f"default-p{exponent:g}.exr")})
                # the study render it is compared with, in case the sweep skips that level
                cid = f"study-phong-p{exponent:g}-L{DEFAULT_ROW_LEVEL}"
                cells.append({"id": cid, "kind": "study", "scene": str(spheres[DEFAULT_ROW_LEVEL]),
                              "mode": "PHONG", "exponent": exponent, "level": DEFAULT_ROW_LEVEL,
                              "out": str(renders / f"{cid}.exr")})
            cells.append({"id": "box-local", "kind": "study", "scene": str(box),
                          "mode": "PHONG", "out": str(renders / "box-local.exr")})
            cells.append({"id": "box-gi", "kind": "pathtraced", "scene": str(box),
                          "samples": plan.gi_samples, "out": str(renders / "box-gi.exr")})
        if cells:
            jobs[config] = {"engine": engine.upper(), "backend": backend.upper(),
                            "repeats": plan.repeats, "cells": cells}
    return jobs


def run_blender(plan, jobs, bar, tag=""):
    """Run every job in its own warm bpy process, one after another (they would compete for
    the two cores otherwise). Returns {cell id: worker result}."""
    try:
        bpy_python()
    except BlenderNotFound as exc:
        raise BenchError(f"{exc}; or run `{PROG} --no-blender` for the evaluator only") from None
    work = (plan.out / "work").resolve()
    work.mkdir(parents=True, exist_ok=True)
    total = sum(len(j["cells"]) for j in jobs.values())
    done_before = 0
    results = {}
    for config, job in jobs.items():
        name = "-".join(config) + tag
        job = dict(job, progress=str(work / f"{name}.progress.jsonl"),
                   results=str(work / f"{name}.results.json"))
        for key in ("progress", "results"):
            Path(job[key]).unlink(missing_ok=True)
        job_path = work / f"{name}.job.json"
        job_path.write_text(json.dumps(job, indent=1), encoding="utf-8")
        box = {}

        def target(job_path=job_path, box=box):
            try:
                box["proc"] = run_module("phong_bench.blender_worker", [str(job_path)],
                                         timeout=plan.timeout, capture=True)
            except (subprocess.TimeoutExpired, OSError) as exc:
                box["error"] = exc

        thread = threading.Thread(target=target, daemon=True)
        thread.start()
        n = len(job["cells"])
        while thread.is_alive():
            thread.join(0.5)
            done = _lines(job["progress"])
            bar(done_before + done, total, stage=f"Blender {config[0]}/{config[1]} "
                f"{done}/{n}")
        proc = box.get("proc")
        log = work / f"{name}.log"
        if proc is not None:
            log.write_text(f"exit {proc.returncode}\n--- stdout\n{proc.stdout}\n--- stderr\n"
                           f"{proc.stderr}", encoding="utf-8")
        if "error" in box or proc is None or proc.returncode != 0 or not Path(
                job["results"]).exists():
            why = box.get("error") or (proc and _last_line(proc.stderr)) or "no results"
            raise BenchError(f"the Blender worker for {config[0]}/{config[1]} failed ({why}); "
                             f"its log is {log}")
        for r in json.loads(Path(job["results"]).read_text(encoding="utf-8")):
            results[r["id"]] = r
        done_before += n
    return results


def earlier_results(plan):
    """Worker results an earlier run left in ``plan.out/work`` (later files win), keeping only
    cells that rendered and whose render is still there."""
    results = {}
    paths = sorted((plan.out / "work").glob("*.results.json"), key=lambda p: p.stat().st_mtime)
    for path in paths:
        for r in json.loads(path.read_text(encoding="utf-8")):
            if "error" not in r and Path(r.get("out", "")).exists():
                results[r["id"]] = r
    return results


def missing_jobs(jobs, results):
    """``jobs`` cut down to the cells ``results`` lacks (configurations with none left go)."""
    out = {}
    for config, job in jobs.items():
        cells = [c for c in job["cells"] if c["id"] not in results]
        if cells:
            out[config] = dict(job, cells=cells)
    return out


def _lines(path):
    try:
        with open(path, encoding="utf-8") as f:
            return sum(1 for _ in f)
    except OSError:
        return 0


def _last_line(text):
    lines = [s for s in (text or "").splitlines() if s.strip()]
    return lines[-1].strip() if lines else ""


def _median_time(fn, repeats):
    times, value = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - t0)
    return value, statistics.median(times)


def cycles_stamps(path):
    """Cycles' own split of a render from the EXR header it stamps: (synchronization_time,
    render_time) in seconds, or (None, None) (EEVEE, or no stamp). Resolution 0.01 s."""
    def seconds(text):
        parts = [float(x) for x in str(text).split(":")]
        return sum(x * 60.0 ** i for i, x in enumerate(reversed(parts)))

    found = {}
    try:
        for name, value in imageio.header_attributes(path).items():
            short = name.rpartition(".")[2]
            if name.startswith("cycles.") and short in ("synchronization_time", "render_time"):
                found[short] = seconds(value)
    except ValueError:
        return None, None
    return found.get("synchronization_time"), found.get("render_time")


def with_blender_normals(scene, result):
    """``scene`` with the corner normals Blender shaded with (the worker's
    ``corner_normals`` file), or ``scene`` itself when there is none."""
    path = result.get("corner_normals")
    if not path or not Path(path).exists():
        return scene
    with np.load(path, allow_pickle=False) as npz:
        objects = [replace(ob, corner_normals=npz[f"objects.{i}"])
                   if f"objects.{i}" in npz and npz[f"objects.{i}"].shape == ob.corner_normals.shape
                   else ob for i, ob in enumerate(scene.objects)]
    return Scene(camera=scene.camera, lights=scene.lights, materials=scene.materials,
                 objects=objects, render=scene.render)


def vs_evaluator(render_rgb, scene, result):
    """Max abs difference between a study render and the evaluator on Blender's own normals,
    over non-edge object pixels: how exactly the render computes the formula."""
    ev = evaluate(with_blender_normals(scene, result))
    judged = ev.coverage & ~ev.edge
    return float(np.abs(render_rgb[judged] - ev.image[judged]).max()) if judged.any() else None


def evaluate_cells(plan, blender_results, bar, bar_offset, bar_total):
    """Ground truth, evaluator cells and the Blender cells' errors. Returns the list of rows."""
    rows = []
    step = bar_offset
    for exponent in plan.exponents:
        truth = analytic_sphere(sphere_scene(0, plan.resolution, "phong", exponent))
        for level in plan.levels:
            base = sphere_scene(level, plan.resolution)
            tris = len(base.objects[0].triangles)
            for mode in plan.modes:
                scene = with_material(base, mode, exponent)
                ev, seconds = _median_time(lambda scene=scene: evaluate(scene), plan.repeats)
                err = error_metrics(ev.image, ev.coverage, truth)
                common = {"mode": mode, "exponent": exponent, "level": level,
                          "triangles": tris, "resolution": plan.resolution,
                          "evaluator_s": seconds,
                          "evaluations": mode_evaluations(mode, tris, err["pixels"]),
                          "evaluator_counts": dict(ev.evaluations),
                          "truth_s": truth.seconds}
                rows.append({"config": "evaluator", "backend": "evaluator",
                             "engine": "evaluator", **common, **err,
                             "render_s": seconds, "build_s": None, "sync_s": None,
                             "first_render_s": None, "vs_evaluator_max": 0.0})
                for config in plan.configs:
                    cid = _cell_id(config, mode, exponent, level)
                    r = blender_results.get(cid)
                    if r is None:
                        continue
                    row = {"config": "/".join(config), "backend": config[0],
                           "engine": config[1], **common}
                    if "error" in r:
                        row.update(error=r["error"], rmse=None, max=None, share_off=None,
                                   render_s=None)
                    else:
                        img = imageio.read_render(r["out"])
                        cov = render_coverage(img)
                        row.update(error_metrics(img.rgb, cov, truth))
                        row["evaluations"] = mode_evaluations(mode, tris, row["pixels"],
                                                              config[0])
                        row["vs_evaluator_max"] = vs_evaluator(img.rgb, scene, r)
                        row["cycles_sync_s"], row["cycles_render_s"] = cycles_stamps(r["out"])
                        row.update(render_cpu_s=r.get("render_cpu_median_s"),
                                   loadavg_1min=(r.get("loadavg") or [None])[0])
                        row.update(render_s=r["render_median_s"], render_runs=r["render_s"],
                                   build_s=r["build_s"], sync_s=r["sync_s"],
                                   first_render_s=r["first_render_s"], blender=r["blender"],
                                   engine_id=r["engine_id"], render_path=r["out"])
                    rows.append(row)
                step += 1
                bar(step, bar_total, stage=f"evaluating {mode} p={exponent:g} "
                    f"{tris} triangles")
    return rows


def extra_rows(plan, blender_results):
    """The default-settings and GI rows, with their ratios. Returns a dict (summary.json)."""
    out = {"default": [], "gi": None}
    for exponent in plan.exponents:
        d = blender_results.get(f"default-p{exponent:g}")
        s = blender_results.get(f"study-phong-p{exponent:g}-L{DEFAULT_ROW_LEVEL}")
        if d is None or s is None:
            continue
        if "error" in d or "error" in s:
            out["default"].append({"exponent": exponent,
                                   "error": d.get("error") or s.get("error")})
            continue
        truth = analytic_sphere(sphere_scene(0, plan.resolution, "phong", exponent))
        img = imageio.read_render(d["out"])
        err = error_metrics(img.rgb, render_coverage(img), truth)
        out["default"].append({
            "exponent": exponent, "level": DEFAULT_ROW_LEVEL,
            "triangles": d["triangles"], "resolution": plan.resolution,
            "default_render_s": d["render_median_s"], "default_warmup_s": d["first_render_s"],
            "default_cycles_sync_s": cycles_stamps(d["out"])[0],
            "default_cycles_render_s": cycles_stamps(d["out"])[1],
            "default_samples": d["samples"], "default_denoise": d["denoise"],
            "default_max_bounces": d["max_bounces"],
            "study_render_s": s["render_median_s"],
            "ratio_study_over_default": s["render_median_s"] / d["render_median_s"],
            "default_render_cpu_s": d.get("render_cpu_median_s"),
            "study_render_cpu_s": s.get("render_cpu_median_s"),
            "default_loadavg_1min": (d.get("loadavg") or [None])[0],
            "default_vs_formula_rmse": err["rmse"],
            "render_path": d["out"], "study_path": s["out"]})
    g, loc = blender_results.get("box-gi"), blender_results.get("box-local")
    if g is not None and loc is not None:
        if "error" in g or "error" in loc:
            out["gi"] = {"error": g.get("error") or loc.get("error")}
        else:
            box = box_scene(plan.gi_resolution)
            ev = evaluate(box)
            white = ev.coverage & ~ev.edge & np.isin(metrics.pixel_material(box, ev), BOX_WHITE)
            gi_img = imageio.read_render(g["out"]).rgb
            loc_img = imageio.read_render(loc["out"]).rgb
            out["gi"] = {
                "resolution": plan.gi_resolution, "gi_render_s": g["render_median_s"],
                "gi_warmup_s": g["first_render_s"], "gi_samples": g["samples"],
                "gi_cycles_sync_s": cycles_stamps(g["out"])[0],
                "gi_cycles_render_s": cycles_stamps(g["out"])[1],
                "gi_denoise": g["denoise"], "gi_max_bounces": g["max_bounces"],
                "local_render_s": loc["render_median_s"],
                "ratio_local_over_gi": loc["render_median_s"] / g["render_median_s"],
                "gi_render_cpu_s": g.get("render_cpu_median_s"),
                "local_render_cpu_s": loc.get("render_cpu_median_s"),
                "gi_loadavg_1min": (g.get("loadavg") or [None])[0],
                "bleeding_gi": bleeding(gi_img, white),
                "bleeding_local": bleeding(loc_img, white),
                "local_vs_evaluator_max": vs_evaluator(loc_img, box, loc),
                "gi_path": g["out"], "local_path": loc["out"]}
    return out


def machine():
    """What the numbers were measured on."""
    info = {"nproc": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "load_average_start": None}
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    info["ram_gib"] = round(int(line.split()[1]) / 2**20, 1)
        info["load_average_start"] = os.getloadavg()
    except OSError:
        pass
    return info


def run(plan):
    """Run the whole bench; returns (rows, summary)."""
    out_folder(plan.out)
    started = time.time()
    info = machine()
    spheres, box = write_scenes(plan)
    jobs = make_jobs(plan, spheres, box) if plan.blender else {}
    n_blender = sum(len(j["cells"]) for j in jobs.values())
    n_eval = len(plan.exponents) * len(plan.levels) * len(plan.modes)
    total = n_blender + n_eval
    with Progress("bench", enabled=plan.progress) as bar:
        if plan.reuse:
            results = earlier_results(plan)
            todo = missing_jobs(jobs, results)
            reused = sorted(set(results) & {c["id"] for j in jobs.values() for c in j["cells"]})
            if reused:
                plan.notes.append(f"{len(reused)} render(s) and their timings were reused from "
                                  f"an earlier run in this folder (--reuse-renders): "
                                  f"{', '.join(reused[:8])}{' …' if len(reused) > 8 else ''}")
            total = n_eval + sum(len(j["cells"]) for j in todo.values())
            n_blender = total - n_eval
            if todo:
                results.update(run_blender(plan, todo, bar, tag=f".resume{int(time.time())}"))
        else:
            results = run_blender(plan, jobs, bar) if jobs else {}
        t_blender = time.time() - started
        rows = evaluate_cells(plan, results, bar, n_blender, total)
        extras = extra_rows(plan, results) if plan.extras else {}
    info["load_average_end"] = os.getloadavg()
    blender_versions = sorted({r["blender"] for r in results.values() if "blender" in r})
    summary = {"command": plan.command, "machine": info, "blender": blender_versions,
               "resolution": plan.resolution, "repeats": plan.repeats,
               "levels": list(plan.levels), "exponents": list(plan.exponents),
               "configs": ["/".join(c) for c in plan.configs], "quick": plan.quick,
               "notes": plan.notes, "extras": extras,
               "wall_s": time.time() - started, "blender_wall_s": t_blender,
               }
    add_checks(rows, summary)
    return rows, summary


def replot(plan):
    """Re-derive the checks, table and plots from an earlier run in ``plan.out``."""
    try:
        rows = json.loads((plan.out / "cells.json").read_text(encoding="utf-8"))
        summary = json.loads((plan.out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise BenchError(f"{plan.out}: no earlier bench results to replot ({exc})") from None
    plan.exponents = tuple(summary["exponents"])
    plan.resolution, plan.repeats = summary["resolution"], summary["repeats"]
    plan.notes = summary.get("notes", [])
    plan.modes = tuple(m for m in MODES if any(r["mode"] == m for r in rows))
    summary["notes"] = [n for n in plan.notes if not n.startswith("no plots")]
    for r in rows:  # derived columns follow the current definitions
        r["evaluations"] = mode_evaluations(r["mode"], r["triangles"], r.get("pixels") or 0,
                                            r["backend"])
    results = {}
    for path in sorted((plan.out / "work").glob("*.results.json")):
        for r in json.loads(path.read_text(encoding="utf-8")):
            results[r["id"]] = r
    gi = (summary.get("extras") or {}).get("gi") or {}
    if results and summary.get("extras"):
        plan.gi_resolution = gi.get("resolution", plan.gi_resolution)
        summary["extras"] = extra_rows(plan, results)
    add_checks(rows, summary)
    return rows, summary

