"""Shared fixtures. Core tests use plain NumPy scenes; add-on tests run through the bpy module in this process
(one bpy per process), with the repository loaded as the extension by tools/addon_loader.py."""
import json
import pathlib
import sys

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
SCENES = REPO / "blend_scenes"
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))
sys.path.insert(0, str(REPO / "tests" / "core"))


@pytest.fixture(scope="session")
def kajiya():
    """The extension, imported from this repository and registered in this process's bpy."""
    import addon_loader
    return addon_loader.register("kajiya")


@pytest.fixture
def open_scene(kajiya):
    """Open blend_scenes/<name>.blend; returns (bpy scene, sidecar dict)."""
    import bpy

    def _open(name):
        bpy.ops.wm.open_mainfile(filepath=str(SCENES / f"{name}.blend"))
        with open(SCENES / f"{name}.json") as fh:
            return bpy.context.scene, json.load(fh)
    return _open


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
