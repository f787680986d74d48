"""Image files through OpenImageIO: renders in (EXR, multilayer EXR, PNG), references out.

OpenImageIO is imported inside the functions, never at module import: Blender-side code may
import ``blender_phong`` packages, and PyPI's OpenImageIO must never load into a bpy process
(its TypeDesc clashes with Blender's bundled copy; see docs/architecture.md).

Arrays are (H, W, C) float32, top row first (OpenImageIO's order), linear RGB unless a function
says otherwise. Every failure to read or write a file raises :class:`ImageError` naming the file.
"""

from __future__ import annotations

import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import limits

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
    if all(c in channels for c in "RGB"):
        return arr[..., [channels.index(c) for c in "RGB"]]
    name = f"layer {layer!r}" if layer else "the image"
    if len(channels) == 1 and channels[0].upper() in _NOT_COLOUR:
        raise ImageError(f"{path}: {name} holds {_NOT_COLOUR[channels[0].upper()]} (channel "
                         f"{channels[0]}), not a colour render: give the render with its R, G, "
                         f"B channels")
    if len(channels) == 1:  # a grey image (Y): the same value in R, G and B
        return np.repeat(arr, 3, axis=2)
    raise ImageError(f"{path}: {name} has channels {', '.join(channels)}, expected R, G, B")


def read_layers(path):
    """Every channel of every subimage of ``path``, grouped into layers.

    Returns (layers, channels, srgb): layer → (H, W, C) float32, layer → channel suffixes, and
    whether the values were display-encoded sRGB (decoded to linear here). Blender 4.5 writes a
    multilayer EXR as one part with all passes; 5.x writes one part per pass: both are read.
    """
    oiio = _oiio()
    path = Path(path)
    if not path.exists():
        raise ImageError(f"{path}: no such image file")
    if path.is_dir():
        raise ImageError(f"{path}: is a folder, expected an image file")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        reason = _clean(_error(oiio)) or "unknown format"
        raise ImageError(f"{path}: cannot read as an image ({reason})")
    columns = {}  # layer → list of (suffix, (H, W) array)
    size = None
    srgb = False
    try:
        size = _check_header(inp, path)
        subimage = 0
        while inp.seek_subimage(subimage, 0):
            spec = inp.spec()
            pixels = inp.read_image(subimage, 0, 0, spec.nchannels, oiio.FLOAT)
            err = _error(inp)
            if pixels is None or err:
                raise ImageError(f"{path}: the image data is truncated or corrupt "
                                 f"({_clean(err) or 'read failed'})")
            pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width,
                                                                  spec.nchannels)
            pixels = _place_in_display_window(pixels, spec, size)
            colorspace = spec.get_string_attribute("oiio:ColorSpace", "").lower()
            if spec.format.basetype in (oiio.UINT8, oiio.UINT16) and "linear" not in colorspace:
                # 8/16-bit files are display-encoded (PNG's default is sRGB); compare in linear.
                pixels = srgb_decode(pixels)
                srgb = True
            for c, name in enumerate(spec.channelnames):
                layer, _, suffix = name.rpartition(".")
                columns.setdefault(layer, []).append((suffix, pixels[..., c]))
            subimage += 1
        # seek_subimage past the last one leaves an error message behind: retrieve it so
        # OpenImageIO does not print it at exit.
        _error(inp)
    except UnicodeDecodeError:  # a channel name or attribute of a corrupt header
        raise ImageError(f"{path}: its header holds names that are not text: the file is "
                         f"corrupt") from None
    finally:
        inp.close()
        _error(oiio)
    if not columns:
        raise ImageError(f"{path}: the image has no channels")
    layers, channels = {}, {}
    for layer, cols in columns.items():
        rank = {s: i for i, s in enumerate(_CHANNEL_ORDER)}
        cols = sorted(cols, key=lambda sc: rank.get(sc[0].upper(), len(rank)))
        channels[layer] = tuple(s for s, _ in cols)
        layers[layer] = np.ascontiguousarray(np.stack([a for _, a in cols], axis=2))
    return layers, channels, srgb


def _check_header(inp, path):
    """The display size of an image from its headers, before any pixel is read: every
    subimage's display window the same size, each window at most :data:`limits.MAX_SIDE`
    pixels a side, and all the float32 pixels (data windows and the display windows they are
    placed in) within the memory available. Raises ImageError naming the file."""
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
    if (msg := limits.memory_refusal(f"{path}: reading its {size[0]}x{size[1]} pixels",
                                     need)) is not None:
        raise ImageError(msg)
    return size


def _place_in_display_window(pixels, spec, size):
    """EXR data windows may be smaller than the image (border renders): pad with zeros."""
    w, h = size
    x0, y0 = spec.x - spec.full_x, spec.y - spec.full_y
    if (x0, y0, spec.width, spec.height) == (0, 0, w, h):
        return pixels
    out = np.zeros((h, w, pixels.shape[2]), dtype=np.float32)
    xs, ys = max(x0, 0), max(y0, 0)
    xe, ye = min(x0 + spec.width, w), min(y0 + spec.height, h)
    if xe > xs and ye > ys:
        out[ys:ye, xs:xe] = pixels[ys - y0:ye - y0, xs - x0:xe - x0]
    return out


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
# colour encoding


def srgb_encode(linear):
    """Linear → sRGB display values (IEC 61966-2-1), clipped to [0, 1]; NaN → 0. Same shape."""
    x = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def srgb_decode(encoded):
    """sRGB display values in [0, 1] → linear (IEC 61966-2-1). Same shape and dtype."""
    x = np.asarray(encoded)
    lin = np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))
    return lin.astype(x.dtype, copy=False)


# ---------------------------------------------------------------------------------------------
# writing


def write_exr(path, image, aovs=None):
    """Write linear float32 RGB ``image`` (H, W, 3) as EXR, with AOVs as named channels.

    aovs : optional name → (H, W, 3) array, written as channels ``name.R``, ``name.G``,
        ``name.B`` (read back by :func:`read_render` as ``aovs[name]``).
    """
    image = _as_hwc(image, "image", path)
    h, w = image.shape[:2]
    names = ["R", "G", "B"]
    planes = [image]
    for name, arr in (aovs or {}).items():
        arr = _as_hwc(arr, f"AOV {name!r}", path)
        if arr.shape[:2] != (h, w):
            raise ImageError(f"{path}: AOV {name!r} is {arr.shape[1]}x{arr.shape[0]}, "
                             f"the image {w}x{h}")
        names += [f"{name}.R", f"{name}.G", f"{name}.B"]
        planes.append(arr)
    data = np.ascontiguousarray(np.concatenate(planes, axis=2), dtype=np.float32)
    oiio = _oiio()
    spec = oiio.ImageSpec(w, h, len(names), oiio.FLOAT)
    spec.channelnames = tuple(names)
    spec.attribute("compression", "zip")
    _write(path, spec, data)


def write_png(path, image, *, encode=True):
    """Write an 8-bit PNG.

    image : (H, W, 3|4) float linear values, sRGB-encoded for viewing when ``encode`` (clipped to
        [0, 1]); or (H, W, 3|4) uint8 display values written as they are (heat-maps).
    """
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ImageError(f"{path}: expected an (H, W, 3) image, got shape {arr.shape}")
    if arr.dtype != np.uint8:
        if encode:
            arr = srgb_encode(arr)
        arr = np.round(np.clip(np.nan_to_num(arr, nan=0.0), 0.0, 1.0) * 255).astype(np.uint8)
    oiio = _oiio()
    h, w, c = arr.shape
    spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
    spec.attribute("oiio:ColorSpace", "sRGB")
    _write(path, spec, np.ascontiguousarray(arr))


def _as_hwc(arr, what, path):
    arr = np.asarray(arr)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ImageError(f"{path}: {what}: expected an (H, W, 3) array, got shape {arr.shape}")
    return arr


def _write(path, spec, data):
    """Write through a temporary file beside ``path`` so a failed write never leaves a
    half-written image where a good one was."""
    oiio = _oiio()
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ImageError(f"{path}: cannot create the folder {path.parent} "
                         f"({exc.strerror or exc})") from None
    if not os.access(path.parent, os.W_OK):
        raise ImageError(f"{path}: the folder {path.parent} is not writable")
    # a name of this write's own: two runs writing one folder at once never share it
    tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}-{secrets.token_hex(4)}"
                         f"{path.suffix}")
    out = oiio.ImageOutput.create(str(tmp))
    if out is None:
        raise ImageError(f"{path}: cannot write this format ({_clean(_error(oiio))})")
    try:
        ok = out.open(str(tmp), spec) and out.write_image(data)
        err = _error(out)
        ok = out.close() and ok
        if not ok or err:
            reason = _clean(err or _error(out)) or "write failed"
            raise ImageError(f"{path}: cannot write ({reason})")
        os.replace(tmp, path)
    except OSError as exc:
        raise ImageError(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        _error(oiio)
        if tmp.exists():
            tmp.unlink()
