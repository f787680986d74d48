"""Image files through OpenImageIO: renders in (EXR, multilayer EXR, PNG), references out.

OpenImageIO is imported inside the functions, never at module import: Blender-side code may
import ``blender_phong`` packages, and PyPI's OpenImageIO must never load into a bpy process
(its TypeDesc clashes with Blender's bundled copy; see docs/architecture.md).

Arrays are (H, W, C) float32, top row first (OpenImageIO's order), linear RGB unless a function
says otherwise. Every failure to read or write a file raises :class:`ImageError` naming the file.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import limits
from .srgb import display_bytes, srgb_decode, srgb_encode  # noqa: F401 -- importable from here

#: The study's colour AOVs, as the add-on's shaders write them (docs/architecture.md).
AOV_NAMES = ("ambient", "diffuse", "specular")

# Within a layer, channels are put in this order; anything else keeps its file order after them.
_CHANNEL_ORDER = ("R", "G", "B", "A", "X", "Y", "Z", "W", "U", "V")


class ImageError(ValueError):
    """An image file is missing, unreadable, truncated, not an image, or cannot be written."""


def _clean(message):
    """OpenImageIO's messages may span several (repeated) lines: one line, duplicates dropped."""
    lines = []
    for line in str(message).splitlines():
        line = line.strip()
        if line and line not in lines:
            lines.append(line)
    return "; ".join(lines)


def _error(source):
    """``source.geterror()`` (an ImageInput, ImageOutput or the module), as text: the message of
    a corrupt file may hold bytes that are not UTF-8, which OpenImageIO's Python binding cannot
    decode."""
    try:
        return source.geterror()
    except UnicodeDecodeError:
        return "an error message that is not text (the file is corrupt)"


def _oiio():
    import OpenImageIO as oiio

    # The OpenEXR C++ reader prints corrupt-chunk messages straight to the process's stderr
    # (and the CLI promises one line there); the OpenEXR core reader reports them through
    # geterror() only, which we turn into ImageError.
    oiio.attribute("openexr:core", 1)
    return oiio


# ---------------------------------------------------------------------------------------------
# reading


@dataclass
class RenderImage:
    """A render read from disk.

    layers : layer name → (H, W, C) float32. The layer name is the channel name without its last
        dot-separated part: ``"ViewLayer.Combined.R"`` → ``"ViewLayer.Combined"``; plain
        ``R, G, B, A`` channels form the layer ``""``.
    channels : layer name → channel suffixes in the array's order, e.g. ``("R", "G", "B", "A")``.
    combined : the layer holding the beauty image (see :func:`find_combined`).
    srgb_decoded : True when the file stored display-encoded values (8/16-bit PNG) that were
        decoded to linear on reading.
    """

    path: Path
    layers: dict
    channels: dict
    combined: str
    srgb_decoded: bool = False
    aov_layers: dict = field(default_factory=dict)

    @property
    def rgb(self):
        """(H, W, 3) float32 linear RGB of the combined layer."""
        return _rgb_of(self.layers[self.combined], self.channels[self.combined], self.path,
                       self.combined)

    @property
    def size(self):
        """(width, height) in pixels."""
        h, w = self.layers[self.combined].shape[:2]
        return (w, h)

    @property
    def aovs(self):
        """AOV name (``ambient``/``diffuse``/``specular``) → (H, W, 3) float32, those present."""
        return {name: _rgb_of(self.layers[layer], self.channels[layer], self.path, layer)
                for name, layer in self.aov_layers.items()}


#: Single channels that are not a grey picture: an image of only these is not a render.
_NOT_COLOUR = {"A": "only alpha (coverage)", "Z": "only depth", "DEPTH": "only depth"}

#: Most channels a study image has: Combined RGBA and a few AOVs; Blender's passes all together
#: are under a hundred. A header declaring more is refused before any pixel is read.
MAX_CHANNELS = 1024


def _rgb_of(arr, channels, path, layer):
    return arr[..., _rgb_index(channels, path, layer)]


def _rgb_index(channels, path, layer):
    """The positions of R, G, B among a layer's ``channels`` (a grey image's one channel
    three times), or ImageError saying why the layer is not a colour image."""
    if all(c in channels for c in "RGB"):
        return [channels.index(c) for c in "RGB"]
    name = f"layer {layer!r}" if layer else "the image"
    if len(channels) == 1 and channels[0].upper() in _NOT_COLOUR:
        raise ImageError(f"{path}: {name} holds {_NOT_COLOUR[channels[0].upper()]} (channel "
                         f"{channels[0]}), not a colour render: give the render with its R, G, "
                         f"B channels")
    if len(channels) == 1:  # a grey image (Y): the same value in R, G and B
        return [0, 0, 0]
    raise ImageError(f"{path}: {name} has channels {', '.join(channels)}, expected R, G, B")


#: Bytes of pixels :meth:`ImageFile.rows` reads from a file at a time (a band's rows may lie
#: in a data window far wider than the image).
READ_BYTES = 64 * 2**20


class ImageFile:
    """An image file open for reading band by band: its headers checked (sizes, channels)
    before any pixel is read, then :meth:`rows` reads display rows y0 … y1 − 1 of every
    channel of every subimage, grouped into layers. Memory holds one band, whatever the
    image's size. Blender 4.5 writes a multilayer EXR as one part with all passes; 5.x writes
    one part per pass: both are read.

    size : (width, height) of the display window
    channels : layer → channel suffixes in the order :meth:`rows` gives them
    srgb : whether the values are display-encoded sRGB (decoded to linear by :meth:`rows`)
    """

    def __init__(self, path):
        oiio = _oiio()
        self.path = path = Path(path)
        if not path.exists():
            raise ImageError(f"{path}: no such image file")
        if path.is_dir():
            raise ImageError(f"{path}: is a folder, expected an image file")
        self._inp = inp = oiio.ImageInput.open(str(path))
        if inp is None:
            reason = _clean(_error(oiio)) or "unknown format"
            raise ImageError(f"{path}: cannot read as an image ({reason})")
        try:
            self.size, self.need = _check_header(inp, path)
            self._parts, columns, self.srgb = [], {}, False
            subimage = 0
            while inp.seek_subimage(subimage, 0):
                spec = inp.spec()
                colorspace = spec.get_string_attribute("oiio:ColorSpace", "").lower()
                # 8/16-bit files are display-encoded (PNG's default is sRGB); compare in linear
                srgb = spec.format.basetype in (oiio.UINT8, oiio.UINT16) and \
                    "linear" not in colorspace
                self.srgb |= srgb
                self._parts.append((subimage, spec.y, spec.width, spec.height,
                                    spec.x - spec.full_x, spec.y - spec.full_y, srgb))
                for c, name in enumerate(spec.channelnames):
                    layer, _, suffix = name.rpartition(".")
                    columns.setdefault(layer, []).append((suffix, subimage, c))
                subimage += 1
            # seek_subimage past the last one leaves an error message behind: retrieve it so
            # OpenImageIO does not print it at exit.
            _error(inp)
        except UnicodeDecodeError:  # a channel name or attribute of a corrupt header
            self.close()
            raise ImageError(f"{path}: its header holds names that are not text: the file is "
                             f"corrupt") from None
        except BaseException:
            self.close()
            raise
        if not columns:
            self.close()
            raise ImageError(f"{path}: the image has no channels")
        rank = {s: i for i, s in enumerate(_CHANNEL_ORDER)}
        self._columns = {layer: sorted(cols, key=lambda sc: rank.get(sc[0].upper(), len(rank)))
                         for layer, cols in columns.items()}
        self.channels = {layer: tuple(s for s, _, _ in cols)
                         for layer, cols in self._columns.items()}

    def rows(self, y0, y1, layers=None):
        """Display rows y0 … y1 − 1 (top first) of ``layers`` (default: all): layer →
        (y1 − y0, W, C) float32 (the layers may be views of one array); outside a subimage's
        data window, zeros (border renders). The file is read :data:`READ_BYTES` at a time,
        the channels of ``layers`` only."""
        layers = list(self._columns) if layers is None else list(layers)
        wanted = {}
        for layer in layers:
            for _, sub, c in self._columns[layer]:
                wanted.setdefault(sub, set()).add(c)
        w, n = self.size[0], y1 - y0
        bands = {}
        for subimage, y, width, height, dx, dy, srgb in self._parts:
            if subimage not in wanted:
                continue
            chans = sorted(wanted[subimage])
            c0, c1 = chans[0], chans[-1] + 1
            pick = [c - c0 for c in chans]
            i0, i1 = max(y0 - dy, 0), min(y1 - dy, height)    # data rows in the band
            xs, xe = max(dx, 0), min(dx + width, w)
            step = max(1, READ_BYTES // (4 * width * (c1 - c0)))
            if (dx, width, i0, i1) == (0, w, y0 - dy, y1 - dy) and n <= step:
                # the usual case: the band lies inside the data window and fits one read,
                # whose array is the band (no zeros to fill, no copy)
                out = self._scanlines(subimage, y + i0, y + i1, c0, c1).reshape(n, w, c1 - c0)
                index = {c: c - c0 for c in chans}
            else:
                out = np.zeros((n, w, len(chans)), dtype=np.float32)
                index = {c: k for k, c in enumerate(chans)}
                for a in range(i0, i1 if xe > xs else i0, step):
                    b = min(a + step, i1)
                    pixels = self._scanlines(subimage, y + a, y + b, c0, c1)
                    out[a + dy - y0:b + dy - y0, xs:xe] = \
                        pixels.reshape(b - a, width, c1 - c0)[:, xs - dx:xe - dx][..., pick]
            bands[subimage] = (srgb_decode(out) if srgb else out, index)
        return {layer: self._layer(bands, layer) for layer in layers}

    def _scanlines(self, subimage, a, b, c0, c1):
        """File rows a … b − 1 of channels c0 … c1 − 1 of ``subimage``, float32 (flat)."""
        pixels = self._inp.read_scanlines(subimage, 0, a, b, 0, c0, c1, _oiio().FLOAT)
        err = _error(self._inp)
        if pixels is None or err:
            raise ImageError(f"{self.path}: the image data is truncated or corrupt "
                             f"({_clean(err) or 'read failed'})")
        return np.asarray(pixels, dtype=np.float32)

    def _layer(self, bands, layer):
        """One layer's (n, W, C) from the subimages' bands: a view when its channels lie side
        by side in one subimage (a layer of an EXR usually does; copying 4 of 16 interleaved
        float32 channels costs numpy 20 times what 3 do), else gathered."""
        cols = [(sub, bands[sub][1][c]) for _, sub, c in self._columns[layer]]
        sub, first = cols[0]
        if all(s == sub and k == first + i for i, (s, k) in enumerate(cols)):
            return bands[sub][0][..., first:first + len(cols)]
        return np.ascontiguousarray(np.stack([bands[s][0][..., k] for s, k in cols], axis=2))

    def close(self):
        if self._inp is not None:
            self._inp.close()
            self._inp = None
            _error(_oiio())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_layers(path):
    """Every channel of every subimage of ``path``, grouped into layers, the whole image
    (within ``limits.MEMORY_CAP``).

    Returns (layers, channels, srgb): layer → (H, W, C) float32, layer → channel suffixes, and
    whether the values were display-encoded sRGB (decoded to linear here).
    """
    with ImageFile(path) as f:
        if (msg := limits.memory_refusal(f"{path}: reading its {f.size[0]}x{f.size[1]} pixels",
                                         f.need)) is not None:
            raise ImageError(msg)
        return f.rows(0, f.size[1]), f.channels, f.srgb


def _check_header(inp, path):
    """(display size, bytes to read the whole image) of an image from its headers, before any
    pixel is read: every subimage's display window the same size, each window at most
    :data:`limits.MAX_SIDE` pixels a side, at most :data:`MAX_CHANNELS` channels. Raises
    ImageError naming the file."""
    size, need, channels, subimage = None, 0, 0, 0
    while inp.seek_subimage(subimage, 0):
        spec = inp.spec()
        full = (spec.full_width or spec.width, spec.full_height or spec.height)
        for what, (w, h) in (("display window", full), ("data window", (spec.width,
                                                                          spec.height))):
            if max(w, h) > limits.MAX_SIDE or min(w, h) < 1:
                raise ImageError(f"{path}: its {what} is {w}x{h} pixels, outside 1 to "
                                 f"{limits.MAX_SIDE} a side: not a study render")
        if size is None:
            size = full
        elif full != size:
            raise ImageError(f"{path}: subimages differ in size ({size[0]}x{size[1]} and "
                             f"{full[0]}x{full[1]})")
        channels += spec.nchannels
        if channels > MAX_CHANNELS:
            raise ImageError(f"{path}: more than {MAX_CHANNELS} channels: not a study render")
        need += 4 * spec.nchannels * (spec.width * spec.height + full[0] * full[1])
        subimage += 1
    _error(inp)  # the seek past the last subimage leaves a message: clear it
    if size is None:
        raise ImageError(f"{path}: the image has no subimage")
    return size, need


def find_combined(layers, channels, path="image"):
    """The layer holding the beauty image, robust to Blender's naming.

    In order: a layer whose last name part is ``Combined`` (``ViewLayer.Combined``; the first
    in file order if several view layers were written), else the unnamed ``R, G, B`` layer
    (plain EXR, PNG), else ``Image``/``rgba``, else the only layer there is.
    """
    names = list(layers)
    for name in names:
        if name.rpartition(".")[2].lower() == "combined":
            return name
    if "" in layers and all(c in channels[""] for c in "RGB"):
        return ""
    for name in names:
        if name.rpartition(".")[2].lower() in ("image", "rgba", "composite"):
            return name
    if len(names) == 1:
        return names[0]
    raise ImageError(f"{path}: no Combined (R, G, B) layer; layers found: "
                     f"{', '.join(n or '(unnamed)' for n in names)}")


def _find_aovs(layers, combined):
    found = {}
    for name in layers:
        if name == combined:
            continue
        key = name.rpartition(".")[2].lower()
        if key in AOV_NAMES and key not in found:
            found[key] = name
    return found


def read_render(path):
    """Read a render (EXR, multilayer EXR as Blender writes it, PNG) → :class:`RenderImage`."""
    layers, channels, srgb = read_layers(path)
    combined = find_combined(layers, channels, path)
    image = RenderImage(path=Path(path), layers=layers, channels=channels, combined=combined,
                        srgb_decoded=srgb, aov_layers=_find_aovs(layers, combined))
    image.rgb  # noqa: B018 -- validate now: a combined layer without RGB is a bad input
    for name in image.aov_layers.values():
        _rgb_of(layers[name], channels[name], path, name)
    return image


class RenderFile(ImageFile):
    """A render open for reading band by band (:meth:`band`), its combined layer and the
    study's AOVs found and checked from the headers by :func:`read_render`'s rules; memory
    holds one band."""

    def __init__(self, path):
        super().__init__(path)
        try:
            self.combined = find_combined(self.channels, self.channels, self.path)
            self.aov_layers = _find_aovs(self.channels, self.combined)
            # R, G, B side by side (RGBA layers): a slice, so a band's colours are a view
            self._rgb = {layer: slice(i[0], i[0] + 3) if i == [i[0], i[0] + 1, i[0] + 2] else i
                         for layer in (self.combined, *self.aov_layers.values())
                         for i in [_rgb_index(self.channels[layer], self.path, layer)]}
        except BaseException:
            self.close()
            raise
        self.srgb_decoded = self.srgb

    def band(self, y0, y1):
        """(rgb, aovs) of display rows y0 … y1 − 1: (y1 − y0, W, 3) float32 linear RGB of the
        combined layer, and AOV name → (y1 − y0, W, 3) of those present."""
        layers = self.rows(y0, y1, {self.combined, *self.aov_layers.values()})
        return layers[self.combined][..., self._rgb[self.combined]], \
            {name: layers[layer][..., self._rgb[layer]] for name, layer in self.aov_layers.items()}


def header_attributes(path):
    """The metadata of ``path``'s first subimage, {attribute name: value} (e.g. the
    ``cycles.*`` stamps Blender writes into an EXR); {} when the file cannot be opened."""
    oiio = _oiio()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        _error(oiio)
        return {}
    try:
        return {attr.name: attr.value for attr in inp.spec().extra_attribs}
    finally:
        inp.close()


# ---------------------------------------------------------------------------------------------
# writing


def write_exr(path, image, aovs=None):
    """Write linear float32 RGB ``image`` (H, W, 3) as EXR, with AOVs as named channels.

    aovs : optional name → (H, W, 3) array, written as channels ``name.R``, ``name.G``,
        ``name.B`` (read back by :func:`read_render` as ``aovs[name]``).
    """
    image = _as_hwc(image, "image", path)
    with ExrWriter(path, image.shape[1], image.shape[0], tuple(aovs or ())) as out:
        out.write(image, aovs)


def write_png(path, image, *, encode=True):
    """Write an 8-bit PNG.

    image : (H, W, 3|4) float linear values, sRGB-encoded for viewing when ``encode`` (clipped to
        [0, 1]); or (H, W, 3|4) uint8 display values written as they are (heat-maps).
    """
    arr = _as_png_band(image, path)
    with PngWriter(path, arr.shape[1], arr.shape[0], arr.shape[2]) as out:
        out.write(arr, encode=encode)


def _as_hwc(arr, what, path):
    arr = np.asarray(arr)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ImageError(f"{path}: {what}: expected an (H, W, 3) array, got shape {arr.shape}")
    return arr


def _as_png_band(arr, path):
    arr = np.asarray(arr)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ImageError(f"{path}: expected an (H, W, 3) image, got shape {arr.shape}")
    return arr


@contextlib.contextmanager
def _quiet_stderr():
    """File descriptor 2 to /dev/null for a while (C libraries write there directly)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class BandWriter:
    """An image file written band by band, top to bottom (OpenImageIO scanlines), so memory
    holds one band whatever the image's size. It is written to a temporary file beside
    ``path`` and moved into place by :meth:`close` once complete, so a failed or interrupted
    write never leaves a half-written image where a good one was (nor anything at all: leaving
    the ``with`` block by an exception removes it)."""

    def __init__(self, path, spec):
        oiio = _oiio()
        self.path = path = Path(path)
        self.width, self.height = spec.width, spec.height
        self.y = 0
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ImageError(f"{path}: cannot create the folder {path.parent} "
                             f"({exc.strerror or exc})") from None
        if not os.access(path.parent, os.W_OK):
            raise ImageError(f"{path}: the folder {path.parent} is not writable")
        # a name of this write's own: two runs writing one folder at once never share it
        self._tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}-{secrets.token_hex(4)}"
                                   f"{path.suffix}")
        self._out = oiio.ImageOutput.create(str(self._tmp))
        if self._out is None:
            raise ImageError(f"{path}: cannot write this format ({_clean(_error(oiio))})")
        try:
            if not self._out.open(str(self._tmp), spec):
                self._fail()
        except BaseException:
            self.abort()
            raise

    def _fail(self, reason=None):
        reason = _clean(reason or _error(self._out)) or "write failed"
        raise ImageError(f"{self.path}: cannot write ({reason})")

    def _write(self, data):
        """Write the next rows, ``data`` (n, W, C) of the file's pixel type."""
        n = data.shape[0]
        if data.shape[1] != self.width or self.y + n > self.height:
            raise ImageError(f"{self.path}: a band of {data.shape[1]}x{n} pixels does not fit "
                             f"rows {self.y}… of the {self.width}x{self.height} image")
        try:
            ok = self._out.write_scanlines(self.y, self.y + n, 0, np.ascontiguousarray(data))
            err = _error(self._out)
            if not ok or err:
                self._fail(err)
        except BaseException:
            self.abort()
            raise
        self.y += n

    def close(self):
        """Finish the file and move it into place (every row must have been written)."""
        if self._out is None:
            return
        try:
            if self.y != self.height:
                raise ImageError(f"{self.path}: only {self.y} of {self.height} rows written")
            ok = self._out.close()
            err = _error(self._out)
            self._out = None
            if not ok or err:
                raise ImageError(f"{self.path}: cannot write ({_clean(err) or 'write failed'})")
            os.replace(self._tmp, self.path)
        except OSError as exc:
            raise ImageError(f"{self.path}: cannot write ({exc.strerror or exc})") from None
        finally:
            self.abort()

    def abort(self):
        """Give up: nothing is left behind (the temporary file removed)."""
        if self._out is not None:
            # closing a file with rows missing makes libpng complain on stderr (the command
            # line's one line is the error): the file is removed anyway
            with _quiet_stderr():
                self._out.close()
            self._out = None
        _error(_oiio())
        if self._tmp.exists():
            self._tmp.unlink()

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is None:
            self.close()
        else:
            self.abort()


class ExrWriter(BandWriter):
    """A linear float32 EXR (zip) of RGB and the AOVs ``aov_names`` (channels ``name.R``,
    ``name.G``, ``name.B``), written band by band: :meth:`write` (image, aovs) per band."""

    def __init__(self, path, width, height, aov_names=()):
        oiio = _oiio()
        self.aov_names = tuple(aov_names)
        names = ["R", "G", "B"] + [f"{a}.{c}" for a in self.aov_names for c in "RGB"]
        spec = oiio.ImageSpec(int(width), int(height), len(names), oiio.FLOAT)
        spec.channelnames = tuple(names)
        spec.attribute("compression", "zip")
        super().__init__(path, spec)

    def write(self, image, aovs=None):
        """The next rows: ``image`` (n, W, 3) and ``aovs`` name → (n, W, 3), any float dtype
        (stored as float32)."""
        image = _as_hwc(image, "image", self.path)
        h, w = image.shape[:2]
        planes = [image]
        for name in self.aov_names:
            arr = _as_hwc((aovs or {})[name], f"AOV {name!r}", self.path)
            if arr.shape[:2] != (h, w):
                raise ImageError(f"{self.path}: AOV {name!r} is {arr.shape[1]}x{arr.shape[0]}, "
                                 f"the image {w}x{h}")
            planes.append(arr)
        self._write(np.concatenate(planes, axis=2, dtype=np.float32))


class PngWriter(BandWriter):
    """An 8-bit sRGB PNG of ``channels`` (3 or 4) written band by band: :meth:`write`.
    ``compression``: zlib's level, 1 (fast) … 9 (small); default OpenImageIO's (6).
    ``filters``: libpng's row filters to try (png.h's flags); default libpng's choice."""

    def __init__(self, path, width, height, channels=3, compression=None, filters=None):
        oiio = _oiio()
        spec = oiio.ImageSpec(int(width), int(height), int(channels), oiio.UINT8)
        spec.attribute("oiio:ColorSpace", "sRGB")
        if compression is not None:
            spec.attribute("png:compressionLevel", int(compression))
        if filters is not None:
            spec.attribute("png:filter", int(filters))
        super().__init__(path, spec)

    def write(self, image, *, encode=True):
        """The next rows: float linear values, sRGB-encoded for viewing when ``encode``
        (clipped to [0, 1]), or uint8 display values written as they are."""
        arr = _as_png_band(image, self.path)
        if arr.dtype != np.uint8:
            arr = display_bytes(arr, encode)
        self._write(arr)
