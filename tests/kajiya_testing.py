"""Helpers shared by the add-on tests: EXR reading and rendering through bpy."""
import pathlib

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]


def node_tree(b_id):
    """The shader node tree of a new Material, World or Light on every Blender (4.x makes none until use_nodes)."""
    import addon_loader
    return addon_loader.compat().ensure_node_tree(b_id)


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


CYCLES_MATCHED = {
    "device": "CPU", "pixel_filter_type": "BOX", "filter_width": 1.0, "use_denoising": False,
    "use_adaptive_sampling": False, "sample_clamp_direct": 0.0, "sample_clamp_indirect": 0.0,
    "light_sampling_threshold": 0.0, "blur_glossy": 0.0, "use_guiding": False, "sampling_pattern": "TABULATED_SOBOL",
    # only max_bounces truncates, as in Kajiya: Cycles' per-kind defaults (diffuse 4, glossy 4) cut paths earlier
    "diffuse_bounces": 1024, "glossy_bounces": 1024, "transmission_bounces": 1024, "volume_bounces": 1024,
    "transparent_max_bounces": 1024,
}


def render_cycles(scene, path, samples, seed=0, max_bounces=None):
    """Render ``scene`` with Cycles as a plain path tracer (box filter, no denoising/adaptive/clamping)."""
    old = scene.render.engine
    scene.render.engine = 'CYCLES'
    for key, value in CYCLES_MATCHED.items():
        setattr(scene.cycles, key, value)
    scene.cycles.samples, scene.cycles.seed = samples, seed
    if max_bounces is not None:
        scene.cycles.max_bounces = max_bounces
    try:
        return render_to_exr(scene, path)
    finally:
        scene.render.engine = old


def open_with_kajiya(name, samples=2):
    """Open blend_scenes/<name>.blend with Kajiya selected at ``samples`` spp; returns the scene."""
    import bpy
    bpy.ops.wm.open_mainfile(filepath=str(REPO / "blend_scenes" / f"{name}.blend"))
    scene = bpy.context.scene
    scene.render.engine = 'KAJIYA'
    scene.kajiya.samples = samples
    return scene
