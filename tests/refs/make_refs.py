"""Render the Cycles references of Kajiya's test scenes and record the measured values in their sidecars.

Run from the repository root (after the scene builders of blend_scenes/):

    ./kajiya python tests/refs/make_refs.py [scene ...] [--preview DIR]

Cycles on the CPU at the sidecar's settings plus references.CYCLES_MATCHED (tools/bench/common.render_cycles: box
filter 1 px, no denoising, adaptive sampling or clamping, light threshold 0, fixed seeds). Every EXR is in
tools/references.py's format (R, G, B = the per-pixel mean over the sidecar's seeds, stderr.* = its standard error),
written to the sidecar's "reference" path; its "cycles_measured" block gets the timings and image means.

- cornell_box, spheres: the seed mean.
- light_<type>: the seed mean plus the layer analytic.Y (the closed form of tests/light_closed_forms.py) and the
  comparison with it: ratios of the means and per-pixel z = (Cycles - analytic) / stderr.
- textured_room, normal_mapped, alpha_leaves: the seed mean (1024 spp each) plus the layer cycles64.R/G/B, one
  render at the sidecar's noise_floor_samples with its noise_floor_seed, the noise floor of TESTING.md F.
- furnace: mean and extremes over the sphere and background pixels named by the sidecar's pixel classes (no EXR).
- closed_box: the pixel values for each max_bounces of the series, and the bounce convention they confirm (no EXR).

``--preview DIR`` also saves clipped sRGB PNGs of the renders. Arrays are (H, W, 3), row 0 = top.
"""
import json
import math
import os
import pathlib
import sys
import time

import bpy
import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
sys.path.insert(0, str(REPO / "tests"))
import light_closed_forms as cf  # noqa: E402
from bench import common as bc  # noqa: E402
from kajiya_testing import rel_mse  # noqa: E402
from references import write_reference  # noqa: E402

THREADS = os.cpu_count()
SEED_MEAN = ["cornell_box", "spheres"]
LIGHTS = ["light_point", "light_point_soft", "light_spot", "light_sun", "light_area_rect", "light_area_disk",
          "light_area_spread"]
TEXTURED = ["textured_room", "normal_mapped", "alpha_leaves"]


def store_measured(name, measured):
    """Write the "cycles_measured" block into blend_scenes/<name>.json, keeping everything else."""
    sidecar = bc.load_sidecar(name)
    sidecar["cycles_measured"] = measured
    (bc.SCENES / f"{name}.json").write_text(json.dumps(sidecar, indent=2) + "\n")


def save_preview(rgb, path):
    """Clip to [0, 1], sRGB-encode and save a PNG through a byte bpy image (whose pixels are bottom row first)."""
    h, w, _ = rgb.shape
    x = np.clip(rgb, 0.0, 1.0)
    encoded = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    rgba = np.concatenate([encoded, np.ones((h, w, 1))], axis=-1)[::-1]
    image = bpy.data.images.new("preview", w, h, alpha=False)
    image.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
    image.filepath_raw = str(path)
    image.file_format = 'PNG'
    image.save()
    bpy.data.images.remove(image)
    print(f"  preview {path}")


def seed_mean(name, sidecar, what, layers=None):
    """Open the scene, render its seeds and write the reference EXR; returns (mean, stderr, per-seed image
    means (K, 3), seconds per seed). ``what``: the comment's note on any extra layers; ``layers(mean)`` -> {channel:
    array} is called once the mean is known."""
    b_scene, _ = bc.open_scene(name)
    seeds, spp = sidecar["cycles"]["seeds"], sidecar["cycles"]["samples"]
    mean, stderr, per_seed, seconds = bc.cycles_seed_mean(name, seeds, spp, THREADS)
    comment = (f"Cycles reference for blend_scenes/{name}.blend: mean of {len(seeds)} seeds {seeds} x {spp} spp "
               f"(CPU, box filter 1 px, max_bounces {b_scene.cycles.max_bounces}, no denoising/adaptive/clamp); "
               f"stderr.* = standard error of the mean over the seeds{what}")
    out = write_reference(REPO / sidecar["reference"], mean, stderr, "cycles", comment, "tests/refs/make_refs.py",
                          layers(mean) if layers else None)
    print(f"  wrote {sidecar['reference']} ({out.stat().st_size / 1024:.1f} KiB)")
    return mean, stderr, per_seed, seconds


def make_seed_mean(name, preview_dir):
    sidecar = bc.load_sidecar(name)
    mean, stderr, per_seed, seconds = seed_mean(name, sidecar, "")
    if preview_dir:
        save_preview(mean, preview_dir / f"{name}_cycles.png")
    store_measured(name, {
        "blender": bpy.app.version_string, "seeds": sidecar["cycles"]["seeds"],
        "spp_per_seed": sidecar["cycles"]["samples"], "seconds_per_seed": seconds,
        "image_mean_rgb": mean.mean(axis=(0, 1)).tolist(), "image_mean_rgb_per_seed": per_seed.tolist(),
        "pixel_stderr_mean_rgb": stderr.mean(axis=(0, 1)).tolist(),
    })
    return sum(seconds)


def compare_analytic(mean, stderr, analytic, seeds_means):
    """Cycles against the closed form (grey lights on a grey floor: R = G = B, so the R channel is used)."""
    grey, err = mean[..., 0], stderr[..., 0]
    h, w = grey.shape
    c = (slice(h // 2 - 1, h // 2 + 1), slice(w // 2 - 1, w // 2 + 1))
    mean_err = np.std(seeds_means, ddof=1) / math.sqrt(len(seeds_means))
    tested = (analytic > 0) & (err > 0)
    z = (grey - analytic)[tested] / err[tested]
    dark = analytic == 0
    return {
        "image_mean": float(grey.mean()), "image_mean_stderr": float(mean_err),
        "analytic_image_mean": float(analytic.mean()),
        "image_mean_ratio": float(grey.mean() / analytic.mean()),
        "centre_2x2": float(grey[c].mean()), "centre_2x2_stderr": float(np.sqrt(np.sum(err[c] ** 2)) / 4),
        "analytic_centre_2x2": float(analytic[c].mean()),
        "centre_ratio": float(grey[c].mean() / analytic[c].mean()),
        "z_tested_pixels": int(tested.sum()), "pixels_within_4_sigma": float(np.mean(np.abs(z) < 4)),
        "z_std": float(z.std()), "max_abs_z": float(np.abs(z).max()),
        "z_note": "z = (Cycles - analytic) / stderr over 16 seeds (t with 15 dof: 0.12 % beyond 4 expected)",
        "dark_pixels_max": float(grey[dark].max()) if dark.any() else None,
    }


def make_light(name, preview_dir):
    sidecar = bc.load_sidecar(name)
    spread = sidecar["light"].get("spread", math.pi) < math.pi
    # footprint samples: 32 x 32 where the spot mask curves sharply, 4 x 4 for the slow spread quadrature
    analytic = cf.floor_radiance_image(sidecar, subsamples=4 if spread else 32 if name == "light_spot" else 8)
    mean, stderr, per_seed, seconds = seed_mean(
        name, sidecar, "; analytic.Y = closed-form pixel value (tests/light_closed_forms.py)",
        lambda _: {"analytic.Y": np.ascontiguousarray(analytic, np.float32)})
    check = compare_analytic(mean, stderr, analytic, per_seed.mean(axis=1))
    print(f"  {name}: Cycles/analytic image mean {check['image_mean_ratio']:.5f} "
          f"(+- {check['image_mean_stderr'] / check['analytic_image_mean']:.5f}), centre {check['centre_ratio']:.5f}, "
          f"{100 * check['pixels_within_4_sigma']:.2f} % of lit pixels within 4 sigma (max |z| "
          f"{check['max_abs_z']:.2f})")
    if preview_dir:
        save_preview(mean / max(mean.max(), 1e-9), preview_dir / f"{name}_cycles.png")
    store_measured(name, {
        "blender": bpy.app.version_string, "seeds": sidecar["cycles"]["seeds"],
        "spp_per_seed": sidecar["cycles"]["samples"], "seconds_per_seed": seconds,
        "image_mean_rgb": mean.mean(axis=(0, 1)).tolist(), "image_mean_per_seed": per_seed.mean(axis=1).tolist(),
        "pixel_stderr_mean": float(stderr.mean()), "vs_analytic": check,
    })
    return sum(seconds)


def make_textured(name, preview_dir):
    sidecar = bc.load_sidecar(name)
    cycles = sidecar["cycles"]
    floor = {}

    def noise_floor(mean):                 # rendered after the seeds, on the scene they left open
        low = bc.render_cycles(name, samples=cycles["noise_floor_samples"], seed=cycles["noise_floor_seed"],
                               threads=THREADS, reopen=False)
        low16 = low.image.astype(np.float16)
        floor.update(run=low, rel_mse=rel_mse(low16.astype(np.float64), mean))
        print(f"  {name}: Cycles {cycles['noise_floor_samples']} spp (seed {cycles['noise_floor_seed']}) in "
              f"{low.wall_s:.1f} s: relMSE against the reference {floor['rel_mse']:.3e}, mean ratio "
              f"{low.image.mean() / mean.mean():.4f}")
        return {f"cycles64.{c}": np.ascontiguousarray(low16[..., i]) for i, c in enumerate("RGB")}

    mean, stderr, per_seed, seconds = seed_mean(
        name, sidecar, f"; cycles64.* = one Cycles render at {cycles['noise_floor_samples']} spp, seed "
        f"{cycles['noise_floor_seed']} (the noise floor)", noise_floor)
    low = floor["run"]
    if preview_dir:
        save_preview(mean, preview_dir / f"{name}_cycles.png")
        save_preview(low.image, preview_dir / f"{name}_cycles64.png")
    store_measured(name, {
        "blender": bpy.app.version_string, "seeds": cycles["seeds"], "spp_per_seed": cycles["samples"],
        "seconds_per_seed": seconds, "image_mean_rgb": mean.mean(axis=(0, 1)).tolist(),
        "image_mean_rgb_per_seed": per_seed.tolist(), "pixel_stderr_mean_rgb": stderr.mean(axis=(0, 1)).tolist(),
        "noise_floor": {"seed": cycles["noise_floor_seed"], "spp": cycles["noise_floor_samples"],
                        "seconds": round(low.wall_s, 2), "rel_mse": floor["rel_mse"],
                        "image_mean_rgb": low.image.mean(axis=(0, 1)).tolist(),
                        "note": "relMSE = mean((x - r)^2 / (r^2 + 0.01)) of the half-float 64-spp render "
                                "against the float32 reference, as the test reads them"},
    })
    return sum(seconds) + low.wall_s


def make_furnace(name, preview_dir):
    """Render once and summarise the sphere ('#') and background ('.') pixels of the sidecar's pixel classes."""
    sidecar = bc.load_sidecar(name)
    spp = sidecar["cycles"]["samples"]
    run = bc.render_cycles(name, samples=spp, threads=THREADS)
    classes = np.array([list(row) for row in sidecar["expected"]["pixel_classes"]])
    summary = {"blender": bpy.app.version_string, "spp": spp, "seconds": round(run.wall_s, 2)}
    for label, key in (("#", "sphere"), (".", "background")):
        values = run.image[classes == label]
        summary[key] = {"pixels": int(len(values)), "mean_rgb": values.mean(axis=0).tolist(),
                        "max_abs_error": float(np.abs(values - sidecar["expected"][key]).max())}
    print(f"  {name}: {spp} spp in {run.wall_s:.1f} s; sphere {summary['sphere']}; background "
          f"{summary['background']}")
    if preview_dir:
        save_preview(run.image, preview_dir / f"{name}_cycles.png")
    store_measured(name, summary)
    return run.wall_s


def make_closed_box(name, preview_dir):
    """Render each max_bounces of the series; find which depth convention the pixel values follow."""
    sidecar = bc.load_sidecar(name)
    spp = sidecar["cycles"]["samples"]
    rho, Le = sidecar["expected"]["albedo"], sidecar["expected"]["emitted_radiance"]
    conventions = {"N+1 reflections": 2, "N reflections": 1}  # L = Le (1 - rho^(N + offset)) / (1 - rho)
    matches, per_n, total = {c: True for c in conventions}, {}, 0.0
    bc.open_scene(name)
    for n in sidecar["cycles"]["max_bounces_series"]:
        run = bc.render_cycles(name, samples=spp, threads=THREADS, reopen=False, max_bounces=n)
        rgb, total = run.image, total + run.wall_s
        per_n[str(n)] = {"mean": float(rgb.mean()), "min": float(rgb.min()), "max": float(rgb.max()),
                         "pixel_std": float(rgb.std()), "seconds": round(run.wall_s, 2)}
        for convention, offset in conventions.items():
            matches[convention] &= abs(rgb.mean() - Le * (1 - rho ** (n + offset)) / (1 - rho)) < 1e-4
        print(f"  {name} max_bounces {n}: {per_n[str(n)]}")
        if preview_dir and n == 0:
            save_preview(rgb, preview_dir / f"{name}_N{n}_cycles.png")
    confirmed = [c for c, ok in matches.items() if ok]
    print(f"  {name}: convention confirmed: {confirmed or 'none'}")
    store_measured(name, {"blender": bpy.app.version_string, "spp": spp, "per_max_bounces": per_n,
                          "convention_confirmed": confirmed})
    return total


MAKERS = {**{n: make_seed_mean for n in SEED_MEAN}, "furnace": make_furnace, "closed_box": make_closed_box,
          **{n: make_light for n in LIGHTS}, **{n: make_textured for n in TEXTURED}}


def main(argv):
    preview_dir = None
    if "--preview" in argv:
        i = argv.index("--preview")
        preview_dir = pathlib.Path(argv[i + 1]).resolve()
        preview_dir.mkdir(parents=True, exist_ok=True)
        argv = argv[:i] + argv[i + 2:]
    start = time.perf_counter()
    for name in argv or MAKERS:
        print(f"{name}: {MAKERS[name](name, preview_dir):.1f} s of rendering", flush=True)
    print(f"total {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
