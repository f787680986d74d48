"""The report: its JSON (:func:`report`) and its folder (report.json, the heat-map, the render
and the reference as PNG, the float reference EXR on request), written band by band while the
bands are judged (:class:`ReportWriter`), on a thread of its own.
"""

from __future__ import annotations

import functools
import json
import math
import os
import queue
import tempfile
import threading
from pathlib import Path

import numpy as np

from .heatmap import Heatmap
from .imageio import AOV_NAMES
from .judgement import _candidate_values, _with_float32_ranges, compiled, judge
from .srgb import display_thresholds


def report(metrics, *, render_path=None, scene_path=None, evaluation=None, engine=None,
           extra=None):
    """The JSON-ready report: the metrics plus where they came from."""
    doc = {"render": None if render_path is None else str(render_path),
           "scene": None if scene_path is None else str(scene_path),
           "engine": engine, **metrics.to_dict()}
    if evaluation is not None:
        doc["evaluation"] = {"timings": dict(getattr(evaluation, "timings", {}) or {}),
                             "evaluations": dict(getattr(evaluation, "evaluations", {}) or {})}
    if extra:
        doc.update(extra)
    return _jsonable(doc)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x


def write_report(folder, render, evaluation, metrics, doc, *, images=None,
                 reference_exr=False):
    """Write a report folder, as Blender's and OSL's render tests do.

    Always ``report.json`` and ``diff.png`` (the heat-map); with ``images`` (default: when the
    render failed) also ``render.png`` and ``reference.png``, and with ``reference_exr`` as
    well the evaluator's float image with its AOVs, ``reference.exr``. Returns the list of
    written paths. (:class:`ReportWriter` writes one band by band.)
    """
    if images is None:
        images = not doc.get("passed", False)
    h, w = np.asarray(evaluation.image).shape[:2]
    out = ReportWriter(folder, w, h, metrics.tol, tuple(evaluation_aovs(evaluation)),
                       pictures=images, reference_exr=reference_exr)
    try:
        j = metrics._judgement
        if j is None:
            reference = np.asarray(evaluation.image, dtype=np.float64)
            cand, j = _with_float32_ranges(evaluation, render, reference, metrics.tol)
            if j is None:
                j = judge(render, reference, *_candidate_values(cand, "image"))
        out.add(render, evaluation, j)
    except BaseException:
        out.abort()
        raise
    return out.finish(doc, images)


#: The report's image files in the order they are written and listed.
PICTURES = ("diff.png", "render.png", "reference.png", "reference.exr")


class ReportWriter:
    """A report folder (:func:`write_report`) written band by band, as the bands are judged:
    :meth:`add` per band (``compare_bands``' ``on_band``), then :meth:`finish` with the
    report. With ``pictures`` the render and the reference are written too (PNG; with
    ``reference_exr`` the reference's float EXR besides), and kept by :meth:`finish` when it is
    told to (or, by default, when the render failed); without, only the heat-map. Nothing is in
    place until :meth:`finish`; :meth:`abort` leaves no file.

    The images are encoded and written on a thread of their own while the next band is
    evaluated and judged (OpenImageIO's writes release the GIL); at most ``QUEUED`` bands wait
    for it, so memory still holds a few bands."""

    #: Bands handed to the writing thread and not yet written, at most.
    QUEUED = 2

    #: zlib's level for the PNGs: the fastest (at 1920x1080 a third of the default's time, for
    #: files about 1.5 times as large; the pixels are the same)
    PNG_COMPRESSION = 1

    #: and no row filter: libpng's trying every filter on every row took two thirds of the
    #: writing time (1080p: 20 ms for the render's PNG instead of 55, 444 kB instead of 406)
    PNG_FILTERS = 0x08  # png.h's PNG_FILTER_NONE

    def __init__(self, folder, width, height, tol, aov_names=(), pictures=True,
                 reference_exr=False):
        from . import imageio

        self.folder = Path(folder)
        self.heat = Heatmap(width, height, tol)
        self.writers = {}
        self._thread = None
        try:
            png = functools.partial(imageio.PngWriter, compression=self.PNG_COMPRESSION,
                                    filters=self.PNG_FILTERS)
            self.writers["diff.png"] = png(self.folder / "diff.png", self.heat.shape[1],
                                           self.heat.shape[0])
            if pictures:
                self.writers["render.png"] = png(self.folder / "render.png", width, height)
                self.writers["reference.png"] = png(self.folder / "reference.png", width,
                                                    height)
                if reference_exr:
                    self.writers["reference.exr"] = imageio.ExrWriter(
                        self.folder / "reference.exr", width, height, aov_names)
        except BaseException:
            self.abort()
            raise
        self._thread = _Worker(self.QUEUED)

    def add(self, render, evaluation, judgement):
        """The next band: the render's rows, their evaluation and its judgement (kept as they
        are until written: the caller does not change them)."""
        self._thread.submit(self._write_band, render, evaluation, judgement)

    def _write_band(self, render, evaluation, judgement):
        w = self.writers
        w["diff.png"].write(self.heat.rows(judgement))
        if "render.png" in w:
            kernels = compiled(evaluation)
            for name, image in (("render.png", render), ("reference.png", evaluation.image)):
                if kernels is not None:   # the same bytes as PngWriter's own, in one pass
                    image = np.asarray(image)
                    out = np.empty(image.shape, np.uint8)
                    kernels.display_bytes(image, display_thresholds(), out)
                    image = out
                w[name].write(image)
        if "reference.exr" in w:
            w["reference.exr"].write(evaluation.image, evaluation_aovs(evaluation))

    def finish(self, doc, images=None):
        """Close the images (keeping the pictures when ``images``, default: when the render
        failed) and write ``report.json``; returns the written paths."""
        if images is None:
            images = not doc.get("passed", False)
        written = []
        try:
            self._thread.submit(lambda: self.writers["diff.png"].write(self.heat.tail()))
            self._thread.join()
            for name in PICTURES:
                writer = self.writers.pop(name, None)
                if writer is None:
                    continue
                if name == "diff.png" or images:
                    writer.close()
                    written.append(self.folder / name)
                else:
                    writer.abort()
        except BaseException:
            self.abort()
            raise
        path = self.folder / "report.json"
        # a name of this write's own: two runs writing one folder at once never share it
        handle, tmp = tempfile.mkstemp(prefix=".report.json.partial-", dir=self.folder)
        try:
            with os.fdopen(handle, "w", encoding="utf-8") as f:
                json.dump({**doc, "files": [p.name for p in written] + ["report.json"]}, f,
                          indent=1, allow_nan=False)
            os.chmod(tmp, 0o644 & ~_umask())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        written.append(path)
        return written

    def abort(self):
        """Give up: the images not yet in place are removed."""
        if self._thread is not None:
            self._thread.stop()
        for writer in self.writers.values():
            writer.abort()
        self.writers = {}


class _Worker:
    """One thread running the calls :meth:`submit` gives it, in order; at most ``queued`` wait.
    The first exception is raised again by the next :meth:`submit` or by :meth:`join`; the
    calls after it are dropped."""

    def __init__(self, queued):
        self._jobs = queue.Queue(maxsize=queued)
        self._error = None
        self._thread = threading.Thread(target=self._run, name="phong-report", daemon=True)
        self._thread.start()

    def _run(self):
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self._error is None:
                try:
                    job[0](*job[1])
                except BaseException as exc:  # handed to the caller's thread
                    self._error = exc

    def _raise(self):
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def submit(self, fn, *args):
        self._raise()
        if not self._thread.is_alive():
            raise RuntimeError("the report's writing thread has stopped")
        self._jobs.put((fn, args))

    def join(self):
        """Wait until every call ran; raises the first exception of one."""
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join()
        self._raise()

    def stop(self):
        """Drop what waits and end the thread (its current call finishes first)."""
        self._error = self._error or _Stopped()
        while True:
            try:
                self._jobs.get_nowait()
            except queue.Empty:
                break
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join()
        self._error = None


class _Stopped(Exception):
    """Marks a stopped worker: the calls still queued are dropped."""


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def evaluation_aovs(evaluation):
    """The evaluation's AOV images, name → (H, W, 3), for those it has."""
    out = {}
    for name in AOV_NAMES:
        arr = getattr(evaluation, name, None)
        if arr is not None:
            out[name] = arr
    return out
