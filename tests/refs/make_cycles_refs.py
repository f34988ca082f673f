"""Render Cycles references for Kajiya's test scenes and record the measured values in their sidecars.

Run from the repository root (after blend_scenes/build_scenes.py):

    .venv/bin/python tests/refs/make_cycles_refs.py [scene ...] [--preview DIR]

Cycles runs on the CPU as a plain path tracer with the settings stored in ``blend_scenes/<name>.json``
("cycles": box filter one pixel wide, no denoising, no adaptive sampling, no clamping, fixed seeds).
Each render is written by ``bpy.ops.render.render(write_still=True)`` as a float32 EXR to a temporary folder
(in background mode the Render Result holds no pixels) and read back with OpenEXR.

- cornell_box, spheres: K independent seeds -> tests/refs/cornell_box_cycles.exr with the per-pixel mean (R, G, B,
  float32) and the standard error of that mean over the seeds (stderr.R, stderr.G, stderr.B, half).
- furnace: mean and extremes over the sphere and background pixels named by the sidecar's pixel classes.
- closed_box: the pixel values for each max_bounces in the series, and the bounce convention they confirm.

Results go into the sidecar's "cycles_measured" block. Arrays are (height, width, 3), row 0 = top of the picture.
``--preview DIR`` also saves clipped sRGB PNGs of the renders for viewing.
"""

import glob
import json
import os
import sys
import tempfile
import time

import bpy
import numpy as np
import OpenEXR

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENES_DIR = os.path.join(REPO, "blend_scenes")
NOT_CYCLES_KEYS = {"seeds", "max_bounces_series"}  # sidecar keys that drive this script, not scene.cycles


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


def open_scene(name, sidecar):
    """Open blend_scenes/<name>.blend and apply the sidecar's Cycles settings and a float32 EXR output."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(SCENES_DIR, name + ".blend"))
    scene = bpy.context.scene
    scene.render.engine = 'CYCLES'
    for key, value in sidecar["cycles"].items():
        if key not in NOT_CYCLES_KEYS:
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


def make_cornell_box(tmpdir, preview_dir):
    return make_seed_mean("cornell_box", tmpdir, preview_dir)


def make_spheres(tmpdir, preview_dir):
    return make_seed_mean("spheres", tmpdir, preview_dir)


def make_seed_mean(name, tmpdir, preview_dir):
    """Mean and standard error over K independent seeds, written as the reference EXR."""
    sidecar = load_sidecar(name)
    scene = open_scene(name, sidecar)
    seeds, spp = sidecar["cycles"]["seeds"], scene.cycles.samples
    renders, seconds = [], []
    for seed in seeds:
        scene.cycles.seed = seed
        rgb, dt = render_rgb(scene, tmpdir, f"{name}_seed{seed}")
        renders.append(rgb)
        seconds.append(round(dt, 2))
        print(f"  {name} seed {seed}: {spp} spp in {dt:.1f} s, image mean {rgb.mean(axis=(0, 1)).round(4)}")
    stack = np.stack(renders)  # (K, h, w, 3)
    mean = stack.mean(axis=0)
    stderr = stack.std(axis=0, ddof=1) / np.sqrt(len(seeds))  # standard error of the per-pixel mean

    out_rel = sidecar["reference"]
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        "comment": f"Cycles reference for blend_scenes/{name}.blend: mean of {len(seeds)} seeds {seeds} x {spp} spp "
                   f"(CPU, box filter 1 px, max_bounces {scene.cycles.max_bounces}, no denoising/adaptive/clamp); "
                   "stderr.* = standard error of the mean over the seeds",
        "software": f"Blender {bpy.app.version_string} (bpy module), tests/refs/make_cycles_refs.py",
    }
    channels = {c: np.ascontiguousarray(mean[..., i], np.float32) for i, c in enumerate("RGB")}
    channels.update({f"stderr.{c}": np.ascontiguousarray(stderr[..., i], np.float16) for i, c in enumerate("RGB")})
    OpenEXR.File(header, channels).write(os.path.join(REPO, out_rel))
    print(f"  wrote {out_rel} ({os.path.getsize(os.path.join(REPO, out_rel)) // 1024} KiB)")
    if preview_dir:
        save_preview(mean, os.path.join(preview_dir, name + "_cycles.png"))

    store_measured(name, {
        "blender": bpy.app.version_string,
        "seeds": seeds,
        "spp_per_seed": spp,
        "seconds_per_seed": seconds,
        "image_mean_rgb": mean.mean(axis=(0, 1)).tolist(),
        "image_mean_rgb_per_seed": [r.mean(axis=(0, 1)).tolist() for r in renders],
        "pixel_stderr_mean_rgb": stderr.mean(axis=(0, 1)).tolist(),
    })
    return sum(seconds)


def make_furnace(tmpdir, preview_dir):
    """Render once and summarise the sphere ('#') and background ('.') pixels of the sidecar's pixel classes."""
    name = "furnace"
    sidecar = load_sidecar(name)
    scene = open_scene(name, sidecar)
    rgb, dt = render_rgb(scene, tmpdir, name)
    classes = np.array([list(row) for row in sidecar["expected"]["pixel_classes"]])
    summary = {"blender": bpy.app.version_string, "spp": scene.cycles.samples, "seconds": round(dt, 2)}
    for label, key in (("#", "sphere"), (".", "background")):
        values = rgb[classes == label]
        expected = sidecar["expected"][key]
        summary[key] = {"pixels": int(len(values)), "mean_rgb": values.mean(axis=0).tolist(),
                        "max_abs_error": float(np.abs(values - expected).max())}
    print(f"  {name}: {scene.cycles.samples} spp in {dt:.1f} s; sphere {summary['sphere']}; "
          f"background {summary['background']}")
    if preview_dir:
        save_preview(rgb, os.path.join(preview_dir, name + "_cycles.png"))
    store_measured(name, summary)
    return dt


def make_closed_box(tmpdir, preview_dir):
    """Render each max_bounces of the series; find which depth convention the pixel values follow."""
    name = "closed_box"
    sidecar = load_sidecar(name)
    scene = open_scene(name, sidecar)
    rho, Le = sidecar["expected"]["albedo"], sidecar["expected"]["emitted_radiance"]
    per_n, total = {}, 0.0
    conventions = {"N+1 reflections": 2, "N reflections": 1}  # L = Le (1 - rho^(N + offset)) / (1 - rho)
    matches = {c: True for c in conventions}
    for n in sidecar["cycles"]["max_bounces_series"]:
        scene.cycles.max_bounces = n
        rgb, dt = render_rgb(scene, tmpdir, f"{name}_N{n}")
        total += dt
        per_n[str(n)] = {"mean": float(rgb.mean()), "min": float(rgb.min()), "max": float(rgb.max()),
                         "pixel_std": float(rgb.std()), "seconds": round(dt, 2)}
        for convention, offset in conventions.items():
            matches[convention] &= abs(rgb.mean() - Le * (1 - rho ** (n + offset)) / (1 - rho)) < 1e-4
        print(f"  {name} max_bounces {n}: {per_n[str(n)]}")
        if preview_dir and n == 0:
            save_preview(rgb, os.path.join(preview_dir, f"{name}_N{n}_cycles.png"))
    confirmed = [c for c, ok in matches.items() if ok]
    print(f"  {name}: convention confirmed: {confirmed or 'none'}")
    store_measured(name, {"blender": bpy.app.version_string, "spp": scene.cycles.samples,
                          "per_max_bounces": per_n, "convention_confirmed": confirmed})
    return total


MAKERS = {"cornell_box": make_cornell_box, "furnace": make_furnace, "closed_box": make_closed_box,
          "spheres": make_spheres}


def main(argv):
    preview_dir = None
    if "--preview" in argv:
        i = argv.index("--preview")
        preview_dir = os.path.abspath(argv[i + 1])
        os.makedirs(preview_dir, exist_ok=True)
        argv = argv[:i] + argv[i + 2:]
    names = argv or list(MAKERS)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="kajiya_cycles_") as tmpdir:
        for name in names:
            render_seconds = MAKERS[name](tmpdir, preview_dir)
            print(f"{name}: {render_seconds:.1f} s of rendering")
    print(f"total {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
