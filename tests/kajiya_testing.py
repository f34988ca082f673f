"""Helpers shared by the add-on tests: EXR reading and rendering through bpy."""
import pathlib

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]


def read_exr(path):
    """(H, W, C) float64 array of an EXR's first part, rows top to bottom; channels RGB(A) in order."""
    import OpenEXR
    with OpenEXR.File(str(path)) as f:
        channels = f.channels()
        for name in ("RGBA", "RGB"):
            if name in channels:
                return np.asarray(channels[name].pixels, np.float64)
        return np.stack([np.asarray(channels[c].pixels, np.float64) for c in "RGB"], axis=-1)


def render_to_exr(scene, path):
    """Render ``scene`` with its engine through bpy.ops.render.render and return the EXR it wrote (H, W, C)."""
    import bpy
    settings = scene.render.image_settings
    settings.file_format = 'OPEN_EXR'
    settings.color_depth = '32'
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    # Exceptions inside render() are printed and swallowed by Blender: the file is the proof.
    assert pathlib.Path(path).exists(), "the render wrote no image"
    return read_exr(path)
