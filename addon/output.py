"""Core film -> Blender RenderResult passes (one foreach_set per pass, float32, rows bottom to top)."""
import numpy as np


def film_window(b_scene, width, height, result):
    """(x0, y0) of the result's rectangle inside the full film, in Blender's bottom-up pixel coordinates.

    With a render border the result is clipped to it and may be smaller than the frame.
    """
    r = b_scene.render
    if r.use_border and (result.resolution_x, result.resolution_y) != (width, height):
        x0 = min(int(r.border_min_x * width), width - result.resolution_x)
        y0 = min(int(r.border_min_y * height), height - result.resolution_y)
        return max(x0, 0), max(y0, 0)
    return 0, 0


def write_combined(result, film, window=(0, 0)):
    """Write the film's pixel means as the Combined pass (RGBA, premultiplied). Alpha is 1 where geometry or the
    world is seen; with a transparent film it is the fraction of samples that hit geometry."""
    w, h = result.resolution_x, result.resolution_y
    x0, y0 = window
    rgba = film.combined_rgba()[::-1][y0:y0 + h, x0:x0 + w]   # film rows run top down, Blender's bottom up
    combined = result.layers[0].passes["Combined"]
    combined.rect.foreach_set(np.ascontiguousarray(rgba).ravel())


def write_passes(result, film, specs, window=(0, 0)):
    """Write every requested pass (passes.PassSpec) into the result's layer, one foreach_set each."""
    w, h = result.resolution_x, result.resolution_y
    x0, y0 = window
    layer = result.layers[0]
    for spec in specs:
        pixels = film.pass_pixels(spec.name)[::-1][y0:y0 + h, x0:x0 + w]
        layer.passes[spec.name].rect.foreach_set(np.ascontiguousarray(pixels, np.float32).ravel())
