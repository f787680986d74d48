"""The command line's work band by band: a scene evaluated into image files, a render judged
against it with its report, each in bands of rows (``evaluate.bands``), so a process's memory
does not grow with the image (docs/performance.md: 10000 × 10000 costs about what
1920 × 1080 does). The verdict is ``compare``'s, the files ``imageio``'s, band by band.
"""

from __future__ import annotations

import queue
import threading
import time
from pathlib import Path
from types import SimpleNamespace

from . import compare, evaluate, imageio


def write_evaluation(scene, outputs, progress=None):
    """Evaluate ``scene`` band by band into the image files ``outputs``: a path ending in
    ``.exr`` gets linear float32 RGB with the ambient, diffuse and specular AOVs, ``.png`` an
    8-bit sRGB preview. Nothing is in place before every file is complete, and nothing is
    left when it fails. Returns the object pixels (int)."""
    w, h = scene.camera.size  # the border's pixels when cropped
    writers = []
    try:
        for path in outputs:
            if Path(path).suffix.lower() == ".exr":
                writers.append(imageio.ExrWriter(path, w, h, imageio.AOV_NAMES))
            else:
                writers.append(imageio.PngWriter(path, w, h))
        covered = 0
        for band in evaluate.bands(scene, progress):
            for writer in writers:
                if isinstance(writer, imageio.ExrWriter):
                    writer.write(band.image, compare.evaluation_aovs(band))
                else:
                    writer.write(band.image)
            covered += int(band.coverage.sum())
        for writer in writers:
            writer.close()
    except BaseException:
        for writer in writers:
            writer.abort()
        raise
    return covered


def judge_render(render_path, scene, tol, report_dir=None, pictures=True, progress=None,
                 reference_exr=False):
    """Judge the render at ``render_path`` against ``scene``'s evaluation band by band:
    (metrics, evaluation summary, report writer or None).

    The render's headers are read and checked first (``imageio.RenderFile``); each band of its
    rows is then read, evaluated and judged (``compare.compare_bands``) and, with
    ``report_dir``, written into the report's pictures (``compare.ReportWriter``; with
    ``pictures`` the render and reference PNGs besides the heat-map, with ``reference_exr``
    the reference's float EXR too). The next bands are evaluated on a thread of their own and
    their render rows read on another (each at most :data:`AHEAD` ahead) while one is
    judged. The caller
    finishes the writer with the report (:meth:`compare.ReportWriter.finish`), or aborts it.
    The summary has the evaluation's ``timings`` and ``evaluations`` (for the report), summed
    over the bands, and its ``evaluator`` (which backend, and why).
    """
    w, h = scene.camera.size  # the border's pixels when cropped
    start = time.perf_counter()
    summary = SimpleNamespace(timings={}, evaluations={}, evaluator=None)
    with imageio.RenderFile(render_path) as render:
        writer = None
        try:
            if report_dir is not None:
                writer = compare.ReportWriter(report_dir, w, h, tol, imageio.AOV_NAMES,
                                              pictures=pictures, reference_exr=reference_exr)

            def bands():
                for band in evaluate.bands(scene, progress):
                    summary.evaluator = band.evaluator     # one backend for every band
                    for key, table in (("timings", summary.timings),
                                       ("evaluations", summary.evaluations)):
                        for k, v in getattr(band, key).items():
                            table[k] = table.get(k, 0) + v
                    yield band

            def read(evaluated):
                for band in evaluated:
                    rgb, aovs = render.band(band.row0, band.row0 + len(band.image))
                    yield rgb, aovs, band

            # the evaluation and the render's reading on threads of their own, so a band's
            # rows are read while the next band is evaluated
            with _Ahead(bands(), AHEAD) as evaluated, \
                    _Ahead(read(evaluated), AHEAD) as ahead:
                metrics = compare.compare_bands(ahead, tol,
                                                on_band=None if writer is None else writer.add)
        except BaseException:
            if writer is not None:
                writer.abort()
            raise
    summary.timings["total"] = time.perf_counter() - start
    return metrics, summary, writer


#: Bands evaluated, and bands read, ahead of the one being judged, at most each (memory: a few
#: bands).
AHEAD = 1


class _Ahead:
    """The items of ``items`` (an iterator) made on a thread of its own, at most ``ahead``
    before the one the caller takes: iterating gives them in order, an exception of the
    iterator is raised in the caller's thread where its item would have come. Leaving the
    ``with`` block stops the thread (after the item it is making)."""

    _END = object()

    def __init__(self, items, ahead):
        self._items = items
        self._queue = queue.Queue(maxsize=ahead)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="phong-bands", daemon=True)

    def _run(self):
        try:
            for item in self._items:
                if not self._put((item, None)):
                    return
        except BaseException as exc:  # handed to the caller's thread
            self._put((None, exc))
            return
        self._put((self._END, None))

    def _put(self, entry):
        while not self._stop.is_set():
            try:
                self._queue.put(entry, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def __enter__(self):
        self._thread.start()
        return self

    def __iter__(self):
        while True:
            item, exc = self._queue.get()
            if exc is not None:
                raise exc
            if item is self._END:
                return
            yield item

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        close = getattr(self._items, "close", None)
        if close is not None:
            close()
