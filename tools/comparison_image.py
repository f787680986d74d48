"""Make the README's comparison image, and the GUI screenshots of the docs, by a real click.

    python tools/comparison_image.py docs/img/comparison.png [--screenshots docs/img/gui]

Runs the real-Blender GUI session of the test suite (tests/real_blender/gui_session.py) in the
real Blender (the chroot of ``.ci/real-blender``, or ``$PHONG_REAL_BLENDER``): the triptych demo's
study opened in Blender on a virtual screen, the Phong tab opened and used with real clicks,
**Render Comparison** clicked. The image that click wrote is copied to the given path; with
``--screenshots`` the session's true screenshots are copied too.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tools.real_blender import RealBlenderError, with_extension  # noqa: E402

#: The session's screenshots that the docs show, and their names there.
DOC_SHOTS = {
    "02-phong-tab.png": "phong-tab.png",
    "03-material-tab.png": "material-tab.png",
    "04-tooltip.png": "tooltip.png",
    "05-material-phong.png": "material-preview.png",
    "05-rendered-phong.png": "rendered-view.png",
    "06-comparison-progress.png": "comparison-progress.png",
    "07-verify-done.png": "verify-result.png",
}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python tools/comparison_image.py",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("output", type=Path, help="where the comparison PNG goes")
    p.add_argument("--screenshots", type=Path, help="copy the GUI screenshots here too")
    p.add_argument("--resolution", nargs=2, type=int, default=(400, 400), metavar=("W", "H"))
    args = p.parse_args(argv)
    try:
        with with_extension() as (rb, env):
            return _click(rb, env, args)
    except RealBlenderError as exc:
        print(f"comparison_image: {exc}", file=sys.stderr)
        return 2


def _click(rb, env, args):
    """Make the demo study, click Render Comparison in the GUI session, copy what it wrote."""
    demo = rb.work / "study"
    w, h = map(str, args.resolution)
    made = rb.run([rb.blender, "--background", "--python",
                   rb.path(rb.work / "project" / "demo_scenes" / "triptych.py"), "--",
                   "--out", rb.path(demo), "--resolution", w, h], env=env, timeout=900)
    if made.returncode != 0:
        sys.stderr.write(made.stderr[-3000:])
        return 1
    out = rb.work / "gui"
    session = rb.path(rb.work / "project" / "tests" / "real_blender" / "gui_session.py")
    rb.gui([rb.blender, rb.path(demo / "triptych.blend"), "--python", session, "--",
            rb.path(out)], env=env, timeout=1800)
    result = json.loads((out / "result.json").read_text())
    if result["problems"]:
        print("comparison_image: the GUI session stopped: " + result["problems"][0],
              file=sys.stderr)
        return 1
    comparison = rb.host(result["last_result"]["comparison"])
    args.output.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(comparison, args.output)
    print(f"wrote {args.output} (clicked Render Comparison in Blender "
          f"{result['blender']})")
    if args.screenshots:
        args.screenshots.mkdir(parents=True, exist_ok=True)
        for shot, name in DOC_SHOTS.items():
            if (out / shot).is_file():
                shutil.copy(out / shot, args.screenshots / name)
                print(f"wrote {args.screenshots / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
