"""Compose study renders side by side into one labelled PNG, inside the Blender process.

Pixels go through numpy (tiling, the sRGB transfer for display); the labels are drawn with
Blender's own font engine (``blf`` bound to an ``imbuf`` image), which works headless. The
EXRs themselves are never stamped: they stay exact for Verify.
"""

import os

import bpy
import numpy as np

from blender_phong.imageio import srgb_encode

from . import environment

#: Gap between tiles and margin around them, in pixels.
GAP = 8
#: Background grey of the sheet (display-referred, 0..1).
BACKGROUND = 0.12


def read_layers(path):
    """A study render.exr's passes: {'Combined': (H, W, 4), 'ambient': (H, W, 3), ...},
    float32, linear, top row first (alpha only when the file has it; AOVs those present).

    Read with the evaluator's own reader (``blender_phong.imageio``: Blender 4.5's one-part and
    5.x's multi-part EXRs), through whichever OpenImageIO this Blender offers
    (:func:`environment.imageio`). bpy's image API cannot read a multilayer EXR's pixels.
    """
    imageio = environment.imageio()
    image = imageio.read_render(path)
    layer, channels = image.layers[image.combined], image.channels[image.combined]
    layers = {"Combined": np.ascontiguousarray(
        layer[..., [channels.index(c) for c in "RGBA" if c in channels]])}
    layers.update(image.aovs)
    return layers


def load_linear_rgb(path):
    """A study render's combined pass as a top-down (H, W, 3) float32 array of linear RGB."""
    return np.ascontiguousarray(read_layers(path)["Combined"][:, :, :3])


def label_height(tile_height):
    """Height (px) of the label band above each tile: readable at small and large sizes."""
    return max(20, tile_height // 10)


def grid(rows, band, title_band=0):
    """The one sheet layout (Render Comparison's and the demos'): rows of tiles, each row left
    to right, ``GAP`` between tiles and around them, a label band of ``band`` px above every
    row's tiles and a title band of ``title_band`` px above the first row.

    rows : lists of top-down (H, W, 3) linear arrays; tiles of different sizes are top-aligned
    Returns (sheet, origins): the top-down (H, W, 3) display-referred sheet (sRGB) and, per row,
    each tile's top-left (x, y).
    """
    heights = [max(t.shape[0] for t in row) for row in rows]
    width = max(GAP + sum(t.shape[1] + GAP for t in row) for row in rows)
    height = GAP + title_band + sum(band + h + GAP for h in heights)
    sheet = np.full((height, width, 3), BACKGROUND, dtype=np.float32)
    origins = []
    y = GAP + title_band + band
    for row, h in zip(rows, heights):
        x, row_origins = GAP, []
        for tile in row:
            sheet[y:y + tile.shape[0], x:x + tile.shape[1]] = srgb_encode(tile)
            row_origins.append((x, y))
            x += tile.shape[1] + GAP
        origins.append(row_origins)
        y += h + GAP + band
    return sheet, origins


def compose(tiles, lines=1):
    """Lay ``tiles`` (top-down (H, W, 3) linear arrays) out left to right (:func:`grid`), with
    room for ``lines`` lines of label above each.

    Returns (sheet, origins, band): the top-down (H, W, 3) display-referred sheet, each tile's
    top-left (x, y) and the label band height. Tiles of different sizes are top-aligned.
    """
    band = lines * label_height(max(t.shape[0] for t in tiles))
    sheet, origins = grid([tiles], band)
    return sheet, origins[0], band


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


def draw_texts(path, texts, colour=(0.95, 0.95, 0.95, 1.0)):
    """Draw lines of text onto the PNG at ``path`` with Blender's font engine (``blf`` bound to
    an ``imbuf`` image, which works headless), in place.

    texts : (text, x, y_top, max_width, size) items, in pixels from the image's top-left: the
        text's top edge at ``y_top``, its baseline ``size`` below, shrunk from ``size`` (down to
        6 px) until it fits ``max_width``. The sheets of the demos and of Render Comparison both
        draw their labels here.
    """
    import blf
    import imbuf
    font = 0
    ib = imbuf.load(path)
    if ib is None:
        raise OSError(f"cannot read back the image '{path}' to label it")
    try:
        height = ib.size[1]
        with blf.bind_imbuf(font, ib):
            blf.color(font, *colour)
            for text, x, y_top, max_width, size in texts:
                text = text.replace("ᵀ", "^T")  # Blender's UI font has no superscript T
                fit = size
                blf.size(font, fit)
                while fit > 6 and blf.dimensions(font, text)[0] > max_width:
                    fit -= 1
                    blf.size(font, fit)
                # blf counts y from the bottom row.
                blf.position(font, x, height - y_top - size, 0)
                blf.draw_buffer(font, text)
        imbuf.write(ib, filepath=path)
    finally:
        ib.free()


def write_comparison(tiles, path):
    """Write ``tiles`` — (linear (H, W, 3) array, label) pairs, a label one string or a tuple
    of lines — as one labelled PNG."""
    images = [t for t, _ in tiles]
    labels = [(label,) if isinstance(label, str) else tuple(label) for _, label in tiles]
    lines = max(len(label) for label in labels)
    sheet, origins, band = compose(images, lines)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    save_png(sheet, path)
    row = band // lines
    size = max(10, int(row * 0.6))
    # Each line sits in its row of the band above its tile, its baseline half the spare
    # height above the row's bottom.
    baseline_gap = (row - size) // 2
    draw_texts(path, [(text, x + 2, y - band + k * row + (row - baseline_gap - size),
                       image.shape[1] - 4, size)
                      for label, (x, y), image in zip(labels, origins, images)
                      for k, text in enumerate(label)],
               colour=(1.0, 1.0, 1.0, 1.0))
    return path
