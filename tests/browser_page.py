"""Opening a report page in a real browser: Debian's Chromium driven by Playwright's Python
package (its own browser download is impossible here: /work/shared/browser.md).

``open_page(path)`` is a context manager yielding (page, problems): ``problems`` collects
console errors, page errors and failed requests as they happen.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path

#: Where Debian's package puts Chromium (``apt-get install chromium``; .ci/run installs it).
CHROMIUM = os.environ.get("PHONG_STUDY_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]


def missing():
    """None when the browser test can run, else why not (one line)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is not installed (it is in the test extra)"
    if not (Path(CHROMIUM).is_file() or shutil.which(CHROMIUM)):
        return f"no Chromium at {CHROMIUM} (apt-get install -y chromium)"
    return None


@contextlib.contextmanager
def open_page(path, *, width=1500, height=1000):
    from playwright.sync_api import sync_playwright

    problems = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": width, "height": height},
                                    device_scale_factor=1)
            page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}")
                    if m.type in ("error", "warning") else None)
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            page.on("requestfailed", lambda r: problems.append(
                f"request failed: {r.url} ({r.failure})"))
            page.goto(Path(path).resolve().as_uri())
            page.wait_for_load_state("load")
            yield page, problems
        finally:
            browser.close()
