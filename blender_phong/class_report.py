"""A class at once: ``blender-phong grade HANDOUT SUBMISSIONS/ -o REPORT/``.

Grades every submission in a folder (``class_folder``: one image file or one folder per student)
against one handout, evaluated once for the whole class, and writes REPORT/:

- ``index.html`` with ``report.css``, ``report.js`` (copied from ``report_page/``) and
  ``data.js``: the table (failures first) and a viewer per student (reference, image, heat-map;
  side by side, flicker, swipe; pixel-exact zoom) with the trace of a clicked pixel. Everything
  is in files loaded by ``<script src>`` and ``<img src>``, so the page works opened from
  ``file://`` (no fetch());
- ``grades.csv`` and ``grades.json`` for a gradebook;
- ``reference.png``, and per student ``students/SLUG/image.png`` (their image as a screen shows
  it) and ``heat.png`` (the error at every pixel, same size), ``traces.js``.

Traces (docs/grading.md, "The class report"): ``explain_pixel`` is the one implementation of a
pixel's trace. Its handout part (point, n, L, R or H, e, terms, candidates) does not depend on
the student, so it is computed once for the class at a grid of pixels (``traces-handout.js``);
each student adds their value, error and verdict at those pixels, and the full trace (with the
matched candidate) at up to :data:`FAILING_TRACES` of their failing pixels. A click shows the
nearest traced pixel and says so; any other pixel is one ``blender-phong explain`` away.

The verdict is the grader's (``grading.grade_image``); FLIP (``flip_error``) is shown beside it.
Exit: 0 when every submission passes, 1 when any fails or is invalid (the report is written
either way), 2 when the class cannot be graded (bad handout, no folder, report not writable).
"""

from __future__ import annotations

import csv
import datetime
import json
import math
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from . import class_folder, compare, flip_error, imageio

#: At most this many grid pixels get a shared trace (the grid's step grows with the image:
#: 23 px at 640×480); each costs one ``explain_pixel`` for the whole class.
GRID_TRACES = 600

#: Full traces (with the submission's value and matched candidate) per failing submission:
#: its worst pixel and others spread over its failing pixels in reading order.
FAILING_TRACES = 12

#: The page's own files, copied into every report.
PAGE_FILES = ("index.html", "report.css", "report.js")

VERDICT_ORDER = {"FAIL": 0, "INVALID": 1, "PASS": 2}


def _api():
    """(load_handout, grade_image, explain_pixel): the grader's, one home each."""
    from .explain import explain_pixel
    from .grading import grade_image
    from .handout import load_handout

    return load_handout, grade_image, explain_pixel


@dataclass
class Row:
    """One student's line of the report."""

    student: str
    slug: str
    source: str
    verdict: str
    summary: str
    diagnosis: str | None = None          # the catalogue's id (diagnosis.CATALOGUE)
    diagnosis_title: str | None = None    # its words, for people
    diagnosis_matches: bool | None = None  # every pixel matches it (else: the closest)
    diagnosis_line: str | None = None
    max_abs: float | None = None
    within_share: float | None = None
    object_pixels: int | None = None
    flip: float | None = None
    space: str | None = None
    tolerance: float | None = None
    failing_pixels: int | None = None
    file: str | None = None       # the image graded (a folder's is found inside it)
    seconds: float = 0.0
    traced: list = field(default_factory=list)

    def gradebook(self):
        return {"student": self.student, "verdict": self.verdict,
                "diagnosis": self.diagnosis, "diagnosis_matches": self.diagnosis_matches,
                "max_abs": self.max_abs,
                "within_share": self.within_share, "flip": self.flip,
                "failing_pixels": self.failing_pixels, "object_pixels": self.object_pixels,
                "space": self.space, "tolerance": self.tolerance,
                "summary": self.summary, "source": self.source, "file": self.file}


def _bad_submission_errors():
    """The errors that mean a submission cannot be graded (its row says why): bad image files
    and sizes (ValueError: ImageError, CompareError), unreadable files, out of memory."""
    return (ValueError, OSError, MemoryError)


def _one_line(exc):
    from .arguments import one_line

    return one_line(exc)


def display_srgb(image, space):
    """(H, W, 3) values in the judged ``space`` (grading.Grade.space) → (H, W, 3) uint8 sRGB
    display values, as a screen shows the file: sRGB files as they are, linear ones (float,
    or 8/16-bit declared linear) through ``imageio.srgb_encode``; NaN as 0, clipped to [0, 1].
    A correct 8-bit sRGB file gives the reference's picture exactly."""
    if str(space).lower().startswith("srgb"):  # "srgb-8bit", "srgb-16bit": display values
        arr = np.clip(np.nan_to_num(np.asarray(image, np.float64), nan=0.0), 0.0, 1.0)
    else:
        arr = imageio.srgb_encode(image)
    return np.round(arr * 255).astype(np.uint8)


def heat_image(error, failing, tol):
    """The per-pixel heat-map at the image's own size (so it lines up with the images): the
    error on compare's log scale around ``tol`` (viridis), red beyond it, magenta NaN/inf.
    (H, W, 3) uint8."""
    err = np.asarray(error, np.float64)
    finite = np.isfinite(err)
    rgb = compare.colormap(compare.error_scale(np.where(finite, err, 0.0), tol))
    rgb[np.asarray(failing, bool) & finite] = compare.FAILED_COLOUR
    rgb[~finite] = compare.NONFINITE_COLOUR
    return np.round(rgb * 255).astype(np.uint8)


def grid_pixels(width, height, budget=GRID_TRACES):
    """The traced grid: pixel centres every ``step`` pixels, at most ``budget`` of them.
    Returns (step, [(x, y), ...]) in reading order."""
    step = max(1, math.ceil(math.sqrt(width * height / budget)))
    while math.ceil(width / step) * math.ceil(height / step) > budget:
        step += 1
    xs = range(min(step // 2, width - 1), width, step)
    ys = range(min(step // 2, height - 1), height, step)
    return step, [(x, y) for y in ys for x in xs]


def failing_pixels_to_trace(failing, error, n=FAILING_TRACES):
    """Up to ``n`` failing pixels worth a full trace: the worst, then others spread evenly
    over the failing pixels in reading order. [(x, y), ...]"""
    flat = np.flatnonzero(np.asarray(failing, bool).reshape(-1))
    if not len(flat):
        return []
    w = failing.shape[1]
    err = np.asarray(error, np.float64).reshape(-1)[flat]
    worst = flat[int(np.argmax(np.where(np.isfinite(err), err, np.inf)))]
    picks = [worst]
    for i in np.linspace(0, len(flat) - 1, min(n, len(flat))).astype(np.int64):
        if len(picks) >= n:
            break
        if flat[i] not in picks:
            picks.append(flat[i])
    return [(int(p % w), int(p // w)) for p in picks]


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _diff(full, shared):
    """The keys of ``full`` whose values differ from ``shared``'s: a student's part of a trace."""
    return {k: v for k, v in full.items() if shared is None or shared.get(k) != v}


def _write_js(path, variable, value, key=None):
    """``window.VARIABLE = value;`` (or ``window.VARIABLE[key] = value;``): data a page opened
    from file:// can load with <script src>."""
    text = json.dumps(_jsonable(value), allow_nan=False, separators=(",", ":"))
    text = text.replace("</", "<\\/")  # a student's name never closes the script
    if key is None:
        body = f"window.{variable} = {text};\n"
    else:
        body = (f"window.{variable} = window.{variable} || {{}};\n"
                f"window.{variable}[{json.dumps(key)}] = {text};\n")
    Path(path).write_text(body, encoding="utf-8")


def _unique_slugs(subs):
    seen = set()
    for s in subs:
        slug, n = s.slug, 2
        while slug.lower() in seen:
            slug, n = f"{s.slug}-{n}", n + 1
        seen.add(slug.lower())
        s.report_slug = slug


@dataclass
class ClassReport:
    rows: list
    folder: Path
    seconds: float
    timings: dict

    @property
    def exit_code(self):
        return 0 if self.rows and all(r.verdict == "PASS" for r in self.rows) else 1

    def counts(self):
        out = {"PASS": 0, "FAIL": 0, "INVALID": 0}
        for r in self.rows:
            out[r.verdict] = out.get(r.verdict, 0) + 1
        return out


def workers():
    """Submissions graded at once: ``$PHONG_STUDY_THREADS`` or one per core, at most 4 (each
    holds one grade's images in memory: about 40 MB at 640×480)."""
    from .evaluate import threads

    return max(1, min(threads(), 4))


def grade_class(handout_path, submissions_dir, out_dir, *, encoding=None, progress=None,
                use_flip=True, diagnose=True):
    """Grade every submission in ``submissions_dir`` against the handout at ``handout_path``
    (a path, or a loaded handout) and write the report folder ``out_dir`` (made by the caller).
    Returns :class:`ClassReport`.

    The handout is evaluated once; its traces at the grid are made once; then each submission
    is graded, drawn and traced, and its arrays dropped (:func:`workers` at a time), so memory
    does not grow with the class. A submission that cannot be graded is a row with its reason;
    a handout that cannot be read raises (the caller's exit 2).
    """
    from concurrent.futures import ThreadPoolExecutor

    from .submission import evaluation_of

    load_handout, grade_image, explain_pixel = _api()
    start = time.perf_counter()
    out_dir = Path(out_dir)
    if isinstance(handout_path, (str, Path)):
        handout = load_handout(handout_path)
    else:
        handout, handout_path = handout_path, handout_path.folder
    subs, ignored = class_folder.find(submissions_dir)
    _unique_slugs(subs)
    flip_missing = flip_error.available() if use_flip else "FLIP not computed (--no-flip)"
    if progress is not None:
        progress(0, len(subs) + 1, stage="the handout")

    t0 = time.perf_counter()
    ev = evaluation_of(handout)  # once, before the workers share it
    width, height = handout.width, handout.height
    reference_srgb = display_srgb(ev.image, "linear-float")
    imageio.write_png(out_dir / "reference.png", reference_srgb)
    step, grid = grid_pixels(width, height)
    shared = [_jsonable(explain_pixel(handout, x, y)) for x, y in grid]
    _write_js(out_dir / "traces-handout.js", "PHONG_TRACES_SHARED", shared)
    timings = {"handout": time.perf_counter() - t0, **{f"{stage}{kind}": 0.0 for stage in (
        "grade", "images", "flip", "traces") for kind in ("", "_cpu")}}
    context = _Context(handout, grade_image, explain_pixel, out_dir, encoding, diagnose,
                       None if flip_missing else reference_srgb, grid, dict(zip(grid, shared)),
                       timings)

    rows = []
    pool = ThreadPoolExecutor(workers())
    try:
        for i, row in enumerate(pool.map(context.grade, subs)):
            rows.append(row)
            if progress is not None:
                progress(i + 2, len(subs) + 1, stage=row.student)
    except BaseException:
        # interrupted (Ctrl-C) or failed: the submissions not started are not graded at all
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()

    rows.sort(key=lambda r: (VERDICT_ORDER.get(r.verdict, 1), r.student.lower()))
    seconds = time.perf_counter() - start
    report = ClassReport(rows, out_dir, seconds, timings)
    meta = {
        "title": f"Grades: {Path(handout_path).name}",
        "handout": str(handout_path), "submissions": str(submissions_dir),
        "generated": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "width": width, "height": height, "counts": report.counts(),
        "ignored": ignored, "seconds": round(seconds, 2),
        "flip": {"available": flip_missing is None, "note": flip_missing,
                 "ppd": flip_error.PIXELS_PER_DEGREE},
        "grid": {"step": step, "points": grid},
        "failing_traces": FAILING_TRACES,
        "reference": "reference.png",
        "timings": {k: round(v, 2) for k, v in timings.items()},
    }
    _write_gradebook(out_dir, rows, meta)
    _write_js(out_dir / "data.js", "PHONG_REPORT",
              {**meta, "students": [_page_row(r) for r in rows]})
    page = resources.files("blender_phong") / "report_page"
    for name in PAGE_FILES:
        with resources.as_file(page / name) as src:
            shutil.copyfile(src, out_dir / name)
    return report


def _now():
    return time.perf_counter(), time.thread_time()


@dataclass
class _Context:
    """What grading one submission needs; :meth:`grade` runs on the worker threads."""

    handout: object
    grade_image: object
    explain_pixel: object
    out_dir: Path
    encoding: str | None
    diagnose: bool
    reference_srgb: np.ndarray | None  # None: no FLIP
    grid: list
    shared_at: dict
    timings: dict

    def _add(self, name, since):
        """Add the time since ``since`` = (wall, this thread's CPU) to stage ``name``: wall
        seconds summed over the workers, and the CPU seconds of the worker's own thread
        (a lost update between two threads would only blur a figure)."""
        wall, cpu = since
        self.timings[name] += time.perf_counter() - wall
        self.timings[name + "_cpu"] += time.thread_time() - cpu

    def grade(self, sub):
        t0 = _now()
        row = Row(sub.student, sub.report_slug, str(sub.source), "INVALID", sub.problem or "",
                  file=None if sub.image is None else str(sub.image))
        if sub.image is None:
            return row
        try:
            grade = self.grade_image(self.handout, sub.image,
                                     encoding=sub.encoding or self.encoding,
                                     diagnose=self.diagnose)
        except _bad_submission_errors() as exc:
            row.summary = _one_line(exc)
            row.seconds = time.perf_counter() - t0[0]
            return row
        self._add("grade", t0)
        row.verdict, row.summary = grade.verdict, grade.summary
        row.max_abs, row.within_share = float(grade.max_abs), float(grade.within_share)
        row.object_pixels, row.space = int(grade.object_pixels), str(grade.space)
        row.tolerance = float(grade.tolerance)
        row.failing_pixels = int(np.count_nonzero(grade.failing))
        d = grade.diagnosis
        if d is not None:
            row.diagnosis, row.diagnosis_title = d.name, d.title
            row.diagnosis_matches, row.diagnosis_line = bool(d.matches), d.line
        t1 = _now()
        got = display_srgb(grade.got_display, grade.space)
        folder = self.out_dir / "students" / row.slug
        folder.mkdir(parents=True, exist_ok=True)
        imageio.write_png(folder / "image.png", got)
        imageio.write_png(folder / "heat.png",
                          heat_image(grade.error, grade.failing, float(grade.tolerance)))
        self._add("images", t1)
        if self.reference_srgb is not None:
            t2 = _now()
            row.flip = flip_error.mean_flip(self.reference_srgb, got)
            self._add("flip", t2)
        t3 = _now()
        _write_student_traces(self.out_dir, row, grade, sub, self.grid, self.shared_at,
                              self.handout, self.explain_pixel)
        self._add("traces", t3)
        row.seconds = time.perf_counter() - t0[0]
        return row


def _write_student_traces(out_dir, row, grade, sub, grid, shared_at, handout, explain_pixel):
    """students/SLUG/traces.js: at the grid, the submission's value, error and verdict; at its
    traced failing pixels, its part of the full trace (what differs from the shared one)."""
    got = np.asarray(grade.got_display, np.float64)
    err = np.asarray(grade.error, np.float64)
    fail = np.asarray(grade.failing, bool)
    tol = float(grade.tolerance)

    from .submission import encoder

    encode = encoder(str(grade.space))

    def submission_part(x, y):
        e = float(err[y, x])
        part = {"got": got[y, x].tolist(), "expected": np.asarray(
                    grade.expected_display[y, x], np.float64).tolist(),
                "error": e if math.isfinite(e) else None, "tolerance": tol,
                "judged": "beyond tolerance" if fail[y, x] else "within tolerance",
                "space": str(grade.space)}
        shared = shared_at.get((x, y))
        if shared is not None:
            part["matched"] = _matched(shared, got[y, x], encode)
        return part

    grid_part = [submission_part(x, y) for x, y in grid]
    pixels = {}
    for x, y in failing_pixels_to_trace(fail, err):
        full = _jsonable(explain_pixel(handout, x, y, sub.image))
        pixels[f"{x},{y}"] = {"trace": _diff(full, shared_at.get((x, y))),
                              "shared": (x, y) in shared_at,
                              "submission": submission_part(x, y)}
    row.traced = [[int(k.split(",")[0]), int(k.split(",")[1])] for k in pixels]
    _write_js(out_dir / "students" / row.slug / "traces.js", "PHONG_TRACES",
              {"grid": grid_part, "pixels": pixels}, key=row.slug)


def _matched(trace, got, encode):
    """Which of the trace's point candidates (the nearest hit, then ``trace["candidates"]``)
    the value ``got`` (in the judged space; ``encode`` maps linear values there) is nearest:
    the rule explain_pixel's ``image.matched`` follows, applied to the shared trace so a grid
    pixel needs no read of the image (tests/test_class_report.py checks the two agree)."""
    values = [trace["expected"]] + [c["color"] for c in trace.get("candidates", [])]
    errors = [float(np.abs(np.asarray(got) - encode(np.asarray(v, np.float64)[None])[0]).max())
              for v in values]
    best = int(np.argmin(errors))
    return "nearest hit" if best == 0 else trace["candidates"][best - 1]["kind"]


def _page_row(r):
    graded = r.verdict != "INVALID"
    return {**r.gradebook(), "slug": r.slug, "diagnosis_line": r.diagnosis_line,
            "diagnosis_title": r.diagnosis_title,
            "traced": r.traced,
            "image": f"students/{r.slug}/image.png" if graded else None,
            "heat": f"students/{r.slug}/heat.png" if graded else None,
            "traces": f"students/{r.slug}/traces.js" if graded else None}


CSV_COLUMNS = ("student", "verdict", "diagnosis", "diagnosis_matches", "max_abs",
               "within_share", "flip", "failing_pixels", "object_pixels", "space", "tolerance",
               "summary", "source", "file")


def _cell(value):
    """A gradebook cell: empty for None; text that a spreadsheet would run as a formula (a
    student's file named ``=cmd…``) quoted with a leading apostrophe."""
    if value is None:
        return ""
    if isinstance(value, str) and value[:1] in ("=", "+", "-", "@"):
        return "'" + value
    return value


def _write_gradebook(out_dir, rows, meta):
    with open(out_dir / "grades.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, CSV_COLUMNS)
        writer.writeheader()
        for r in rows:
            d = r.gradebook()
            writer.writerow({k: _cell(d[k]) for k in CSV_COLUMNS})
    doc = {k: meta[k] for k in ("handout", "submissions", "generated", "counts", "ignored",
                                "seconds", "timings")}
    doc["flip"] = meta["flip"]
    doc["students"] = [r.gradebook() for r in rows]
    (out_dir / "grades.json").write_text(json.dumps(_jsonable(doc), indent=1, allow_nan=False)
                                         + "\n", encoding="utf-8")


def class_summary(report):
    """The one line printed after grading a class."""
    c = report.counts()
    parts = [f"{c['PASS']} PASS", f"{c['FAIL']} FAIL"]
    if c["INVALID"]:
        parts.append(f"{c['INVALID']} invalid")
    return (f"graded {len(report.rows)} submissions in {report.seconds:.1f} s: "
            f"{', '.join(parts)}; report: {report.folder / 'index.html'}")


def run(args):
    """``blender-phong grade HANDOUT SUBMISSIONS/ -o REPORT/``: exit 0 all pass, 1 any fail or
    invalid submission, 2 (raised) when the class cannot be graded."""
    from .arguments import CLIError, out_folder
    from .progress import Progress

    if not args.output:
        raise CLIError(f"{args.image} is a folder of submissions: name the report folder "
                       f"with -o REPORT/")
    handout, subs, out = Path(args.handout), Path(args.image), Path(args.output)
    inside = [p.resolve() for p in (handout, subs)]
    if out.resolve() in inside or any(p in out.resolve().parents for p in inside):
        raise CLIError(f"-o {out}: the report would be written inside the handout or the "
                       f"submissions: choose a folder outside them")
    if any(out.resolve() in p.parents for p in inside):
        raise CLIError(f"-o {out}: holds the handout or the submissions: choose another folder")
    if not subs.is_dir():
        raise CLIError(f"{subs}: no such folder of submissions")
    if not class_folder.find(subs)[0]:
        raise CLIError(f"{subs}: no submissions in it (expected one image file or one folder "
                       f"per student: docs/grading.md)")
    from .handout import load_handout

    loaded = load_handout(handout)  # a bad handout is refused before any folder is made
    out = out_folder(out, "report folder")
    # written into a partial folder beside it, moved in when complete: an interrupted or
    # failed run leaves the report folder as it was
    partial = Path(tempfile.mkdtemp(prefix=".phong-report-partial-", dir=out))
    try:
        with Progress("grading", enabled=args.progress) as bar:
            report = grade_class(loaded, subs, partial, encoding=args.encoding, progress=bar,
                                 use_flip=args.flip, diagnose=not args.no_diagnosis)
        for item in sorted(partial.iterdir()):
            target = out / item.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            elif target.exists() or target.is_symlink():
                target.unlink()
            item.rename(target)
        report.folder = out
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    for r in report.rows:
        line = r.summary if r.summary.startswith(r.verdict) else f"{r.verdict}: {r.summary}"
        print(f"{r.student}: {line}")
        if r.diagnosis_line:
            print(f"  diagnosis: {r.diagnosis}: {r.diagnosis_line}")
    print(class_summary(report))
    return report.exit_code
