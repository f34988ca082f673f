"""Helpers shared by the reference scripts (make_cycles_refs.py, make_light_refs.py, make_textured_refs.py).

Cycles runs on the CPU with the settings stored in ``blend_scenes/<name>.json`` ("cycles"); each render is written by
``bpy.ops.render.render(write_still=True)`` as a float32 EXR to a temporary folder (in background mode the Render
Result holds no pixels) and read back with OpenEXR. Arrays are (height, width, 3), row 0 = top of the picture.
"""
import glob
import json
import os
import tempfile
import time

import bpy
import numpy as np
import OpenEXR

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENES_DIR = os.path.join(REPO, "blend_scenes")
NOT_CYCLES_KEYS = {"seeds", "max_bounces_series"}  # sidecar keys that drive the scripts, not scene.cycles


def load_sidecar(name):
    with open(os.path.join(SCENES_DIR, name + ".json")) as f:
        return json.load(f)


def store_measured(name, measured):
    """Write the "cycles_measured" block into blend_scenes/<name>.json, keeping everything else."""
    sidecar = load_sidecar(name)
    sidecar["cycles_measured"] = measured
    with open(os.path.join(SCENES_DIR, name + ".json"), "w") as f:
        json.dump(sidecar, f, indent=2)
        f.write("\n")


def open_scene(name, sidecar, not_cycles_keys=()):
    """Open blend_scenes/<name>.blend and apply the sidecar's Cycles settings (but NOT_CYCLES_KEYS and
    ``not_cycles_keys``) and a float32 EXR output."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(SCENES_DIR, name + ".blend"))
    scene = bpy.context.scene
    scene.render.engine = 'CYCLES'
    skipped = NOT_CYCLES_KEYS | set(not_cycles_keys)
    for key, value in sidecar["cycles"].items():
        if key not in skipped:
            setattr(scene.cycles, key, value)
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):      # 5.x keeps multilayer apart from the format; 4.x has no media_type
        settings.media_type = 'IMAGE'
    settings.file_format = 'OPEN_EXR'
    settings.color_mode = 'RGB'
    settings.color_depth = '32'
    settings.exr_codec = 'ZIP'
    scene.render.use_file_extension = True
    return scene


def render_rgb(scene, tmpdir, tag):
    """Render the scene with Cycles; return (RGB float64 array (h, w, 3), top row first; wall seconds)."""
    scene.render.filepath = os.path.join(tmpdir, tag + "_")
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    seconds = time.perf_counter() - start
    paths = glob.glob(os.path.join(tmpdir, tag + "_*.exr"))
    if len(paths) != 1:
        raise RuntimeError(f"expected one EXR for {tag}, found {paths}")
    exr = OpenEXR.File(paths[0], separate_channels=True)
    channels = exr.channels()
    rgb = np.stack([channels[c].pixels for c in "RGB"], axis=-1).astype(np.float64)
    os.remove(paths[0])
    if not np.all(np.isfinite(rgb)):
        raise RuntimeError(f"{tag}: non-finite pixels")
    return rgb, seconds


def render_seeds(scene, name, seeds, tmpdir, grey=False):
    """Render once per seed; return (renders, seconds per seed, per-pixel mean, standard error of that mean).
    The log shows each render's image mean per channel, or as one number with ``grey``."""
    renders, seconds = [], []
    for seed in seeds:
        scene.cycles.seed = seed
        rgb, dt = render_rgb(scene, tmpdir, f"{name}_seed{seed}")
        renders.append(rgb)
        seconds.append(round(dt, 2))
        image_mean = f"{rgb.mean():.5f}" if grey else rgb.mean(axis=(0, 1)).round(4)
        print(f"  {name} seed {seed}: {scene.cycles.samples} spp in {dt:.1f} s, image mean {image_mean}")
    stack = np.stack(renders)  # (K, h, w, 3)
    mean = stack.mean(axis=0)
    stderr = stack.std(axis=0, ddof=1) / np.sqrt(len(seeds))  # standard error of the per-pixel mean
    return renders, seconds, mean, stderr


def write_reference(out_rel, comment, script, mean, stderr, extra_channels=None):
    """Write REPO/<out_rel>: R, G, B (float32, the mean), stderr.R/G/B (half) and ``extra_channels`` as given,
    ZIP-compressed scanlines; the header names the Blender and ``script``. Returns the absolute path."""
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        "comment": comment,
        "software": f"Blender {bpy.app.version_string} (bpy module), {script}",
    }
    channels = {c: np.ascontiguousarray(mean[..., i], np.float32) for i, c in enumerate("RGB")}
    channels.update({f"stderr.{c}": np.ascontiguousarray(stderr[..., i], np.float16) for i, c in enumerate("RGB")})
    channels.update(extra_channels or {})
    out = os.path.join(REPO, out_rel)
    OpenEXR.File(header, channels).write(out)
    return out


def save_preview(rgb, path):
    """Clip to [0, 1], sRGB-encode and save a PNG through a byte bpy image (whose pixels are bottom row first)."""
    h, w, _ = rgb.shape
    x = np.clip(rgb, 0.0, 1.0)
    encoded = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    rgba = np.concatenate([encoded, np.ones((h, w, 1))], axis=-1)[::-1]
    image = bpy.data.images.new("preview", w, h, alpha=False)
    image.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
    image.filepath_raw = path
    image.file_format = 'PNG'
    image.save()
    bpy.data.images.remove(image)
    print(f"  preview {path}")


def run(argv, names, make, prefix):
    """The scripts' command line: ``[scene ...] [--preview DIR]``; ``make(name, tmpdir, preview_dir)`` renders one
    scene (all of ``names`` when none is named) and returns its seconds of rendering."""
    preview_dir = None
    if "--preview" in argv:
        i = argv.index("--preview")
        preview_dir = os.path.abspath(argv[i + 1])
        os.makedirs(preview_dir, exist_ok=True)
        argv = argv[:i] + argv[i + 2:]
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=prefix) as tmpdir:
        for name in argv or names:
            print(f"{name}: {make(name, tmpdir, preview_dir):.1f} s of rendering")
    print(f"total {time.perf_counter() - start:.1f} s")
