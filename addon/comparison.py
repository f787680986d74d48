"""Compose study renders side by side into one labelled PNG, inside the Blender process.

Pixels go through numpy (tiling, the sRGB transfer for display); the labels are drawn with
Blender's own font engine (``blf`` bound to an ``imbuf`` image), which works headless. The
EXRs themselves are never stamped: they stay exact for Verify.
"""

import os

import bpy
import numpy as np

#: Gap between tiles and margin around them, in pixels.
GAP = 8
#: Background grey of the sheet (display-referred, 0..1).
BACKGROUND = 0.12


def _blender_openimageio():
    """Blender's own OpenImageIO module, refusing any other.

    bpy's image API cannot read a multilayer EXR's pixels (it reports "no image data"), so
    the render is read with the OpenImageIO Blender ships. PyPI's build is ABI-incompatible with
    bpy in one process, so only the copy inside Blender's own folder is accepted.
    """
    import importlib.util
    local = os.path.realpath(bpy.utils.resource_path("LOCAL"))
    spec = importlib.util.find_spec("OpenImageIO")
    origin = os.path.realpath(spec.origin) if spec is not None and spec.origin else ""
    if not origin.startswith(local + os.sep):
        raise RuntimeError("Blender's bundled OpenImageIO is not the one on sys.path "
                           f"(found {origin or 'none'}): start Blender work through "
                           "blender_phong.blender_runner, which puts it first")
    import OpenImageIO
    return OpenImageIO


def read_layers(path):
    """A study render.exr's passes, read with Blender's bundled OpenImageIO:
    {'Combined': (H, W, 4), 'ambient': (H, W, 3), ...}, float32, linear, top row first.

    Blender 4.5 writes one part with "<layer>.<pass>.<channel>" channels; Blender 5.x writes
    one part (subimage) per pass. Both are read; a plain single-layer EXR gives Combined.
    """
    if not os.path.isfile(path):
        raise FileNotFoundError(f"the study render '{path}' was not written")
    oiio = _blender_openimageio()
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise OSError(f"cannot read the study render '{path}': {oiio.geterror()}")
    names, planes = [], []
    try:
        sub = 0
        while inp.seek_subimage(sub, 0):
            spec = inp.spec()
            names += list(spec.channelnames)
            planes.append(np.asarray(inp.read_image(sub, 0, 0, spec.nchannels, "float"),
                                     dtype=np.float32).reshape(spec.height, spec.width, -1))
            sub += 1
    finally:
        inp.close()
    pixels = np.concatenate(planes, axis=2)
    layers = {}
    for pass_name, channels in (("Combined", "RGBA"), ("ambient", "RGB"), ("diffuse", "RGB"),
                                ("specular", "RGB")):
        index = [next((i for i, n in enumerate(names)
                       if n.endswith(f"{pass_name}.{c}")
                       or (pass_name == "Combined" and n == c)), None) for c in channels]
        if pass_name == "Combined" and None in index[:3]:
            raise OSError(f"the study render '{path}' has no Combined pass (channels: {names})")
        if None in index[3:]:        # no alpha channel: opaque
            index = index[:3]
        if None not in index:
            layers[pass_name] = np.ascontiguousarray(pixels[:, :, index])
    return layers


def load_linear_rgb(path):
    """A study render's combined pass as a top-down (H, W, 3) float32 array of linear RGB."""
    return np.ascontiguousarray(read_layers(path)["Combined"][:, :, :3])


def srgb_encode(linear):
    """The sRGB transfer function on linear values clipped to [0, 1] (display only)."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def label_height(tile_height):
    """Height (px) of the label band above each tile: readable at small and large sizes."""
    return max(20, tile_height // 10)


def compose(tiles):
    """Lay ``tiles`` (top-down (H, W, 3) linear arrays) out left to right.

    Returns (sheet, origins, band): the top-down (H, W, 3) display-referred sheet, each tile's
    top-left (x, y) and the label band height. Tiles of different sizes are top-aligned.
    """
    band = label_height(max(t.shape[0] for t in tiles))
    height = GAP + band + max(t.shape[0] for t in tiles) + GAP
    width = GAP + sum(t.shape[1] + GAP for t in tiles)
    sheet = np.full((height, width, 3), BACKGROUND, dtype=np.float32)
    origins = []
    x = GAP
    for tile in tiles:
        y = GAP + band
        sheet[y:y + tile.shape[0], x:x + tile.shape[1]] = srgb_encode(tile)
        origins.append((x, y))
        x += tile.shape[1] + GAP
    return sheet, origins, band


def save_png(sheet, path):
    """Save an (H, W, 3) sheet of display values in [0, 1] (top row first) as an 8-bit PNG
    through a temporary Blender image."""
    height, width, _ = sheet.shape
    rgba = np.ones((height, width, 4), dtype=np.float32)
    rgba[..., :3] = sheet
    # A byte image's pixels are already display values: no colour conversion on save.
    image = bpy.data.images.new("Phong Study Comparison", width, height, alpha=False,
                                float_buffer=False)
    try:
        image.pixels.foreach_set(rgba[::-1].ravel())
        image.filepath_raw = path
        image.file_format = "PNG"
        image.save()
    finally:
        bpy.data.images.remove(image)


def _draw_labels(path, labels, origins, widths, band, sheet_height):
    import blf
    import imbuf
    font = 0
    size = max(10, int(band * 0.6))
    ib = imbuf.load(path)
    try:
        with blf.bind_imbuf(font, ib):
            blf.color(font, 1.0, 1.0, 1.0, 1.0)
            for text, (x, y_top), width in zip(labels, origins, widths):
                # Shrink the text until it fits its tile, down to a still legible size.
                fit = size
                blf.size(font, fit)
                while fit > 6 and blf.dimensions(font, text)[0] > width - 4:
                    fit -= 1
                    blf.size(font, fit)
                # blf measures y from the bottom row; the band sits just above the tile.
                baseline = sheet_height - y_top + (band - size) // 2
                blf.position(font, x + 2, baseline, 0)
                blf.draw_buffer(font, text)
        imbuf.write(ib, filepath=path)
    finally:
        ib.free()


def write_comparison(tiles, path):
    """Write ``tiles`` — (linear (H, W, 3) array, label) pairs — as one labelled PNG."""
    images = [t for t, _ in tiles]
    labels = [label for _, label in tiles]
    sheet, origins, band = compose(images)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    save_png(sheet, path)
    _draw_labels(path, labels, origins, [t.shape[1] for t in images], band, sheet.shape[0])
    return path
