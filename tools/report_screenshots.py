"""The class report's screenshots for the docs (docs/img/grading/), by real clicks in headless
Chromium (Debian's, driven by Playwright: tests/browser_page.py).

    python -m tools.report_screenshots            # writes docs/img/grading/report-*.png

Makes a small class (tests/class_submissions.py, the ``modes`` demo at 320×240, 8 students and
the two broken entries), grades it with ``blender-phong grade``, opens the report and shoots:
the table, a failing student side by side with a pixel's trace, the swipe, the 8× zoom.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

OUT = ROOT / "docs" / "img" / "grading"


def main():
    from browser_page import missing, open_page
    from class_submissions import make_class

    why = missing()
    if why is not None:
        print(f"report_screenshots: {why}", file=sys.stderr)
        return 2
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="report-shots-") as tmp:
        handout, subs, what = make_class(Path(tmp) / "class", n=8, size=(320, 240))
        report = Path(tmp) / "report"
        exe = Path(sys.executable).with_name("blender-phong")
        # relative paths, as an instructor types them: the page's lines name submissions/...
        proc = subprocess.run([str(exe), "grade", "handout", "submissions", "-o", "../report"],
                              capture_output=True, text=True, cwd=handout.parent)
        if proc.returncode not in (0, 1):
            print(proc.stderr, file=sys.stderr)
            return 2
        with open_page(report / "index.html", width=1280, height=900) as (page, problems):
            page.wait_for_function("[...document.images].every(i => i.complete)")
            page.locator("header, #grades").first.screenshot(path=str(OUT / "report-header.png"))
            page.locator("#grades").screenshot(path=str(OUT / "report-table.png"))
            # a failing student: side by side, a click on a failing pixel
            slug = "student02"  # the flipped image
            page.click(f"#grades tr[data-slug='{slug}']")
            page.wait_for_function(f"window.PHONG_TRACES && window.PHONG_TRACES['{slug}']")
            page.click("#stage .frame >> nth=1", position={"x": 150, "y": 110})
            page.wait_for_selector("#trace table.tree")
            page.locator("#viewer").screenshot(path=str(OUT / "report-viewer.png"))
            page.locator("#trace").screenshot(path=str(OUT / "report-trace.png"))
            page.click("[data-mode=swipe]")
            page.fill("#swipe", "40")
            page.dispatch_event("#swipe", "input")
            page.locator("#stage figure").screenshot(path=str(OUT / "report-swipe.png"))
            # pixel-exact zoom: 8 screen pixels per image pixel, at the middle sphere's edge
            page.select_option("#zoom", "8")
            page.fill("#swipe", "50")
            page.dispatch_event("#swipe", "input")
            page.click("#stage .frame >> nth=0", position={"x": 8 * 160 + 4, "y": 8 * 88 + 4})
            page.wait_for_selector("#trace table.tree")
            page.evaluate("document.querySelector('.frame .marker').scrollIntoView("
                          "{block: 'center', inline: 'center'})")
            page.locator("#stage").screenshot(path=str(OUT / "report-zoom.png"))
            if problems:
                print("report_screenshots: the page reported:", *problems, sep="\n  ",
                      file=sys.stderr)
                return 1
    for p in sorted(OUT.glob("report-*.png")):
        print(f"wrote {p.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
