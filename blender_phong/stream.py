"""The command line's work band by band: a scene evaluated into image files, a render judged
against it with its report, each in bands of rows (``evaluate.bands``), so a process's memory
does not grow with the image (docs/performance.md: 10000 × 10000 costs about what
1920 × 1080 does). The verdict is ``compare``'s, the files ``imageio``'s, band by band.
"""

from __future__ import annotations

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
    the reference's float EXR too). The caller
    finishes the writer with the report (:meth:`compare.ReportWriter.finish`), or aborts it.
    The summary has the evaluation's ``timings`` and ``evaluations`` (for the report), summed
    over the bands.
    """
    w, h = scene.camera.size  # the border's pixels when cropped
    start = time.perf_counter()
    summary = SimpleNamespace(timings={}, evaluations={})
    with imageio.RenderFile(render_path) as render:
        writer = None
        try:
            if report_dir is not None:
                writer = compare.ReportWriter(report_dir, w, h, tol, imageio.AOV_NAMES,
                                              pictures=pictures, reference_exr=reference_exr)

            def bands():
                for band in evaluate.bands(scene, progress):
                    for key, table in (("timings", summary.timings),
                                       ("evaluations", summary.evaluations)):
                        for k, v in getattr(band, key).items():
                            table[k] = table.get(k, 0) + v
                    rgb, aovs = render.band(band.row0, band.row0 + len(band.image))
                    yield rgb, aovs, band

            metrics = compare.compare_bands(bands(), tol,
                                            on_band=None if writer is None else writer.add)
        except BaseException:
            if writer is not None:
                writer.abort()
            raise
    summary.timings["total"] = time.perf_counter() - start
    return metrics, summary, writer
