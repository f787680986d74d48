"""The report's PNGs are written with zlib's fastest level and no row filter (libpng's trying
every filter on every row was two thirds of their writing time): each row of each PNG that
verify writes starts with filter type 0, and the pixels are the evaluator's."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from study_scenes import study_scene

from blender_phong import compare, evaluate, imageio

oiio = pytest.importorskip("OpenImageIO")


def _row_filters(path):
    """The filter type byte of every row of an 8-bit PNG."""
    data = path.read_bytes()
    pos, idat, width, channels = 8, b"", 0, 0
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, _, depth, colour = struct.unpack(">IIBB", body[:10])
            assert depth == 8
            channels = {2: 3, 6: 4, 0: 1}[colour]
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    stride = 1 + width * channels
    return np.frombuffer(raw, np.uint8)[::stride]


def test_report_pngs_are_unfiltered(tmp_path):
    scene = study_scene(96, 64)
    ev = evaluate.evaluate(scene)
    writer = compare.ReportWriter(tmp_path, 96, 64, 1e-4, imageio.AOV_NAMES)
    m = compare.compare_bands([(ev.image, None, ev)], 1e-4, on_band=writer.add)
    writer.finish(compare.report(m), images=True)
    for name in ("diff.png", "render.png", "reference.png"):
        filters = _row_filters(tmp_path / name)
        assert len(filters) >= 64 and not filters.any(), name
    back = oiio.ImageBuf(str(tmp_path / "reference.png")).get_pixels(oiio.UINT8)
    assert np.array_equal(back, imageio.display_bytes(ev.image))
