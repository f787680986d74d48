"""Peak memory of the evaluator's command-line verbs, by image size
(docs/performance.md#memory-by-image-size-the-verbs-band-by-band).

For each size, the ``modes`` demo scene (three low-poly spheres, no Blender) is written as a
study folder (scene.json + scene.npz, and render.exr: the evaluator's own image, so compare and
verify PASS), then each verb runs as its own child process of the console script and its peak
resident memory is that child's ``ru_maxrss`` (``os.wait4``):

- ``demo modes -o DIR --resolution W H`` (evaluate, write NAME.png and NAME.exr),
- ``evaluate scene.json -o ref.exr``,
- ``compare render.exr scene.json --report DIR``,
- ``verify DIR`` (its report folder always holds the pictures).

Each child runs under an address-space limit (``--limit`` GiB, RLIMIT_AS) so that a verb that
needs more ends with its one line instead of pressing on a shared machine's memory: such a row
says "over the limit".

    .venv311/bin/python benchmarks/memory_peak.py                    # 320x240 ... 10000x10000
    .venv311/bin/python benchmarks/memory_peak.py --sizes 320x240 1920x1080
    .venv311/bin/python benchmarks/memory_peak.py --sizes 3840x2160 --triangles 1000000 \
        --verbs evaluate verify verify-exr

``--triangles N``: instead of the demo, the smooth UV sphere of about N triangles with 4 lights
(``bench_evaluator.sphere_scene``, Phong mode). ``verify-exr`` is ``verify --reference-exr``.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SIZES = ("320x240", "1920x1080", "4096x4096", "10000x10000")
VERBS = ("demo", "evaluate", "compare", "verify")
#: Verbs ``--verbs`` may name besides: verify writing the float reference EXR too.
EXTRA_VERBS = ("verify-exr",)


def console():
    """The installed console script beside this Python."""
    path = Path(sys.executable).with_name("blender-phong")
    return str(path) if path.exists() else shutil.which("blender-phong")


def run(argv, limit_bytes):
    """(exit code, peak RSS in bytes, seconds, last stderr line) of one child."""
    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            preexec_fn=cap, text=True)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    seconds = time.perf_counter() - start
    lines = [line for line in err.splitlines() if line.strip() and "\r" not in line]
    return proc.returncode, usage.ru_maxrss * 1024, seconds, (lines[-1] if lines else "")


def study_folder(root, w, h, triangles=None):
    """root/study: scene.json, scene.npz (render.exr: the evaluate verb's) of the modes demo
    at w x h, or of the 4-light sphere of about ``triangles`` triangles."""
    from blender_phong import demo

    folder = root / "study"
    folder.mkdir(parents=True)
    if triangles:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from bench_evaluator import sphere_scene

        sphere_scene(triangles, w, h, 4, "phong").save(folder / "scene.json")
    else:
        demo.build("modes", (w, h)).save(folder / "scene.json")
    return folder


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", nargs="+", default=list(SIZES), metavar="WxH")
    p.add_argument("--triangles", type=int, metavar="N",
                   help="the 4-light sphere of about N triangles instead of the modes demo")
    p.add_argument("--verbs", nargs="+", default=list(VERBS), choices=VERBS + EXTRA_VERBS)
    p.add_argument("--limit", type=float, default=12.0, metavar="GiB",
                   help="address-space limit of each child (default 12 GiB)")
    args = p.parse_args(argv)
    limit = int(args.limit * 2**30)
    exe = console()
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    with open("/proc/meminfo") as f:
        total = int(f.readline().split()[1]) / 2**20
    print(f"nproc {os.cpu_count()}, RAM {total:.1f} GiB, Python {platform.python_version()}, "
          f"threads {os.environ.get('PHONG_STUDY_THREADS', 'default')}, "
          f"accel {os.environ.get('PHONG_STUDY_ACCEL', 'auto')}, child limit {args.limit:g} GiB")
    print(f"{'size':>12} {'verb':>9} {'exit':>4} {'peak':>9} {'time':>8}")
    for size in args.sizes:
        w, h = (int(v) for v in size.lower().split("x"))
        root = Path(tempfile.mkdtemp(prefix="phong-mem-"))
        try:
            folder = study_folder(root, w, h, args.triangles)
            commands = {
                "demo": [exe, "--no-progress", "demo", "modes", "-o", str(root / "demo"),
                         "--resolution", str(w), str(h)],
                "evaluate": [exe, "--no-progress", "evaluate", str(folder / "scene.json"), "-o",
                             str(folder / "render.exr")],
                "compare": [exe, "--no-progress", "compare", str(folder / "render.exr"),
                            str(folder / "scene.json"), "--report", str(root / "report")],
                "verify": [exe, "--no-progress", "verify", str(folder)],
                "verify-exr": [exe, "--no-progress", "verify", str(folder), "--reference-exr"],
            }
            if args.triangles:
                print(f"scene: the 4-light sphere of about {args.triangles} triangles")
            for verb in args.verbs:
                code, peak, seconds, line = run(commands[verb], limit)
                note = "" if code in (0, 1) else f"  ({line[:110]})"
                print(f"{size:>12} {verb:>9} {code:>4} {peak / 2**20:>6.0f} MB {seconds:>6.1f} s"
                      f"{note}", flush=True)
                if verb == "evaluate" and code != 0:
                    print(f"{size:>12}   (no render.exr: compare and verify not run)")
                    break
        finally:
            shutil.rmtree(root, ignore_errors=True)
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
