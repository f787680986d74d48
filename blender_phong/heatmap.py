"""The error heat-map: each pixel's error to its best candidate on a log scale centred on the
tolerance, the verdict's marks, and a colour bar with its labels, band by band
(:class:`Heatmap`) or for a whole image (:func:`heatmap`).
"""

from __future__ import annotations

import functools
import math
import os

import numpy as np

from .judgement import _candidate_values, _check_shapes, _with_float32_ranges, judge

#: viridis (matplotlib's perceptually uniform map, CC0), sampled at 33 even points; linear
#: interpolation between them stays within 0.003 of the 256-entry table.
VIRIDIS = np.array([
    (0.2670, 0.0049, 0.3294), (0.2770, 0.0503, 0.3757), (0.2823, 0.0950, 0.4173),
    (0.2829, 0.1359, 0.4534), (0.2788, 0.1755, 0.4834), (0.2706, 0.2141, 0.5071),
    (0.2590, 0.2515, 0.5247), (0.2450, 0.2877, 0.5373), (0.2297, 0.3224, 0.5457),
    (0.2143, 0.3556, 0.5512), (0.1994, 0.3876, 0.5546), (0.1856, 0.4186, 0.5568),
    (0.1727, 0.4488, 0.5579), (0.1607, 0.4785, 0.5581), (0.1490, 0.5081, 0.5573),
    (0.1378, 0.5375, 0.5549), (0.1276, 0.5669, 0.5506), (0.1206, 0.5964, 0.5436),
    (0.1206, 0.6258, 0.5335), (0.1323, 0.6550, 0.5197), (0.1579, 0.6838, 0.5017),
    (0.1966, 0.7118, 0.4792), (0.2461, 0.7389, 0.4520), (0.3041, 0.7647, 0.4199),
    (0.3692, 0.7889, 0.3829), (0.4401, 0.8111, 0.3410), (0.5160, 0.8312, 0.2943),
    (0.5958, 0.8487, 0.2433), (0.6785, 0.8637, 0.1895), (0.7624, 0.8764, 0.1371),
    (0.8456, 0.8873, 0.0997), (0.9261, 0.8973, 0.1041), (0.9932, 0.9062, 0.1439),
])

#: Marks, none of them in viridis, so they cannot hide among the errors.
FAILED_COLOUR = (1.0, 0.0, 0.0)      # red: beyond the tolerance of every candidate
SECOND_COLOUR = (1.0, 1.0, 1.0)      # white: within tolerance of a second candidate only
NONFINITE_COLOUR = (1.0, 0.0, 1.0)   # magenta: NaN or inf in the render

#: The heat-map spans this many decades below and above the tolerance (log scale), so the
#: tolerance always sits at the middle colour and maps from different runs read the same.
DECADES = 2


def colormap(t):
    """t in [0, 1] (any shape) → viridis RGB in [0, 1], shape + (3,)."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    pos = t * (len(VIRIDIS) - 1)
    i = np.minimum(pos.astype(np.int64), len(VIRIDIS) - 2)
    f = (pos - i)[..., None]
    return VIRIDIS[i] * (1 - f) + VIRIDIS[i + 1] * f


def error_scale(err, tol):
    """Map errors to [0, 1] on a log scale from tol·10^-DECADES (0) to tol·10^DECADES (1)."""
    lo = math.log10(tol) - DECADES
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (np.log10(np.maximum(err, 10.0 ** (lo - 1))) - lo) / (2 * DECADES)
    return np.clip(t, 0.0, 1.0)


#: Height of the legend's text, pixels (a digit's height at that font size, about).
TEXT_PX = 10


@functools.lru_cache(maxsize=64)
def text_mask(text):
    """``text`` drawn by a library: (h, w) float32 coverage in [0, 1], or None when nothing here
    draws text. OpenImageIO's ``render_text`` (FreeType and the fonts PyPI's wheel bundles)
    first, else matplotlib's Agg, else the 3×5 glyphs of :data:`GLYPHS`: Blender's own
    OpenImageIO is built without FreeType and its Python has no matplotlib, and the heat-map
    Verify writes there is the one most users open."""
    for draw in (_oiio_text, _matplotlib_text, _glyph_text):
        try:
            mask = draw(text)
        except Exception:  # a library that is missing or cannot draw: the next one
            mask = None
        if mask is not None and mask.any():
            return _trimmed(mask)
    return None


#: Font files for OpenImageIO where it has no default font (Debian's has FreeType but not the
#: fonts PyPI's wheel bundles), the first that exists.
FONT_FILES = ("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
              "/usr/share/fonts/TTF/DejaVuSans.ttf",
              "/System/Library/Fonts/Supplemental/Arial.ttf",
              "C:/Windows/Fonts/arial.ttf")


def _oiio_text(text):
    import OpenImageIO as oiio

    size = int(round(TEXT_PX * 1.35))    # the font size (em) whose digits are TEXT_PX high
    for font in ("", *(f for f in FONT_FILES if os.path.isfile(f))):
        box = oiio.ImageBufAlgo.text_size(text, size, font)
        oiio.geterror()
        if not box.defined or box.width <= 0:
            continue
        buf = oiio.ImageBuf(oiio.ImageSpec(box.width + 4, box.height + 4, 1, oiio.FLOAT))
        if oiio.ImageBufAlgo.render_text(buf, 2 - box.xbegin, 2 - box.ybegin, text, size,
                                         font, (1.0,)):
            return np.asarray(buf.get_pixels(oiio.FLOAT), np.float32)[..., 0]
        buf.geterror()
    return None


def _matplotlib_text(text):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 0.5), dpi=100)
    canvas = FigureCanvasAgg(fig)
    fig.text(0.01, 0.5, text, fontsize=TEXT_PX * 1.35 * 72 / 100, va="center", color="white")
    fig.patch.set_alpha(0.0)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba(), np.float32)[..., 3] / 255.0


#: The legend's characters as 3×5 glyphs (rows top to bottom, 3 bits each, MSB left): the
#: last resort where no library here draws text (the bpy wheel's and blender.org's Python).
GLYPHS = {
    "0": (7, 5, 5, 5, 7), "1": (2, 6, 2, 2, 7), "2": (7, 1, 7, 4, 7), "3": (7, 1, 7, 1, 7),
    "4": (5, 5, 7, 1, 1), "5": (7, 4, 7, 1, 7), "6": (7, 4, 7, 5, 7), "7": (7, 1, 1, 2, 2),
    "8": (7, 5, 7, 5, 7), "9": (7, 5, 7, 1, 7), "e": (0, 7, 7, 4, 7), "-": (0, 0, 7, 0, 0),
    "+": (0, 2, 7, 2, 0), ".": (0, 0, 0, 0, 2), "t": (2, 7, 2, 2, 3), "o": (0, 0, 7, 5, 7),
    "l": (6, 2, 2, 2, 7), " ": (0, 0, 0, 0, 0), "a": (0, 6, 1, 7, 7), "d": (1, 1, 7, 5, 7),
    "f": (3, 4, 6, 4, 4), "i": (2, 0, 2, 2, 2), "n": (0, 6, 5, 5, 5),
}


def _glyph_text(text):
    """``text`` in :data:`GLYPHS` at 2× (TEXT_PX high), or None if a character has no glyph."""
    if not text or any(ch not in GLYPHS for ch in text):
        return None
    scale = TEXT_PX // 5
    bits = np.array([[[(row >> (2 - c)) & 1 for c in range(3)] + [0] for row in GLYPHS[ch]]
                     for ch in text], np.float32)            # (chars, 5, 4): a column of space
    mask = bits.transpose(1, 0, 2).reshape(5, 4 * len(text))
    return np.kron(mask, np.ones((scale, scale), np.float32))


def _trimmed(mask):
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    return np.clip(mask[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1], 0.0, 1.0)


def _draw_text(canvas, text, x, y_mid, colour=(1.0, 1.0, 1.0)):
    """Draw ``text`` into a float (H, W, 3) canvas, left edge at x, centred on row y_mid
    (clipped); returns its width in pixels (0 when no library draws text)."""
    mask = text_mask(text)
    if mask is None:
        return 0
    h, w = mask.shape
    y = y_mid - h // 2
    y0, y1, x1 = max(y, 0), min(y + h, canvas.shape[0]), min(x + w, canvas.shape[1])
    if y1 > y0 and x1 > x:
        a = mask[y0 - y:y1 - y, :x1 - x, None]
        region = canvas[y0:y1, x:x1]
        region[:] = region * (1 - a) + np.asarray(colour) * a
    return w


def text_width(text):
    """The width :func:`_draw_text` gives ``text``, pixels."""
    mask = text_mask(text)
    return 0 if mask is None else mask.shape[1]


def _label(value):
    exp = math.floor(math.log10(value) + 1e-9)
    mant = value / 10.0 ** exp
    return f"1e{exp}" if abs(mant - 1) < 1e-6 else f"{mant:.0f}e{exp}"


def heatmap(render, evaluation, tol, judgement=None):
    """The error heat-map with its colour bar: (H', W', 3) uint8 display colours.

    Each pixel shows its error (to its best candidate) on a log scale centred on ``tol``
    (viridis: dark = tiny, yellow = 100× the tolerance); pixels beyond the tolerance of every
    candidate red, pixels within it only for a second candidate white, NaN/inf pixels magenta.
    Small images are enlarged (nearest neighbour) so the legend fits. To the right: the colour
    bar with decade labels and a white tick at the tolerance, and the three marks' swatches.
    (:class:`Heatmap` makes it band by band.)
    """
    _check_shapes(render, evaluation)
    j = judgement
    if j is None:
        reference = np.asarray(evaluation.image, dtype=np.float64)
        cand, j = _with_float32_ranges(evaluation, render, reference, tol)
        if j is None:
            j = judge(render, reference, *_candidate_values(cand, "image"))
    h, w = j.best.shape
    maker = Heatmap(w, h, tol)
    return np.concatenate([maker.rows(j), maker.tail()])


def _display(canvas):
    """Float display colours → uint8."""
    return np.round(np.clip(canvas, 0, 1) * 255).astype(np.uint8)


class Heatmap:
    """:func:`heatmap` band by band, for an image of ``width`` × ``height`` pixels judged at
    ``tol``: :meth:`rows` (the canvas rows of one band's judgement, top to bottom), then
    :meth:`tail` (the rows below the image when the legend is taller). ``shape`` is the
    canvas's (H', W'). The legend is made once (a few bytes per canvas row)."""

    def __init__(self, width, height, tol):
        self.tol = tol
        self.k = k = max(1, min(8, 256 // height))
        self.w, self.h = w, h = width * k, height * k
        font = TEXT_PX // 5  # the spacing of a line of text, as of the 3×5 glyphs at 2×
        marks = (("fail", FAILED_COLOUR), ("2nd", SECOND_COLOUR), ("nan", NONFINITE_COLOUR))
        swatch_h = len(marks) * (5 * font + 6) + 4
        canvas_h = max(h, 160 + swatch_h)
        top, bottom = 5 * font // 2 + 4, canvas_h - swatch_h - (5 * font // 2 + 4)
        lo = math.log10(tol) - DECADES

        def y_of(value):
            return int(round(top + (1 - (math.log10(value) - lo) / (2 * DECADES))
                             * (bottom - top - 1)))

        labels = []  # (y, text): decade ticks, the tolerance's one says "tol"
        y_tol = y_of(tol)
        tol_is_decade = abs(math.log10(tol) - round(math.log10(tol))) < 1e-9
        if not tol_is_decade:
            labels.append((y_tol, f"{_label(tol)} tol"))
        for d in range(math.ceil(lo - 1e-9), math.floor(lo + 2 * DECADES + 1e-9) + 1):
            y = y_of(10.0 ** d)
            if tol_is_decade and d == round(math.log10(tol)):
                labels.append((y, f"1e{d} tol"))
            elif tol_is_decade or abs(y - y_tol) > 6 * font:
                labels.append((y, f"1e{d}"))
        text_w = max(max(text_width(t) for _, t in labels), 4 * 4 * font)
        bar_x = 8          # in the legend, which starts at the image's right edge
        legend = np.full((canvas_h, bar_x + 16 + 4 + text_w + 6, 3), 0.1)
        # the colour bar: high errors at the top
        t = np.linspace(1.0, 0.0, bottom - top)
        legend[top:bottom, bar_x:bar_x + 16] = colormap(t)[:, None, :]
        for y, text in labels:
            legend[y, bar_x + 12:bar_x + 20] = 1.0
            _draw_text(legend, text, bar_x + 22, y)
        legend[y_tol, bar_x - 4:bar_x + 20] = 1.0  # the tolerance line crosses the whole bar
        y = bottom + 5 * font // 2 + 8
        for text, colour in marks:
            legend[y:y + 5 * font, bar_x:bar_x + 16] = colour
            _draw_text(legend, text, bar_x + 22, y + 5 * font // 2)
            y += 5 * font + 6
        self.legend = _display(legend)
        self.shape = (canvas_h, w + legend.shape[1])
        self._y = 0

    def rows(self, j):
        """The canvas rows of the next band: :class:`Judgement` ``j`` of (n, width) pixels →
        (n·k, W', 3) uint8."""
        tol = self.tol
        finite = np.isfinite(j.best)
        # an error a decade below the bar's bottom is its bottom colour, colormap(0) exactly
        # (error_scale clips it to 0): most pixels (the background's zeros) need no logarithm;
        # the colours are made display bytes where they are computed (each pixel's own, as
        # the whole canvas's _display gives them)
        floor = 10.0 ** (math.log10(tol) - DECADES - 1)
        lit = finite & (j.best > floor)
        rgb = np.empty(j.best.shape + (3,), np.uint8)
        rgb[...] = _display(colormap(0.0))
        if lit.any():
            rgb[lit] = _display(colormap(error_scale(j.best[lit], tol)))
        for mask, colour in ((j.second(tol), SECOND_COLOUR),
                             (finite & (j.best > tol), FAILED_COLOUR),
                             (~finite, NONFINITE_COLOUR)):
            if mask.any():
                rgb[mask] = _display(np.asarray(colour))
        k = self.k
        if k > 1:
            rgb = np.repeat(np.repeat(rgb, k, axis=0), k, axis=1)
        y0, self._y = self._y, self._y + len(rgb)
        return np.concatenate([rgb, self.legend[y0:self._y]], axis=1)

    def tail(self):
        """The canvas rows below the image (the legend's, where it is taller), (m, W', 3)."""
        rest = self.legend[self.h:]
        blank = _display(np.full((len(rest), self.w, 3), 0.1))
        return np.concatenate([blank, rest], axis=1)
