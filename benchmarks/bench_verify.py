"""Verify against the study render it judges, in one run: the render's own time, the Verify
button from the click to the verdict stored (render excluded), and ``blender-phong verify`` of
the same study folder, on the demo sphere and on a 100k-triangle sphere with 4 lights.

    python benchmarks/bench_verify.py [--size 1920x1080] [--rounds 4] [--plot PNG] [--before DIR]

One bpy process (the tests' bpy wheel, as Blender runs the add-on) builds each scene, applies
the study and clicks Verify (``bpy.ops.phong.verify()``: the study render, then the evaluator
in Verify's own child process, as a click does) ``--rounds`` times; after each click the CLI
verifies the folder that click rendered (``python -m blender_phong.cli verify DIR``, a whole
process: Python's start and the imports included). Per round:

- *render*: the study render as the button reports it (the scene files' export, Blender's
  render, the settings put back: ``render_time`` of Last Result), Blender's render alone
  (``render_seconds`` of render.json), and *Render Study alone*: the same study render just
  before, by the Render Study button, with no evaluator child importing beside it (Verify
  starts its child before its render); the goal counts against the larger of the two;
- *button*: the operator's whole time minus its render: the evaluator's start check (the first
  click only), moving the render into place, Verify's child (start, imports, read, evaluate,
  compare, the report's files), reading its verdict and storing it in Last Result;
- *CLI*: the ``verify`` process, start to exit;
- with ``--before DIR``, *CLI before*: the same of an older ``blender_phong`` (a folder holding
  that package: ``git archive REV blender_phong | tar -x -C DIR``), whose verdict line must be
  the same.

The first round warms Cycles and the evaluator's caches and is printed apart; the ratios are
each round's own (render and Verify close in time, so a change in the machine's load falls on
both), the median over the other rounds, and the best against the best.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

#: Runs in the bpy process: argv = OUT_DIR W H ROUNDS SCENE.json (the 100k sphere) [BEFORE].
BUTTON = r"""
import json, os, subprocess, sys, time
import bpy
import phong_study
from phong_study import headless, preflight, scene_import, study, verify
from blender_phong.scene import Scene

out, w, h, rounds, sphere_json = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), \
    int(sys.argv[4]), sys.argv[5]
before = sys.argv[6] if len(sys.argv) > 6 else None


def demo():
    return headless.build_demo_sphere()


def sphere_100k():
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene_import.import_scene(Scene.load(sphere_json), scene, "NODES")
    return scene


def cli_verify(folder, report, code=None):
    env = verify.child_env()
    if code is not None:  # an older blender_phong first on the path (and not the cwd's)
        env["PYTHONPATH"] = os.pathsep.join([code, env.get("PYTHONPATH", "")])
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "blender_phong.cli", "verify", folder,
                           "--report", report], capture_output=True, text=True,
                          env=env, timeout=1800, cwd=out)
    seconds = time.perf_counter() - t
    if proc.returncode not in (0, 1):
        raise SystemExit(f"blender-phong verify {folder} failed: {proc.stderr[-2000:]}")
    return seconds, proc.stdout.splitlines()[0]


registered = False
for name, build in (("demo sphere", demo), ("sphere 100k, 4 lights", sphere_100k)):
    scene = build()
    if not registered:
        phong_study.register()
        registered = True
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.resolution_percentage = 100
    if name == "demo sphere":
        study.apply_study(preflight.rendered_meshes(scene), scene,
                          {"shading_mode": "PHONG", "backend": "NODES"})
    s = scene.phong_study
    s.output_dir = os.path.join(out, name.split()[0] + ("-100k" if "100k" in name else ""))
    s.engine = "CYCLES"
    triangles = 0
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for ob in preflight.rendered_meshes(scene):
        mesh = ob.evaluated_get(depsgraph).to_mesh()
        mesh.calc_loop_triangles()
        triangles += len(mesh.loop_triangles)
        ob.evaluated_get(depsgraph).to_mesh_clear()
    row = {"scene": name, "triangles": triangles, "lights": sum(
        ob.type == "LIGHT" for ob in scene.objects), "rounds": []}
    for k in range(rounds):
        # the same study render with no evaluator child importing beside it (Render Study)
        if bpy.ops.phong.render_study() != {"FINISHED"}:
            raise SystemExit(f"Render Study on {name} failed")
        alone = s.render_time
        t = time.perf_counter()
        result = bpy.ops.phong.verify()
        total = time.perf_counter() - t
        if result != {"FINISHED"}:
            raise SystemExit(f"Verify on {name}: {result}")
        folder = os.path.dirname(os.path.dirname(s.report_path))
        with open(os.path.join(folder, "render.json"), encoding="utf-8") as f:
            info = json.load(f)
        cli, line = cli_verify(folder, os.path.join(out, f"cli-report-{k}"))
        entry = {"button_total": total, "render_time": s.render_time, "render_alone": alone,
                 "render_seconds": info["render_seconds"], "button": total - s.render_time,
                 "cli": cli, "summary": s.summary, "cli_summary": line}
        if before:
            entry["before"], old = cli_verify(folder, os.path.join(out, f"old-report-{k}"),
                                              before)
            if old != line:
                raise SystemExit(f"the older verify says {old!r}, this one {line!r}")
        row["rounds"].append(entry)
    print("PHONG_BENCH " + json.dumps(row), flush=True)
headless.finish(0)
"""


def sphere_scene_file(folder, width, height):
    """The 100k-triangle smooth sphere with 4 lights (bench_evaluator's scene), Phong mode."""
    from bench_evaluator import sphere_scene

    path = Path(folder) / "sphere-100k" / "scene.json"
    sphere_scene(100_000, width, height, 4, "phong").save(path)
    return path


def machine():
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"nproc {os.cpu_count()}, CPU {cpu}, Python {platform.python_version()}"


def uptime():
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def ratios(rounds, key, against):
    return [r[key] / r[against] for r in rounds]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--rounds", type=int, default=4, help="clicks per scene (the first warms)")
    ap.add_argument("--plot", metavar="PNG", help="write a bar chart of the ratios")
    ap.add_argument("--before", metavar="DIR", help="also time, in each round, the CLI verify "
                    "of an older blender_phong in DIR (git archive REV blender_phong | tar -x "
                    "-C DIR), which must print the same verdict line")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    from phong_cli import blender_runner

    print(machine())
    print("before:", uptime(), flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        sphere = sphere_scene_file(tmp, w, h)
        script = Path(tmp) / "button.py"
        script.write_text(BUTTON, encoding="utf-8")
        extra = [str(Path(args.before).resolve())] if args.before else []
        proc = blender_runner.run_script(script, [tmp, str(w), str(h), str(args.rounds),
                                                  str(sphere)] + extra, capture=True,
                                         timeout=3600)
        for line in proc.stdout.splitlines():
            if line.startswith("PHONG_BENCH "):
                rows.append(json.loads(line.split(" ", 1)[1]))
        if proc.returncode != 0 or len(rows) != 2:
            raise SystemExit(f"the bpy run failed (exit {proc.returncode}):\n"
                             f"{proc.stderr[-3000:]}")
    print("after: ", uptime())
    load = uptime().split("load average:")[-1].strip()
    for row in rows:
        first, rest = row["rounds"][0], row["rounds"][1:] or row["rounds"]
        print(f"-- {w}x{h} {row['scene']}: {row['triangles']} triangles, {row['lights']} "
              f"lights; {rest[0]['summary']}")
        print(f"   round 1 (warm-up): render {first['render_time']:.2f} s (Blender's "
              f"{first['render_seconds']:.2f} s), button {first['button']:.2f} s, CLI "
              f"{first['cli']:.2f} s")
        for k, r in enumerate(rest, 2):
            print(f"   round {k}: render {r['render_time']:.2f} s (Blender's "
                  f"{r['render_seconds']:.2f} s; Render Study alone {r['render_alone']:.2f} "
                  f"s), button {r['button']:.2f} s = "
                  f"{r['button'] / r['render_time']:.2f} x, CLI {r['cli']:.2f} s = "
                  f"{r['cli'] / r['render_time']:.2f} x" + (
                      f", before: CLI {r['before']:.2f} s = {r['before'] / r['render_time']:.2f} x"
                      if "before" in r else ""))
        beside = statistics.median(ratios(rest, "render_time", "render_alone"))
        print(f"   the render with Verify's child importing beside it / Render Study alone: "
              f"{beside:.2f} (median of the rounds' own)")
        keys = (("button", "button"), ("cli", "CLI")) + ((("before", "CLI before"),)
                                                          if "before" in rest[0] else ())
        for key, label in keys:
            paired = statistics.median(ratios(rest, key, "render_time"))
            best = min(r[key] for r in rest) / min(r["render_time"] for r in rest)
            alone = statistics.median(ratios(rest, key, "render_seconds"))
            study = statistics.median(ratios(rest, key, "render_alone"))
            row[f"{key}_ratio"] = paired
            print(f"   {label}: Verify / render = {paired:.2f} (median of the rounds' own), "
                  f"{best:.2f} (best against best), {alone:.2f} against Blender's render "
                  f"alone, {study:.2f} against Render Study alone; goal <= 1: "
                  f"{'meets' if max(paired, study) <= 1 else 'misses'}")
    if args.plot:
        plot(args.plot, rows, f"{w}x{h}, {machine()}, load {load}")
    return 0


def plot(path, rows, caption):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 3.6), dpi=110)
    names = [f"{r['scene']}\n({r['triangles']} triangles)" for r in rows]
    x = range(len(rows))
    series = [("button", "Verify button (render excluded)", "#3b75af"),
              ("cli", "blender-phong verify", "#ef8636")]
    if "before_ratio" in rows[0]:
        series.append(("before", "blender-phong verify before (--before)", "#9a9a9a"))
    width = 0.8 / len(series)
    for i, (key, label, colour) in enumerate(series):
        values = [r[f"{key}_ratio"] for r in rows]
        bars = ax.bar([p + (i - (len(series) - 1) / 2) * width for p in x], values, width,
                      label=label, color=colour)
        ax.bar_label(bars, fmt="%.2f", padding=2)
    ax.axhline(1.0, color="black", lw=1, ls="--")
    ax.text(len(rows) - 0.5, 1.02, "goal: the render's own time", ha="right", va="bottom",
            fontsize=8)
    ax.set_xticks(list(x), names)
    ax.set_ylabel("Verify / study render")
    ax.set_ylim(0, max(1.3, max(r[f"{k}_ratio"] for r in rows for k, _, _ in series) * 1.45))
    ax.legend(loc="upper center", fontsize=8, ncol=len(series))
    ax.set_title(caption, fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
