"""``blender-phong bench``: what accuracy costs in time, for flat, Gouraud and per-pixel Phong.

The sweep: a smooth icosphere at several tessellation levels (20 · 4^s triangles) × the three
shading modes × Blender configurations (nodes/Cycles, osl/Cycles, nodes/EEVEE) × exponents, at
one resolution, plus the evaluator itself as a configuration that needs no Blender.

Ground truth is the analytic sphere: for every pixel centre the exact ray–sphere hit, with the
exact normal (hit − centre)/r, shaded by :func:`blender_phong.lighting.shade` with the same
lights and material. Every cell's image is compared with it over the pixels both cover:
RMSE and max over all channels, and the share of pixels whose largest channel error exceeds
1/255 (one step of an 8-bit display).

Blender work runs in one warm child process per configuration (``phong_study.bench_worker``,
started by :func:`blender_phong.blender_runner.run_module`): it builds each cell's scene from
the scene files written here, renders once to warm up, then times ``--repeats`` renders; the
scene-build, depsgraph-sync and warm-up times are reported separately. The evaluator and the
metrics run here, after the Blender work, so the two never compete for the machine.

Two extra rows: (a) Blender's default settings (Principled BSDF approximating the material,
default samples, adaptive sampling, bounces and denoiser) on the same sphere, with the ratio
"study render / default render"; (b) a path-traced global-illumination reference of a box with
coloured walls beside the study's local-illumination render of the same box, with how much
colour bleeds onto the white surfaces in each.

Outputs (``-o DIR``): ``cells.csv``, ``cells.json`` (every cell), ``summary.json`` (machine,
command, extra rows, ratios), ``table.md``, and with matplotlib (the ``plots`` extra)
``pareto.png``, ``error_vs_triangles.png``, ``time_vs_triangles.png``.

This module never imports bpy (it is part of the pure core).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import demo, lighting, meshgen, transform
from .cli import positive_int
from .scene import Camera, Light, Material, MeshObject, RenderInfo, Scene

PROG = "blender-phong bench"

#: Icosphere subdivisions of the full sweep: 20, 80, 320, 1280, 5120, 20480, 81920 triangles.
LEVELS = (0, 1, 2, 3, 4, 5, 6)
QUICK_LEVELS = (1, 3, 5)
MODES = ("flat", "gouraud", "phong")
EXPONENTS = (8.0, 256.0)
#: Blender configurations: (backend, engine). The evaluator is the configuration "evaluator".
CONFIGS = (("nodes", "cycles"), ("osl", "cycles"), ("nodes", "eevee"))
QUICK_CONFIGS = (("nodes", "cycles"),)
RESOLUTION = 512
QUICK_RESOLUTION = 128
REPEATS = 3
QUICK_REPEATS = 2
#: The sphere level of the default-settings row: 20 480 triangles, as in the add-on issue's
#: measurement.
DEFAULT_ROW_LEVEL = 5
#: The GI box renders smaller than the sweep: path tracing it at default samples takes minutes.
GI_RESOLUTION = 256
QUICK_GI_RESOLUTION = 64
#: Quick runs cap the path tracer's samples so the whole run stays under two minutes.
QUICK_GI_SAMPLES = 32
QUICK_DEFAULT_SAMPLES = 64

#: One step of an 8-bit display value.
ONE_STEP = 1.0 / 255.0

SPHERE_CENTRE = np.zeros(3)
SPHERE_RADIUS = 1.0

MATERIAL = dict(ambient=[0.04, 0.04, 0.05], diffuse=[0.2, 0.45, 0.8], specular=[0.6, 0.6, 0.6])


class BenchError(Exception):
    """Bad input or a failed stage; the message says what and what to do."""


# ---------------------------------------------------------------------------------------------
# scenes


def _rotation(axis, angle):
    c, s = math.cos(angle), math.sin(angle)
    R = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _translation(t):
    M = np.eye(4)
    M[:3, 3] = t
    return M


def _sphere_lights():
    return [Light(name="Key", type="POINT", matrix_world=_translation((3.0, -4.0, 4.0)),
                  color=[1.0, 1.0, 1.0], intensity=0.8),
            Light(name="Fill", type="SUN", matrix_world=demo._sun_matrix((-0.6, -0.7, 0.3)),
                  color=[1.0, 0.95, 0.9], intensity=0.4)]


def sphere_camera(resolution):
    """Perspective camera 5 BU in front of the unit sphere; the sphere spans ~80 % of the
    frame (70 mm lens on a 36 mm sensor: 2.57 BU wide at the centre's depth)."""
    return Camera(matrix_world=demo.look_at((0.0, -5.0, 0.0), (0.0, 0.0, 0.0)), lens=70.0,
                  sensor_width=36.0, sensor_fit="HORIZONTAL", clip_start=0.1, clip_end=100.0,
                  resolution_x=int(resolution), resolution_y=int(resolution))


def sphere_material(mode="phong", exponent=8.0):
    return Material(name="Sphere", shading=mode, exponent=float(exponent), **MATERIAL)


def sphere_scene(level, resolution, mode="phong", exponent=8.0):
    """The sweep's scene: a smooth icosphere of ``level`` subdivisions (20 · 4^level
    triangles, vertices on the unit sphere, exact radial corner normals)."""
    mesh = meshgen.icosphere(level, radius=SPHERE_RADIUS, smooth=True)
    ob = MeshObject(name="Sphere", matrix_world=_translation(SPHERE_CENTRE),
                    positions=mesh.positions, triangles=mesh.triangles,
                    corner_normals=mesh.corner_normals)
    return Scene(camera=sphere_camera(resolution), lights=_sphere_lights(),
                 materials=[sphere_material(mode, exponent)], objects=[ob],
                 render=RenderInfo(engine="evaluator"))


def with_material(scene, mode, exponent):
    """``scene`` with its (single) material switched to ``mode`` and ``exponent``."""
    mat = replace(scene.materials[0], shading=mode, exponent=float(exponent))
    return Scene(camera=scene.camera, lights=scene.lights, materials=[mat],
                 objects=scene.objects, render=scene.render)


#: Box walls: (name, material index, model matrix of a 2×2 plane whose normal +Z faces inwards).
def _box_walls():
    return [
        ("Floor", 0, _translation((0.0, 0.0, 0.0))),
        ("Ceiling", 0, _translation((0.0, 0.0, 2.0)) @ _rotation("x", math.pi)),
        ("Back", 0, _translation((0.0, 1.0, 1.0)) @ _rotation("x", math.pi / 2)),
        ("Left", 1, _translation((-1.0, 0.0, 1.0)) @ _rotation("y", math.pi / 2)),
        ("Right", 2, _translation((1.0, 0.0, 1.0)) @ _rotation("y", -math.pi / 2)),
    ]


#: Material indices of the box's white surfaces (where colour bleeding shows).
BOX_WHITE = (0, 3)


def box_scene(resolution):
    """A box with a red left and a green right wall, open towards the camera, a white sphere
    inside and a point light under the ceiling: the scene where global illumination matters
    (colour bleeds from the walls onto the white floor, back wall, ceiling and sphere)."""
    materials = [
        Material(name="White", ambient=[0.03] * 3, diffuse=[0.75] * 3, specular=[0.0] * 3,
                 exponent=1.0, shading="phong"),
        Material(name="Red", ambient=[0.03, 0.005, 0.005], diffuse=[0.75, 0.08, 0.06],
                 specular=[0.0] * 3, exponent=1.0, shading="phong"),
        Material(name="Green", ambient=[0.005, 0.03, 0.005], diffuse=[0.1, 0.65, 0.1],
                 specular=[0.0] * 3, exponent=1.0, shading="phong"),
        Material(name="Ball", ambient=[0.03] * 3, diffuse=[0.75] * 3, specular=[0.3] * 3,
                 exponent=32.0, shading="phong"),
    ]
    plane = meshgen.plane(2.0, 8)
    objects = [MeshObject(name=name, matrix_world=M, positions=plane.positions,
                          triangles=plane.triangles, corner_normals=plane.corner_normals,
                          materials=[mi]) for name, mi, M in _box_walls()]
    ball = meshgen.icosphere(4, radius=0.45)
    objects.append(MeshObject(name="Ball", matrix_world=_translation((0.25, 0.2, 0.45)),
                              positions=ball.positions, triangles=ball.triangles,
                              corner_normals=ball.corner_normals, materials=[3]))
    lights = [Light(name="Lamp", type="POINT", matrix_world=_translation((0.0, 0.0, 1.8)),
                    color=[1.0, 1.0, 1.0], intensity=1.0)]
    camera = Camera(matrix_world=demo.look_at((0.0, -3.6, 1.0), (0.0, 0.0, 1.0)), lens=35.0,
                    sensor_width=36.0, sensor_fit="HORIZONTAL", resolution_x=int(resolution),
                    resolution_y=int(resolution))
    return Scene(camera=camera, lights=lights, materials=materials, objects=objects,
                 render=RenderInfo(engine="evaluator"))


# ---------------------------------------------------------------------------------------------
# ground truth


def pixel_rays(camera):
    """Rays through every pixel centre: origins and unit directions, (H, W, 3) world space,
    top image row first (window row j is image row H − 1 − j)."""
    w, h = transform.image_size(camera)
    xmin, xmax, ymin, ymax = transform.viewplane(camera)
    x = xmin + (np.arange(w) + 0.5) / w * (xmax - xmin)
    y = ymin + (h - 1 - np.arange(h) + 0.5) / h * (ymax - ymin)
    X, Y = np.meshgrid(x, y)                          # (H, W): row 0 is the top of the image
    C = camera.matrix_world.copy()
    R = C[:3, :3] / np.linalg.norm(C[:3, :3], axis=0)
    if camera.type == "ORTHO":
        local = np.stack([X, Y, np.zeros_like(X)], axis=-1)
        origins = local @ R.T + C[:3, 3]
        directions = np.broadcast_to(-R[:, 2], origins.shape).copy()
    else:
        local = np.stack([X, Y, np.full_like(X, -camera.clip_start)], axis=-1)
        directions = lighting.normalize(local @ R.T)
        origins = np.broadcast_to(C[:3, 3], directions.shape).copy()
    return origins, directions


@dataclass
class Truth:
    """The analytic reference: image (H, W, 3) linear RGB, coverage (H, W) bool."""

    image: np.ndarray
    coverage: np.ndarray
    seconds: float


def analytic_sphere(scene, centre=SPHERE_CENTRE, radius=SPHERE_RADIUS):
    """Shade the exact sphere (centre, radius) per pixel with ``scene``'s lights and first
    material: exact ray–sphere hits, exact normals, :func:`lighting.shade`."""
    t0 = time.perf_counter()
    origins, d = pixel_rays(scene.camera)
    oc = origins - np.asarray(centre, dtype=np.float64)
    b = np.sum(d * oc, axis=-1)
    c = np.sum(oc * oc, axis=-1) - radius * radius
    disc = b * b - c
    hit = disc >= 0.0
    t = -b - np.sqrt(np.where(hit, disc, 0.0))
    hit &= t > 0.0
    points = origins + t[..., None] * d
    normals = (points - centre) / radius
    cam = scene.camera
    eye = (np.broadcast_to(cam.view_axis, points.shape) if cam.type == "ORTHO"
           else cam.position - points)
    terms = lighting.shade_material(points[hit], normals[hit], eye[hit], scene.materials[0],
                                    scene.lights)
    image = np.zeros(points.shape)
    image[hit] = terms.total
    return Truth(image=image, coverage=hit, seconds=time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------------
# metrics


def error_metrics(image, coverage, truth):
    """Error of ``image`` (H, W, 3) against the :class:`Truth` over pixels both cover.

    Returns rmse and max over every channel of those pixels, share_off (pixels whose largest
    channel error exceeds 1/255), pixels (how many were judged) and silhouette_px (pixels
    covered by exactly one of the two: the outline the mesh gets wrong).
    """
    both = coverage & truth.coverage
    n = int(both.sum())
    if n == 0:
        return {"rmse": None, "max": None, "share_off": None, "pixels": 0,
                "silhouette_px": int((coverage ^ truth.coverage).sum())}
    err = np.abs(np.asarray(image, dtype=np.float64)[both] - truth.image[both])
    return {"rmse": float(np.sqrt(np.mean(err * err))), "max": float(err.max()),
            "share_off": float(np.mean(err.max(axis=-1) > ONE_STEP)), "pixels": n,
            "silhouette_px": int((coverage ^ truth.coverage).sum())}


def render_coverage(render):
    """Object pixels of a render read by :func:`blender_phong.imageio.read_render`: the
    non-black ones. Alpha cannot tell (the film is opaque: alpha is 1 on the world too), but
    the world is black and the sweep's material has k_a > 0, so every object pixel is lit."""
    return np.any(render.rgb > 0, axis=-1)


def bleeding(image, mask):
    """How much colour the white surfaces show: mean |R − G| / (R + G + B) over ``mask`` (a
    white surface under white-ish light shows nearly none without bounces)."""
    px = np.asarray(image, dtype=np.float64)[mask]
    s = px.sum(axis=-1)
    ok = s > 1e-6
    if not ok.any():
        return None
    return float(np.mean(np.abs(px[ok, 0] - px[ok, 1]) / s[ok]))


# ---------------------------------------------------------------------------------------------
# the plan


@dataclass
class Plan:
    """What one bench run does; built from the command line by :func:`make_plan`."""

    out: Path
    levels: tuple
    modes: tuple
    exponents: tuple
    configs: tuple
    resolution: int
    repeats: int
    gi_resolution: int
    gi_samples: int | None
    default_samples: int | None
    quick: bool
    extras: bool
    blender: bool
    progress: bool | None
    replot: bool = False
    reuse: bool = False
    command: str = ""
    timeout: float = 6 * 3600.0
    notes: list = field(default_factory=list)


def _level(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number 0..7, got {text!r}") from None
    if not 0 <= value <= 7:
        raise argparse.ArgumentTypeError(f"icosphere level: expected 0..7 (20 to 327 680 "
                                         f"triangles), got {value}")
    return value


def _exponent(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a finite exponent >= 0, got {text}")
    return value


def _config(text):
    backend, _, engine = text.lower().partition("/")
    if (backend, engine) not in CONFIGS:
        names = ", ".join(f"{b}/{e}" for b, e in CONFIGS)
        raise argparse.ArgumentTypeError(f"unknown configuration {text!r}: choose from {names}")
    return (backend, engine)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise BenchError(f"{message} (see `{PROG} --help`)")


def build_parser():
    p = _Parser(prog=PROG, description="Accuracy versus time of flat, Gouraud and per-pixel "
                "Phong shading on a tessellated sphere, against the analytic sphere.")
    p.add_argument("-o", "--output", default="out/bench", metavar="DIR",
                   help="output folder (default: out/bench)")
    p.add_argument("--quick", action="store_true",
                   help=f"small subset (levels {', '.join(map(str, QUICK_LEVELS))}, nodes/cycles, "
                        f"{QUICK_RESOLUTION}², {QUICK_REPEATS} repeats): under two minutes")
    p.add_argument("--resolution", type=positive_int, metavar="N",
                   help=f"image width and height in pixels (default {RESOLUTION}, quick "
                        f"{QUICK_RESOLUTION})")
    p.add_argument("--repeats", type=positive_int, metavar="N",
                   help=f"timed renders per cell after the warm-up; the median is reported "
                        f"(default {REPEATS}, quick {QUICK_REPEATS})")
    p.add_argument("--levels", type=_level, nargs="+", metavar="S",
                   help="icosphere subdivisions (20·4^S triangles; default 0 1 2 3 4 5 6)")
    p.add_argument("--exponents", type=_exponent, nargs="+", metavar="P",
                   help="Phong exponents (default 8 256)")
    p.add_argument("--modes", nargs="+", choices=MODES, help="shading modes (default all)")
    p.add_argument("--configs", type=_config, nargs="+", metavar="BACKEND/ENGINE",
                   help="Blender configurations (default nodes/cycles osl/cycles nodes/eevee)")
    p.add_argument("--no-blender", action="store_true",
                   help="evaluator and ground truth only: no Blender renders, no extra rows")
    p.add_argument("--reuse-renders", action="store_true",
                   help="resume: reuse the renders and timings an earlier run left in -o DIR "
                        "(its work/ folder), render only the cells missing or failed there, "
                        "then evaluate everything")
    p.add_argument("--replot", action="store_true",
                   help="no new measurements: rewrite table.md, the plots and the checks from "
                        "the cells.json and summary.json an earlier run left in -o DIR")
    p.add_argument("--no-extras", action="store_true",
                   help="skip the default-settings and global-illumination rows")
    p.add_argument("--gi-resolution", type=positive_int, metavar="N",
                   help=f"resolution of the box renders (default {GI_RESOLUTION}, quick "
                        f"{QUICK_GI_RESOLUTION})")
    p.add_argument("--gi-samples", type=positive_int, metavar="N",
                   help="path-tracing samples of the GI reference (default: Blender's default, "
                        f"quick {QUICK_GI_SAMPLES})")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="always show the progress bar (default: only on a terminal)")
    bar.add_argument("--no-progress", dest="progress", action="store_false",
                     help="never show the progress bar")
    return p


def make_plan(argv):
    args = build_parser().parse_args(argv)
    q = args.quick
    plan = Plan(
        out=Path(args.output),
        levels=tuple(dict.fromkeys(args.levels or (QUICK_LEVELS if q else LEVELS))),
        modes=tuple(dict.fromkeys(args.modes or MODES)),
        exponents=tuple(dict.fromkeys(args.exponents or EXPONENTS)),
        configs=tuple(dict.fromkeys(args.configs or (QUICK_CONFIGS if q else CONFIGS))),
        resolution=args.resolution or (QUICK_RESOLUTION if q else RESOLUTION),
        repeats=args.repeats or (QUICK_REPEATS if q else REPEATS),
        gi_resolution=args.gi_resolution or (QUICK_GI_RESOLUTION if q else GI_RESOLUTION),
        gi_samples=args.gi_samples or (QUICK_GI_SAMPLES if q else None),
        default_samples=QUICK_DEFAULT_SAMPLES if q else None,
        quick=q, extras=not (args.no_extras or args.no_blender), blender=not args.no_blender,
        progress=args.progress, replot=args.replot, reuse=args.reuse_renders,
        command=" ".join(["blender-phong", "bench"] + list(argv)),
    )
    if q:
        plan.notes.append(f"quick run: the default-settings row is capped at "
                          f"{QUICK_DEFAULT_SAMPLES} samples and the GI reference at "
                          f"{plan.gi_samples}, so their times are not Blender's defaults")
    return plan


def _out_folder(folder):
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise BenchError(f"{folder}: the output folder is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BenchError(f"{folder}: cannot create the output folder "
                         f"({exc.strerror or exc})") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BenchError(f"{folder}: the output folder is not writable")
    return folder


# ---------------------------------------------------------------------------------------------
# Blender work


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
    from .blender_runner import BlenderNotFound, bpy_python, run_module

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
                box["proc"] = run_module("phong_study.bench_worker", [str(job_path)],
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


# ---------------------------------------------------------------------------------------------
# evaluation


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
    from .imageio import _oiio

    def seconds(text):
        parts = [float(x) for x in str(text).split(":")]
        return sum(x * 60.0 ** i for i, x in enumerate(reversed(parts)))

    oiio = _oiio()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        oiio.geterror()
        return None, None
    try:
        found = {}
        for attr in inp.spec().extra_attribs:
            name = attr.name.rpartition(".")[2]
            if attr.name.startswith("cycles.") and name in ("synchronization_time",
                                                            "render_time"):
                found[name] = seconds(attr.value)
        return found.get("synchronization_time"), found.get("render_time")
    except ValueError:
        return None, None
    finally:
        inp.close()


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
    from .evaluate import evaluate

    ev = evaluate(with_blender_normals(scene, result))
    judged = ev.coverage & ~ev.edge
    return float(np.abs(render_rgb[judged] - ev.image[judged]).max()) if judged.any() else None


def mode_evaluations(mode, triangles, pixels, backend="nodes"):
    """Lighting evaluations a cell costs. The lecture's counts (and the node backend's, whose
    modifier lights every triangle or corner once): flat one per triangle, Gouraud one per
    corner, Phong one per pixel. The OSL backend runs the formula in the pixel's shader, so
    it pays per pixel: once for flat, three times (one per corner) for Gouraud."""
    if backend == "osl":
        return {"flat": pixels, "gouraud": 3 * pixels, "phong": pixels}[mode]
    return {"flat": triangles, "gouraud": 3 * triangles, "phong": pixels}[mode]


def evaluate_cells(plan, blender_results, bar, bar_offset, bar_total):
    """Ground truth, evaluator cells and the Blender cells' errors. Returns the list of rows."""
    from . import imageio
    from .evaluate import evaluate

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
    from . import imageio
    from .evaluate import evaluate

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
            white = ev.coverage & ~ev.edge & np.isin(_pixel_material(box, ev), BOX_WHITE)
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


def _pixel_material(scene, ev):
    """Scene material index of the triangle every pixel shows (−1 for none)."""
    mats = np.concatenate([ob.triangle_materials for ob in scene.objects])
    out = np.full(ev.triangle.shape, -1, dtype=np.int64)
    hit = ev.triangle >= 0
    out[hit] = mats[ev.triangle[hit]]
    return out


# ---------------------------------------------------------------------------------------------
# outputs

CSV_FIELDS = ("config", "backend", "engine", "mode", "exponent", "level", "triangles",
              "resolution", "rmse", "max", "share_off", "pixels", "silhouette_px",
              "render_s", "render_cpu_s", "loadavg_1min", "build_s", "sync_s",
              "first_render_s", "cycles_sync_s",
              "cycles_render_s", "evaluator_s", "evaluations", "vs_evaluator_max", "error")


def write_csv(path, rows):
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in CSV_FIELDS})


def _fmt(x, kind):
    if x is None:
        return "–"
    if kind == "err":
        return f"{x:.2e}"
    if kind == "pct":
        return f"{100 * x:.1f} %"
    if kind == "ms":
        return f"{1000 * x:.0f}" if x >= 0.0995 else f"{1000 * x:.1f}"
    if kind == "s":
        return f"{x:.1f}"
    return str(x)


def pivot_markdown(rows, config):
    """The slide version: one line per (mode, triangles) with the error at every exponent (of
    ``config``'s renders) and the time per image of every configuration (median over exponents)."""
    exps = sorted({r["exponent"] for r in rows})
    configs = [c for c in CONFIG_MARKERS if any(r["config"] == c for r in rows)]
    head = (["mode", "triangles"] + [f"RMSE p={p:g}" for p in exps]
            + [f"> 1/255 p={p:g}" for p in exps] + [f"{c} ms" for c in configs])
    out = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    keys = sorted({(MODES.index(r["mode"]), r["triangles"]) for r in rows})
    for mi, tris in keys:
        mode = MODES[mi]

        def cell(c, p=None, mode=mode, tris=tris):
            return [r for r in rows if r["config"] == c and r["mode"] == mode
                    and r["triangles"] == tris and (p is None or r["exponent"] == p)]
        errs = [_fmt(x[0].get("rmse"), "err") if (x := cell(config, p)) else "–" for p in exps]
        offs = [_fmt(x[0].get("share_off"), "pct") if (x := cell(config, p)) else "–"
                for p in exps]
        times = []
        for c in configs:
            ts = [r["render_s"] for r in cell(c) if r.get("render_s")]
            times.append(_fmt(statistics.median(ts), "ms") if ts else "–")
        out.append(f"| {mode} | {tris:,} | " + " | ".join(errs + offs + times) + " |")
    return out + [""]


def markdown_table(rows, summary):
    """The whole result as Markdown: the pivot, the equal-error table, the extra rows, then
    one row per cell."""
    config = summary.get("checked_config", "nodes/cycles")
    out = [f"Errors of {config} renders against the analytic sphere; times per image "
           f"(render median, or the evaluator's), median over the exponents.", ""]
    out += pivot_markdown(rows, config)
    out += equal_error_markdown(summary.get("equal_error") or [])
    out += extras_markdown(summary)
    out += ["| config | mode | p | triangles | RMSE | max | > 1/255 | render ms | build ms "
           "| sync ms | warm-up s | evaluator ms | evaluations | vs evaluator |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        out.append(
            f"| {r['config']} | {r['mode']} | {r['exponent']:g} | {r['triangles']} | "
            f"{_fmt(r.get('rmse'), 'err')} | {_fmt(r.get('max'), 'err')} | "
            f"{_fmt(r.get('share_off'), 'pct')} | {_fmt(r.get('render_s'), 'ms')} | "
            f"{_fmt(r.get('build_s'), 'ms')} | {_fmt(r.get('sync_s'), 'ms')} | "
            f"{_fmt(r.get('first_render_s'), 's')} | {_fmt(r.get('evaluator_s'), 'ms')} | "
            f"{r['evaluations']} | {_fmt(r.get('vs_evaluator_max'), 'err')} |")
    return "\n".join(out) + "\n"


def _cpu(x):
    return "–" if x is None else f"{x:.3g}"


def extras_markdown(summary):
    ex = summary.get("extras") or {}
    out = []
    if ex.get("default"):
        out += ["| extra row | p | triangles | resolution | samples | denoiser | bounces | "
                "render s | study render s | study / default | CPU s: default, study |",
                "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|"]
        for d in ex["default"]:
            if "error" in d:
                out.append(f"| Blender defaults (failed: {d['error']}) | {d['exponent']:g} "
                           "| | | | | | | | |")
                continue
            out.append(f"| Blender defaults, Principled BSDF | {d['exponent']:g} | "
                       f"{d['triangles']} | {d['resolution']}² | {d['default_samples']} | "
                       f"{'on' if d['default_denoise'] else 'off'} | "
                       f"{d['default_max_bounces']} | {d['default_render_s']:.2f} | "
                       f"{d['study_render_s']:.3f} | {d['ratio_study_over_default']:.2g} "
                       f"(1/{1 / d['ratio_study_over_default']:,.0f}) | "
                       f"{_cpu(d.get('default_render_cpu_s'))}, "
                       f"{_cpu(d.get('study_render_cpu_s'))} |")
        out.append("")
    g = ex.get("gi")
    if g:
        if "error" in g:
            out.append(f"GI reference failed: {g['error']}")
        else:
            out += ["| box with coloured walls | resolution | samples | bounces | render s | "
                    "CPU s | colour bleeding on white |",
                    "|---|---:|---:|---:|---:|---:|---:|",
                    f"| path-traced GI (Blender defaults) | {g['resolution']}² | "
                    f"{g['gi_samples']} | {g['gi_max_bounces']} | {g['gi_render_s']:.2f} | "
                    f"{_cpu(g.get('gi_render_cpu_s'))} | {g['bleeding_gi']:.3f} |",
                    f"| study, Phong, local only | {g['resolution']}² | 1 | 0 | "
                    f"{g['local_render_s']:.3f} | {_cpu(g.get('local_render_cpu_s'))} | "
                    f"{g['bleeding_local']:.3f} |",
                    "",
                    f"local / GI render time: {g['ratio_local_over_gi']:.2g} (the path "
                    f"tracer takes {1 / g['ratio_local_over_gi']:,.0f}× as long)"]
        out.append("")
    return out


def _front(points):
    """Pareto front of (time, error) points: sorted by time, each with a lower error than
    every faster point."""
    best, front = math.inf, []
    for t, e in sorted(points):
        if e < best:
            front.append((t, e))
            best = e
    return front


MODE_COLOURS = {"flat": "tab:orange", "gouraud": "tab:green", "phong": "tab:blue"}
CONFIG_MARKERS = {"evaluator": "x", "nodes/cycles": "o", "osl/cycles": "s", "nodes/eevee": "^"}


def write_plots(folder, rows, plan):
    """The three plots as PNGs; returns their paths (none without matplotlib)."""
    try:
        import matplotlib
    except ImportError:
        return []
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("rmse") and r.get("render_s")]
    configs = [c for c in CONFIG_MARKERS if any(r["config"] == c for r in ok)]
    paths = []
    ne = len(plan.exponents)

    fig, axes = plt.subplots(1, ne, figsize=(6.2 * ne, 4.8), squeeze=False)
    for ax, p in zip(axes[0], plan.exponents):
        for mode in plan.modes:
            pts = [(r["render_s"], r["rmse"], r["config"]) for r in ok
                   if r["mode"] == mode and r["exponent"] == p]
            for c in configs:
                mine = [(t, e) for t, e, cc in pts if cc == c]
                if mine:
                    ax.scatter(*zip(*mine), color=MODE_COLOURS[mode], marker=CONFIG_MARKERS[c],
                               s=22, alpha=0.75)
            front = _front([(t, e) for t, e, _ in pts])
            if front:
                ax.step(*zip(*front), where="post", color=MODE_COLOURS[mode], lw=1.6,
                        label=f"{mode} (Pareto front)")
        for c in configs:
            ax.scatter([], [], color="grey", marker=CONFIG_MARKERS[c], label=c)
        ax.set(xscale="log", yscale="log", xlabel="time per image (s): render median, or "
               "evaluator", ylabel="RMSE vs analytic sphere", title=f"p = {p:g}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Error vs time per shading mode, {plan.resolution}²")
    fig.tight_layout()
    paths.append(_save(fig, folder / "pareto.png", plt))

    fig, axes = plt.subplots(1, ne, figsize=(6.2 * ne, 4.8), squeeze=False)
    main = "nodes/cycles" if "nodes/cycles" in configs else configs[0] if configs else None
    for ax, p in zip(axes[0], plan.exponents):
        for mode in plan.modes:
            for c, style in ((main, "-"), ("evaluator", ":")):
                pts = sorted((r["triangles"], r["rmse"]) for r in ok if r["config"] == c
                             and r["mode"] == mode and r["exponent"] == p)
                if pts and (c != "evaluator" or main != "evaluator"):
                    ax.plot(*zip(*pts), style, marker="o", ms=3.5, color=MODE_COLOURS[mode],
                            label=f"{mode} ({c})")
        ax.set(xscale="log", yscale="log", xlabel="triangles", ylabel="RMSE vs analytic sphere",
               title=f"p = {p:g}")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"Error vs tessellation, {plan.resolution}²")
    fig.tight_layout()
    paths.append(_save(fig, folder / "error_vs_triangles.png", plt))

    fig, axes = plt.subplots(1, len(configs) or 1, figsize=(4.6 * max(len(configs), 1), 4.4),
                             squeeze=False, sharey=True)
    for ax, c in zip(axes[0], configs):
        for mode in plan.modes:
            for p, style in zip(plan.exponents, ("-", "--", ":", "-.")):
                pts = sorted((r["triangles"], r["render_s"]) for r in ok if r["config"] == c
                             and r["mode"] == mode and r["exponent"] == p)
                if pts:
                    ax.plot(*zip(*pts), style, marker="o", ms=3.5, color=MODE_COLOURS[mode],
                            label=f"{mode}, p = {p:g}")
        ax.set(xscale="log", yscale="log", xlabel="triangles", title=c)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("time per image (s)")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"Render time vs tessellation (median of {plan.repeats} after a warm-up), "
                 f"{plan.resolution}²")
    fig.tight_layout()
    paths.append(_save(fig, folder / "time_vs_triangles.png", plt))
    return paths


def _save(fig, path, plt):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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


# ---------------------------------------------------------------------------------------------
# equal error: how many triangles each mode needs to match Phong


def _loglog(x0, y0, x1, y1, y):
    """x where the log-log segment (x0, y0)–(x1, y1) reaches y."""
    t = (math.log(y) - math.log(y0)) / (math.log(y1) - math.log(y0))
    return math.exp(math.log(x0) + t * (math.log(x1) - math.log(x0)))


def _at(points, x):
    """The log-log interpolation of sorted (x, y) points at x (None outside them)."""
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        if x0 <= x <= x1:
            if x1 == x0:
                return y0
            t = (math.log(x) - math.log(x0)) / (math.log(x1) - math.log(x0))
            return math.exp(math.log(y0) + t * (math.log(y1) - math.log(y0)))
    return None


def equal_error(rows, config="nodes/cycles", against=("gouraud", "flat")):
    """For every Phong cell of ``config``: the triangle count at which each mode in ``against``
    first reaches the same RMSE (log-log interpolation between the sweep's levels; None when it
    does not within the sweep), and the render times there. Returns a list of dicts."""
    ok = [r for r in rows if r["config"] == config and r.get("rmse") and r.get("render_s")]
    out = []
    for p in sorted({r["exponent"] for r in ok}):
        curves = {m: sorted((r["triangles"], r["rmse"], r["render_s"]) for r in ok
                            if r["mode"] == m and r["exponent"] == p) for m in MODES}
        for tris, err, secs in curves["phong"]:
            entry = {"exponent": p, "phong_triangles": tris, "phong_rmse": err,
                     "phong_render_s": secs,
                     "largest_triangles": max(t for c in curves.values() for t, _, _ in c)}
            for mode in against:
                c = curves[mode]
                need = None
                if c and c[0][1] <= err:
                    need = c[0][0]
                for (t0, e0, _), (t1, e1, _) in zip(c, c[1:]):
                    if need is None and e0 > err >= e1:
                        need = _loglog(t0, e0, t1, e1, err)
                entry[f"{mode}_triangles"] = need
                entry[f"{mode}_render_s"] = (None if need is None else
                                             _at([(t, s_) for t, _, s_ in c], need))
                entry[f"{mode}_over_phong_triangles"] = None if need is None else need / tris
            out.append(entry)
    return out


def equal_error_markdown(entries):
    if not entries:
        return []
    out = ["| p | Phong: triangles | Phong RMSE | Phong render ms | Gouraud needs triangles "
           "(× Phong) | Gouraud render ms | flat needs triangles (× Phong) | flat render ms |",
           "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for e in entries:
        def need(mode, e=e):
            t = e[f"{mode}_triangles"]
            if t is None:
                return f"> {e['largest_triangles']:,} (not reached)", "–"
            return (f"{t:,.0f} (× {e[f'{mode}_over_phong_triangles']:.0f})",
                    _fmt(e[f"{mode}_render_s"], "ms"))
        g, f = need("gouraud"), need("flat")
        out.append(f"| {e['exponent']:g} | {e['phong_triangles']:,} | {e['phong_rmse']:.2e} | "
                   f"{_fmt(e['phong_render_s'], 'ms')} | {g[0]} | {g[1]} | {f[0]} | {f[1]} |")
    return out + [""]


# ---------------------------------------------------------------------------------------------
# checks (used by tests/test_bench.py, and printed at the end of a run)


def sanity(rows, config="nodes/cycles"):
    """The claims the sweep should bear out, as {claim: (ok, detail)}: error decreases with
    tessellation for flat and Gouraud, Phong beats Gouraud at every level, all times > 0."""
    checks = {}
    ok_rows = [r for r in rows if r["config"] == config and r.get("rmse") is not None]
    for mode in ("flat", "gouraud"):
        bad = []
        for p in sorted({r["exponent"] for r in ok_rows}):
            seq = sorted((r["triangles"], r["rmse"]) for r in ok_rows
                         if r["mode"] == mode and r["exponent"] == p)
            bad += [f"p={p:g}: {a[0]}→{b[0]} triangles {a[1]:.3g}→{b[1]:.3g}"
                    for a, b in zip(seq, seq[1:]) if not b[1] < a[1]]
        checks[f"{mode} error decreases with tessellation"] = (not bad, "; ".join(bad))
    bad = []
    for r in ok_rows:
        if r["mode"] != "phong":
            continue
        g = [x for x in ok_rows if x["mode"] == "gouraud" and x["exponent"] == r["exponent"]
             and x["level"] == r["level"]]
        if g and not r["rmse"] < g[0]["rmse"]:
            bad.append(f"p={r['exponent']:g}, {r['triangles']} triangles: phong "
                       f"{r['rmse']:.3g} >= gouraud {g[0]['rmse']:.3g}")
    checks["phong error below gouraud at equal tessellation"] = (not bad, "; ".join(bad))
    failed = [f"{r['config']} {r['mode']} p={r['exponent']:g} L{r['level']}" for r in rows
              if r.get("error")]
    checks["every cell rendered"] = (not failed, "; ".join(failed[:5]))
    times = [(r["config"], k, r.get(k)) for r in rows for k in ("render_s", "evaluator_s")
             if k in r and r.get("error") is None]
    bad = [f"{c} {k}={v}" for c, k, v in times if not (v is not None and v > 0)]
    checks["every time positive"] = (not bad, "; ".join(bad[:5]))
    return checks


# ---------------------------------------------------------------------------------------------
# main


def run(plan):
    """Run the whole bench; returns (rows, summary)."""
    from .progress import Progress

    _out_folder(plan.out)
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


def main_config(rows):
    """The configuration the checks and the equal-error table are about: nodes/cycles when it
    ran, else the evaluator."""
    return "nodes/cycles" if any(r["config"] == "nodes/cycles" for r in rows) else "evaluator"


def add_checks(rows, summary):
    config = main_config(rows)
    summary["checked_config"] = config
    summary["sanity"] = {k: {"ok": v[0], "detail": v[1]}
                         for k, v in sanity(rows, config).items()}
    summary["equal_error"] = equal_error(rows, config)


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


def write_outputs(plan, rows, summary):
    folder = plan.out
    write_csv(folder / "cells.csv", rows)
    with open(folder / "cells.json", "w", encoding="utf-8") as f:
        json.dump(rows, f, indent=1)
    (folder / "table.md").write_text(markdown_table(rows, summary), encoding="utf-8")
    plots = write_plots(folder, rows, plan)
    summary["plots"] = [str(p) for p in plots]
    if not plots:
        summary["notes"].append("no plots: matplotlib is not installed "
                                "(`pip install -e .[plots]`)")
    with open(folder / "summary.json", "w", encoding="utf-8") as f:
        json.dump(summary, f, indent=1)


def print_summary(rows, summary, stream=sys.stdout):
    ex = summary.get("extras") or {}
    for d in ex.get("default", []):
        if "error" not in d:
            print(f"study render / default render (p={d['exponent']:g}, {d['triangles']} "
                  f"triangles, {d['resolution']}²): {d['study_render_s']:.3f} s / "
                  f"{d['default_render_s']:.2f} s = {d['ratio_study_over_default']:.2g} "
                  f"(1/{1 / d['ratio_study_over_default']:,.0f})",
                  file=stream)
    g = ex.get("gi")
    if g and "error" not in g:
        print(f"local study / path-traced GI (box, {g['resolution']}²): "
              f"{g['local_render_s']:.3f} s / {g['gi_render_s']:.2f} s = "
              f"{g['ratio_local_over_gi']:.2g} (1/{1 / g['ratio_local_over_gi']:,.0f}); "
              f"colour bleeding on white "
              f"{g['bleeding_local']:.3f} vs {g['bleeding_gi']:.3f}", file=stream)
    failed = [r for r in rows if r.get("error")]
    for r in failed:
        print(f"cell failed: {r['config']} {r['mode']} p={r['exponent']:g} "
              f"{r['triangles']} triangles: {r['error']}", file=stream)
    for claim, v in summary["sanity"].items():
        print(f"{'ok  ' if v['ok'] else 'NOT '} {claim}" + (f": {v['detail']}"
                                                          if v["detail"] else ""), file=stream)
    for note in summary["notes"]:
        print(f"note: {note}", file=stream)
    print(f"wrote {len(rows)} cells to {summary['out']} in {summary['wall_s']:.0f} s",
          file=stream)


def main(argv=None):
    """Entry of ``blender-phong bench``; returns the exit code (2: bad input or failed run)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--"]:  # `blender-phong bench -- --quick`: the verb passes the rest on
        argv = argv[1:]
    try:
        plan = make_plan(argv)
        rows, summary = replot(plan) if plan.replot else run(plan)
        summary["out"] = str(plan.out)
        write_outputs(plan, rows, summary)
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else 0
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except (BenchError, OSError, MemoryError) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        print(f"{PROG}: error: {text}", file=sys.stderr)
        return 2
    print_summary(rows, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
