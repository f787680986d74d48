"""Cameras for a window of another camera's image, with the same pixels (size, place, aspect):
a render border's crop, and the margin a pixel filter reaches beyond the frame.
"""

from __future__ import annotations

from dataclasses import replace

from . import transform


def window_camera(camera, x0, y0, width, height):
    """The camera whose image is the ``width`` × ``height`` pixels of ``camera``'s image from
    pixel (x0, y0) (counted from the bottom-left; may reach beyond the frame), with the same
    pixels (size, place, aspect): its pixel (x, y) is pixel (x0 + x, y0 + y) of ``camera``.
    The view plane (``transform.viewplane``) keeps its pixel size and moves its centre by the
    window's offset, through the fitted sensor and the shift."""
    w, h = transform.image_size(camera)
    aspx, aspy = camera.pixel_aspect_x, camera.pixel_aspect_y
    fit, sensor = camera.sensor_fit, camera.sensor_width
    if fit == "AUTO":
        fit = "HORIZONTAL" if aspx * w >= aspy * h else "VERTICAL"
    elif fit == "VERTICAL":
        sensor = camera.sensor_height
    ycor = aspy / aspx
    viewfac = w if fit == "HORIZONTAL" else ycor * h
    window = width if fit == "HORIZONTAL" else ycor * height
    scale = window / viewfac
    dx = camera.shift_x * viewfac + x0 + 0.5 * (width - w)
    dy = camera.shift_y * viewfac + ycor * (y0 + 0.5 * (height - h))
    return replace(camera, resolution_x=width, resolution_y=height, resolution_percentage=100,
                   sensor_fit=fit, sensor_width=sensor * scale, sensor_height=sensor * scale,
                   ortho_scale=camera.ortho_scale * scale, shift_x=dx / window,
                   shift_y=dy / window, border=None, crop_to_border=False)


def expanded_camera(camera, margin):
    """The camera with ``margin`` more pixels on every side of its image and the same pixels
    (size, place, aspect): image pixel (x, y) of ``camera`` is pixel (x + margin, y + margin)
    of the result. For the samples a pixel filter takes beyond the frame."""
    w, h = transform.image_size(camera)
    return window_camera(camera, -margin, -margin, w + 2 * margin, h + 2 * margin)

