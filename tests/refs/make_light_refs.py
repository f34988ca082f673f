"""Render Cycles references for the light-type scenes and check Cycles against the closed-form floor radiance.

Run from the repository root (after blend_scenes/build_light_scenes.py):

    .venv/bin/python tests/refs/make_light_refs.py [scene ...] [--preview DIR]

For each ``blend_scenes/light_<type>.blend``: Cycles on the CPU with the sidecar's settings (box filter 1 px, no
denoising, no adaptive sampling, no clamping, light threshold 0), K seeds, written to ``tests/refs/<name>_cycles.exr``
with channels R, G, B (float32 per-pixel mean over the seeds), stderr.R/G/B (half, standard error of that mean)
and analytic.Y (float32, the closed-form pixel value from tests/light_closed_forms.py).
The sidecar's "cycles_measured" block gets the image mean, the centre 2 x 2 pixel value and the comparison with
the closed form: ratios of the means and per-pixel z = (Cycles - analytic) / stderr. Arrays are (h, w), top row
first. Helpers are shared with make_cycles_refs.py (tests/refs/refs_common.py).
"""
import math
import os
import sys

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))
import light_closed_forms as cf  # noqa: E402
import refs_common as refs  # noqa: E402

NAMES = ["light_point", "light_point_soft", "light_spot", "light_sun", "light_area_rect", "light_area_disk",
         "light_area_spread"]


def compare(mean, stderr, analytic, seeds_means):
    """Cycles against the closed form (grey lights on a grey floor: R = G = B, so the R channel is used)."""
    grey, err = mean[..., 0], stderr[..., 0]
    h, w = grey.shape
    c = (slice(h // 2 - 1, h // 2 + 1), slice(w // 2 - 1, w // 2 + 1))
    per_seed = np.array(seeds_means)
    mean_err = per_seed.std(ddof=1) / math.sqrt(len(per_seed))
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


def make(name, tmpdir, preview_dir):
    sidecar = refs.load_sidecar(name)
    scene = refs.open_scene(name, sidecar)
    seeds, spp = sidecar["cycles"]["seeds"], scene.cycles.samples
    renders, seconds, mean, stderr = refs.render_seeds(scene, name, seeds, tmpdir, grey=True)
    spread = sidecar["light"].get("spread", math.pi) < math.pi
    # footprint samples: 32 x 32 where the spot mask curves sharply, 4 x 4 for the slow spread quadrature
    analytic = cf.floor_radiance_image(sidecar, subsamples=4 if spread else 32 if name == "light_spot" else 8)
    check = compare(mean, stderr, analytic, [r.mean() for r in renders])
    print(f"  {name}: Cycles/analytic image mean {check['image_mean_ratio']:.5f} "
          f"(+- {check['image_mean_stderr'] / check['analytic_image_mean']:.5f}), centre {check['centre_ratio']:.5f}, "
          f"{100 * check['pixels_within_4_sigma']:.2f} % of lit pixels within 4 sigma (max |z| "
          f"{check['max_abs_z']:.2f})")

    comment = (f"Cycles reference for blend_scenes/{name}.blend: mean of {len(seeds)} seeds {seeds} x {spp} spp "
               "(CPU, box filter 1 px, no denoising/adaptive/clamp); stderr.* = standard error of the mean; "
               "analytic.Y = closed-form pixel value (tests/light_closed_forms.py)")
    out = refs.write_reference(sidecar["reference"], comment, "tests/refs/make_light_refs.py", mean, stderr,
                               {"analytic.Y": np.ascontiguousarray(analytic, np.float32)})
    print(f"  wrote {sidecar['reference']} ({os.path.getsize(out) // 1024} KiB)")
    if preview_dir:
        refs.save_preview(mean / max(mean.max(), 1e-9), os.path.join(preview_dir, name + "_cycles.png"))
    refs.store_measured(name, {
        "blender": bpy.app.version_string, "seeds": seeds, "spp_per_seed": spp, "seconds_per_seed": seconds,
        "image_mean_rgb": mean.mean(axis=(0, 1)).tolist(),
        "image_mean_per_seed": [float(r.mean()) for r in renders],
        "pixel_stderr_mean": float(stderr.mean()),
        "vs_analytic": check,
    })
    return sum(seconds)


def main(argv):
    refs.run(argv, NAMES, make, "kajiya_light_refs_")


if __name__ == "__main__":
    main(sys.argv[1:])
