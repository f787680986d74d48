"""The class report: ``blender-phong grade HANDOUT SUBMISSIONS/ -o REPORT/``.

A made-up class (tests/class_submissions.py: correct images, catalogued mistakes, a file that
is no image, a folder with two images) is graded; the gradebook files are checked against what
each student handed in, and the page is opened in headless Chromium (Debian's, driven by
Playwright): no console error, every image shown, the swipe moves, a click on a pixel shows that
pixel's trace with explain_pixel's values.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from browser_page import missing, open_page
from class_submissions import DIAGNOSIS, make_class
from console import console_script

from blender_phong import class_folder, class_report, flip_error, imageio
from blender_phong.evaluate import evaluate
from blender_phong.handout import load_handout

SIZE = (160, 120)


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    root = tmp_path_factory.mktemp("class")
    handout, subs, what = make_class(root, n=10, size=SIZE)
    out = root / "report"
    proc = grade_cli(str(handout), str(subs), "-o", str(out))
    return handout, subs, what, out, proc


def _api():
    return class_report._api()


def grade_cli(*args):
    """``blender-phong grade ARGS`` in a child process, as a user runs it."""
    return subprocess.run([console_script(), "grade", *args], capture_output=True, text=True,
                          timeout=600)


# ---------------------------------------------------------------------------------------------
# the gradebook


def test_every_submission_is_a_row_with_its_verdict(graded):
    handout, subs, what, out, proc = graded
    assert proc.returncode == 1, proc.stderr  # some fail: the class's verdict is FAIL
    doc = json.loads((out / "grades.json").read_text())
    rows = {r["student"]: r for r in doc["students"]}
    assert set(rows) == set(what)
    for student, kind in what.items():
        r = rows[student]
        if kind in ("exr", "png"):
            assert r["verdict"] == "PASS" and r["diagnosis"] is None, r
        elif kind in ("unreadable", "two images", "wrong size"):
            assert r["verdict"] == "INVALID" and r["summary"], r
        else:
            assert (r["verdict"], r["diagnosis"], r["diagnosis_matches"]) == \
                ("FAIL", DIAGNOSIS[kind], True), r
    assert "not a PNG" in rows["zoe"]["summary"] or "cannot read" in rows["zoe"]["summary"]
    assert "2 images" in rows["yann"]["summary"] and "render.*" in rows["yann"]["summary"]
    w, h = SIZE
    assert f"{w // 2}x{h // 2}" in rows["xavier"]["summary"], rows["xavier"]
    assert doc["ignored"] == ["README.txt"]
    # failures first, then the invalid, then the passes
    order = [class_report.VERDICT_ORDER[r["verdict"]] for r in doc["students"]]
    assert order == sorted(order)
    with open(out / "grades.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [t["student"] for t in table] == [r["student"] for r in doc["students"]]
    assert list(table[0]) == list(class_report.CSV_COLUMNS)


def test_gradebook_figures_are_the_graders(graded):
    """Each row's verdict, largest error and share are grade_image's own for that file."""
    handout, subs, what, out, proc = graded
    load, grade_image, _ = _api()
    h = load_handout(handout)
    doc = json.loads((out / "grades.json").read_text())
    for r in doc["students"]:
        if r["verdict"] == "INVALID":
            continue
        g = grade_image(h, r["file"])
        assert (r["verdict"], r["max_abs"]) == (g.verdict, pytest.approx(float(g.max_abs)))
        assert r["within_share"] == pytest.approx(float(g.within_share))
        assert r["failing_pixels"] == int(np.count_nonzero(g.failing))
        assert r["diagnosis"] == (None if g.diagnosis is None else g.diagnosis.name)


def test_a_report_folder_is_replaced_whole_and_nothing_left_over(graded, tmp_path):
    handout, subs, what, out, proc = graded
    again = tmp_path / "again"
    (again / "students" / "gone").mkdir(parents=True)
    (again / "students" / "gone" / "image.png").write_bytes(b"old")
    (again / "mine.txt").write_text("the instructor's own file")
    proc = grade_cli(str(handout), str(subs), "-o", str(again), "--no-flip")
    assert proc.returncode == 1, proc.stderr
    assert not (again / "students" / "gone").exists()  # the old report's students went
    assert (again / "mine.txt").read_text() == "the instructor's own file"
    assert not [p for p in again.iterdir() if p.name.startswith(".phong-report-partial")]
    doc = json.loads((again / "grades.json").read_text())
    assert doc["flip"]["available"] is False and all(r["flip"] is None for r in doc["students"])


@pytest.mark.parametrize("case", ["no -o", "no folder", "inside", "bad handout", "empty",
                                  "one image with -o"])
def test_refusals_are_one_line_and_write_nothing(graded, tmp_path, case):
    handout, subs, what, out, proc = graded
    args = {"no -o": [str(handout), str(subs)],
            "no folder": [str(handout), str(tmp_path / "nothing"), "-o", str(tmp_path / "r")],
            "inside": [str(handout), str(subs), "-o", str(subs / "report")],
            "bad handout": [str(tmp_path), str(subs), "-o", str(tmp_path / "r")],
            "empty": [str(handout), str(tmp_path / "empty"), "-o", str(tmp_path / "r")],
            "one image with -o": [str(handout), str(next(subs.glob("*.exr"))), "-o",
                                  str(tmp_path / "r")]}[case]
    if case == "empty":
        (tmp_path / "empty").mkdir()
        (tmp_path / "empty" / "README.txt").write_text("nothing handed in yet")
    if case == "no folder":
        (tmp_path / "nothing").mkdir()
        (tmp_path / "nothing").rmdir()
    before = sorted(p.name for p in subs.iterdir())
    proc = grade_cli(*args)
    assert proc.returncode == 2, proc.stdout
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("blender-phong: error: ")
    assert "Traceback" not in proc.stderr
    assert sorted(p.name for p in subs.iterdir()) == before
    assert not (tmp_path / "r").exists()


def test_submission_folder_rules(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.png").write_bytes(b"")
    (tmp_path / "b" / "deep").mkdir(parents=True)
    (tmp_path / "b" / "deep" / "render.exr").write_bytes(b"")
    (tmp_path / "b" / "other.png").write_bytes(b"")
    (tmp_path / "b" / "encoding.txt").write_text("linear\n")
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "notes.md").write_text("")
    (tmp_path / "d.png").write_bytes(b"")
    (tmp_path / "d.exr").write_bytes(b"")
    (tmp_path / ".DS_Store").write_bytes(b"")
    (tmp_path / "__MACOSX").mkdir()
    (tmp_path / "notes.pdf").write_bytes(b"")
    subs, ignored = class_folder.find(tmp_path)
    got = {s.student: s for s in subs}
    assert sorted(got) == ["a", "b", "c", "d.exr", "d.png"]
    assert got["a"].image.name == "x.png" and got["a"].problem is None
    assert got["b"].image.name == "render.exr" and got["b"].encoding == "linear"
    assert got["c"].image is None and "no image" in got["c"].problem
    assert ignored == ["notes.pdf"]


def test_a_folder_of_more_than_a_class_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(class_folder, "MAX_SUBMISSIONS", 3)
    for i in range(4):
        (tmp_path / f"s{i}.png").write_bytes(b"")
    with pytest.raises(OSError, match="more than 3 entries"):
        class_folder.find(tmp_path)


# ---------------------------------------------------------------------------------------------
# the pieces


def test_flip_crop_equals_the_whole_image():
    """mean_flip evaluates only the box around the differing pixels: the same mean as FLIP of
    the whole image (a second method: the package on the full pictures)."""
    if flip_error.available() is not None:
        pytest.skip(flip_error.available())
    import flip_evaluator as flip

    rng = np.random.default_rng(3)
    ref = rng.integers(0, 256, (90, 130, 3), dtype=np.uint8)
    test = ref.copy()
    test[40:52, 60:75] //= 2
    test[5, 3] = 0  # near a corner: the box is clipped to the image
    _, whole, _ = flip.evaluate((ref / 255).astype(np.float32), (test / 255).astype(np.float32),
                                "LDR", applyMagma=False,
                                parameters={"ppd": flip_error.PIXELS_PER_DEGREE})
    assert flip_error.mean_flip(ref, test) == pytest.approx(whole, rel=1e-5)
    assert flip_error.mean_flip(ref, ref) == 0.0


def test_display_pictures():
    """Linear values through imageio's sRGB curve, display values as they are, both to the
    8-bit picture write_png makes (so a correct sRGB PNG is the reference's picture exactly)."""
    x = np.linspace(-0.1, 1.1, 300_000).reshape(-1, 1, 3)
    assert (class_report.display_srgb(x, "linear-float") ==
            np.round(imageio.srgb_encode(x) * 255).astype(np.uint8)).all()
    assert (class_report.display_srgb(x, "srgb-8bit") ==
            np.round(np.clip(x, 0, 1) * 255).astype(np.uint8)).all()
    assert class_report.display_srgb(np.full((1, 1, 3), np.nan), "linear-8bit").max() == 0


def test_grid_stays_within_its_budget():
    for w, h in ((1, 1), (64, 48), (640, 480), (1920, 1080), (7, 3000)):
        step, pts = class_report.grid_pixels(w, h)
        assert 0 < len(pts) <= class_report.GRID_TRACES
        assert all(0 <= x < w and 0 <= y < h for x, y in pts)


def test_failing_pixels_to_trace_starts_with_the_worst():
    fail = np.zeros((10, 12), bool)
    err = np.zeros((10, 12))
    fail[2, 3] = fail[7, 1] = fail[9, 11] = True
    err[7, 1] = 5.0
    picks = class_report.failing_pixels_to_trace(fail, err, n=2)
    assert picks[0] == (1, 7) and len(picks) == 2 and all(fail[y, x] for x, y in picks)


# ---------------------------------------------------------------------------------------------
# the page in a real browser


@pytest.fixture(scope="module")
def browser_ready():
    why = missing()
    if why is not None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"the class report's browser test cannot run in CI: {why}")
        pytest.skip(why)


def _leaves(value, path):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, f"{path}.{k}")
    elif isinstance(value, list) and not all(isinstance(x, (int, float)) and
                                             not isinstance(x, bool) for x in value):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{path}.{i}")
    else:
        yield path, value


def _close(shown, want):
    if isinstance(want, list):
        return isinstance(shown, list) and len(shown) == len(want) and \
            all(_close(a, b) for a, b in zip(shown, want))
    if isinstance(want, float):
        return shown is not None and math.isclose(shown, want, rel_tol=1e-12, abs_tol=1e-15)
    return shown == want


def _check_trace(page, want, prefix):
    leaves = dict(page.eval_on_selector_all(
        f"#trace [data-key^='{prefix}.']",
        "els => els.map(e => [e.dataset.key, [e.dataset.value, e.textContent]])"))
    expected = dict(_leaves(class_report._jsonable(want), prefix))
    assert expected, want
    assert set(expected) <= set(leaves), sorted(set(expected) - set(leaves))[:5]
    for key, value in expected.items():
        raw, text = leaves[key]
        assert _close(json.loads(raw), value), (key, raw, value)
        numbers = [float(t) for t in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", text)] \
            if isinstance(value, (float, list)) else []
        for n, v in zip(numbers, value if isinstance(value, list) else [value]):
            assert math.isclose(n, v, rel_tol=1e-5, abs_tol=1e-12), (key, text, value)


def _click_pixel(page, x, y, frame=".frame"):
    zoom = int(page.eval_on_selector("#zoom", "e => e.value"))
    page.click(f"#stage {frame} >> nth=0",
               position={"x": (x + 0.5) * zoom, "y": (y + 0.5) * zoom})
    page.wait_for_selector(f"#trace-title[data-x='{x}'][data-y='{y}'] ~ table.tree")
    assert page.query_selector("#trace .note") is None  # the clicked pixel itself, no snap


def test_page_in_chromium(graded, browser_ready, tmp_path):
    handout, subs, what, out, proc = graded
    _, grade_image, explain_pixel = _api()
    h = load_handout(handout)
    data = json.loads((out / "data.js").read_text().split("=", 1)[1].rstrip().rstrip(";"))
    with open_page(out / "index.html") as (page, problems):
        # the table, failures first, every thumbnail and the viewer's images shown
        rows = page.eval_on_selector_all("#grades tbody tr", "rs => rs.map(r => r.dataset.slug)")
        assert rows == [s["slug"] for s in data["students"]]
        page.wait_for_function("[...document.images].every(i => i.complete)")
        sizes = page.eval_on_selector_all("img", "is => is.map(i => [i.src, i.naturalWidth])")
        assert len(sizes) >= 2 * sum(s["image"] is not None for s in data["students"]) + 3
        assert all(w > 0 for _, w in sizes), [s for s in sizes if not s[1]]

        # a passing student: click a grid pixel on an object
        passing = next(s for s in data["students"] if s["verdict"] == "PASS")
        page.click(f"#grades tr[data-slug='{passing['slug']}']")
        page.wait_for_function(f"window.PHONG_TRACES && window.PHONG_TRACES['{passing['slug']}']")
        coverage = evaluate(h.scene).coverage
        grid = data["grid"]["points"]
        on_object = [p for p in grid if coverage[p[1], p[0]]]
        x, y = on_object[len(on_object) // 2]
        _click_pixel(page, x, y)
        _check_trace(page, explain_pixel(h, x, y), "trace")
        g = grade_image(h, passing["file"])
        _check_trace(page, {"got": g.got_display[y, x].tolist(),
                            "error": float(g.error[y, x])}, "submission")
        mine = explain_pixel(h, x, y, passing["file"])["image"]
        _check_trace(page, {"got": mine["got"], "matched": mine["matched"]}, "submission")
        # a click between grid pixels snaps to the nearest and says so
        _click_pixel(page, x, y)  # (again: stable)
        zoom = int(page.eval_on_selector("#zoom", "e => e.value"))
        page.click("#stage .frame >> nth=1", position={"x": (x + 1.5) * zoom,
                                                        "y": (y + 0.5) * zoom})
        page.wait_for_selector("#trace .note")
        assert f"x={x + 1} y={y}" in page.text_content("#trace .note")

        # a failing student: a failing pixel's full trace, with the image's side
        failing = next(s for s in data["students"] if s["verdict"] == "FAIL" and s["traced"])
        page.click(f"#grades tr[data-slug='{failing['slug']}']")
        page.wait_for_function(f"window.PHONG_TRACES && window.PHONG_TRACES['{failing['slug']}']")
        fx, fy = failing["traced"][0]
        _click_pixel(page, fx, fy)
        _check_trace(page, explain_pixel(h, fx, fy, failing["file"]), "trace")
        assert page.text_content("[data-key='submission.judged']") == "beyond tolerance"
        page.screenshot(path=str(tmp_path / "side.png"), full_page=True)

        # swipe: the submission's layer is clipped where the slider says
        page.click("[data-mode=swipe]")
        clip = "document.querySelector('.frame.swipe img[data-layer=image]').style.clipPath"
        assert page.evaluate(clip) == "inset(0px 50% 0px 0px)"
        page.fill("#swipe", "20")
        page.dispatch_event("#swipe", "input")
        assert page.evaluate(clip) == "inset(0px 80% 0px 0px)"
        left = page.evaluate("document.querySelector('.frame.swipe .divider').style.left")
        assert left == "20%"
        # flicker: the top layer's visibility alternates
        page.click("[data-mode=flicker]")
        vis = "document.querySelectorAll('.frame.stack img')[1].style.visibility"
        seen = {page.evaluate(vis)}
        page.wait_for_function(f"{vis} !== {json.dumps(page.evaluate(vis))}", timeout=3000)
        seen.add(page.evaluate(vis))
        assert seen == {"visible", "hidden"}
        # zoom: pixel-exact (each image pixel z × z screen pixels, no smoothing)
        page.select_option("#zoom", "8")
        box = page.eval_on_selector(".frame img", "i => [i.width, i.height, "
                                    "getComputedStyle(i).imageRendering]")
        assert box == [SIZE[0] * 8, SIZE[1] * 8, "pixelated"]
        assert problems == [], problems


def _js_value(path):
    """The value a data script assigns (``window.X = …;`` or ``window.X["k"] = …;``)."""
    text = path.read_text().strip().splitlines()[-1]
    return json.loads(text.split("=", 1)[1].strip().rstrip(";"))


def test_grid_matched_agrees_with_explain(graded):
    """At grid pixels the report names the matched candidate from the shared trace, without
    reading the image again: the same answer as explain_pixel against the image (the first
    implementation), at every grid pixel with a second candidate and at 20 others."""
    handout, subs, what, out, proc = graded
    _, _, explain_pixel = _api()
    h = load_handout(handout)
    data = _js_value(out / "data.js")
    shared = _js_value(out / "traces-handout.js")
    grid = data["grid"]["points"]
    with_candidates = [i for i, t in enumerate(shared) if t.get("candidates")]
    assert with_candidates  # the scene has edges on the grid: the check below means something
    picks = with_candidates + list(range(0, len(grid), max(1, len(grid) // 20)))
    checked = 0
    for s in data["students"]:
        if s["verdict"] == "INVALID":
            continue
        mine = _js_value(out / s["traces"])["grid"]
        for i in picks:
            x, y = grid[i]
            want = explain_pixel(h, x, y, s["file"])["image"]
            assert mine[i]["matched"] == want["matched"], (s["student"], x, y)
            assert mine[i]["got"] == pytest.approx(want["got"], abs=1e-7)
            checked += 1
    assert checked > 50


def test_an_interrupted_class_leaves_the_folder_as_it_was(tmp_path):
    """Ctrl-C while a class is graded: exit 2 with one line naming the signal, the new report
    folder is gone again, an existing one keeps exactly what it had (the report is written
    aside and moved in only when complete)."""
    import signal
    import time

    handout, subs, _ = make_class(tmp_path / "class", n=40, size=(320, 240), broken=False)
    for existed in (False, True):
        out = tmp_path / f"report-{existed}"
        if existed:
            out.mkdir()
            (out / "grades.csv").write_text("the last report\n")
        proc = subprocess.Popen([console_script(), "grade", str(handout), str(subs), "-o",
                                 str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        for _ in range(600):  # until it has started writing
            if out.is_dir() and any(p.name.startswith(".phong-report-partial")
                                    for p in out.iterdir()):
                break
            time.sleep(0.05)
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 2, err
        assert "stopped by SIGINT" in err and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1, err
        if existed:
            assert [p.name for p in out.iterdir()] == ["grades.csv"]
            assert (out / "grades.csv").read_text() == "the last report\n"
        else:
            assert not out.exists()


def test_gradebook_cells_never_run_as_formulas():
    assert class_report._cell("=HYPERLINK(\"x\")") == "'=HYPERLINK(\"x\")"
    assert class_report._cell("-1+2") == "'-1+2"
    assert class_report._cell("alice") == "alice" and class_report._cell(None) == ""
    assert class_report._cell(-0.5) == -0.5  # numbers are numbers


def test_without_flip_the_report_says_so(monkeypatch):
    monkeypatch.setitem(sys.modules, "flip_evaluator", None)  # import fails as if absent
    why = flip_error.available()
    assert why is not None and "flip-evaluator" in why and "report" in why
