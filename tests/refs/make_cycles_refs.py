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

import os
import sys

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from refs_common import (load_sidecar, open_scene, render_rgb, render_seeds, run, save_preview,  # noqa: E402
                         store_measured, write_reference)


def make_cornell_box(tmpdir, preview_dir):
    return make_seed_mean("cornell_box", tmpdir, preview_dir)


def make_spheres(tmpdir, preview_dir):
    return make_seed_mean("spheres", tmpdir, preview_dir)


def make_seed_mean(name, tmpdir, preview_dir):
    """Mean and standard error over K independent seeds, written as the reference EXR."""
    sidecar = load_sidecar(name)
    scene = open_scene(name, sidecar)
    seeds, spp = sidecar["cycles"]["seeds"], scene.cycles.samples
    renders, seconds, mean, stderr = render_seeds(scene, name, seeds, tmpdir)

    out_rel = sidecar["reference"]
    comment = (f"Cycles reference for blend_scenes/{name}.blend: mean of {len(seeds)} seeds {seeds} x {spp} spp "
               f"(CPU, box filter 1 px, max_bounces {scene.cycles.max_bounces}, no denoising/adaptive/clamp); "
               "stderr.* = standard error of the mean over the seeds")
    out = write_reference(out_rel, comment, "tests/refs/make_cycles_refs.py", mean, stderr)
    print(f"  wrote {out_rel} ({os.path.getsize(out) // 1024} KiB)")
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
    run(argv, list(MAKERS), lambda name, tmpdir, preview_dir: MAKERS[name](tmpdir, preview_dir), "kajiya_cycles_")


if __name__ == "__main__":
    main(sys.argv[1:])
