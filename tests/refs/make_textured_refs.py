"""Render Cycles references for the textured scenes (blend_scenes/build_textured_scenes.py).

Run from the repository root (after the builder):

    ./kajiya python --blender 5.0 tests/refs/make_textured_refs.py [scene ...] [--preview DIR]

For each scene, with the sidecar's Cycles settings (box filter 1 px, no denoising, no adaptive sampling, no
clamping, light threshold 0; see make_cycles_refs.py): K seeds x 1024 spp averaged into the converged reference, and
one more render at 64 spp with another seed (the sidecar's noise_floor_seed), which sets Cycles' own noise floor for
TESTING.md F: Kajiya at 64 spp passes when relMSE(Kajiya, ref) <= 2 x relMSE(Cycles_64, ref) and the image mean
is within 2 %. Written to tests/refs/<name>_cycles.exr, channels:
- R, G, B: float32, the per-pixel mean over the seeds (linear Rec.709, row 0 = top);
- stderr.R/G/B: half, the standard error of that mean over the seeds;
- cycles64.R/G/B: half, the 64-spp Cycles render of the noise-floor seed.
The sidecar's "cycles_measured" block gets the timings, image means and the noise floor relMSE.
"""
import os
import sys

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))
import refs_common as refs  # noqa: E402
from kajiya_testing import rel_mse  # noqa: E402

NAMES = ["textured_room", "normal_mapped", "alpha_leaves"]
NOT_CYCLES_KEYS = {"seeds", "noise_floor_seed", "noise_floor_samples"}


def make(name, tmpdir, preview_dir):
    sidecar = refs.load_sidecar(name)
    cycles = sidecar["cycles"]
    scene = refs.open_scene(name, sidecar, NOT_CYCLES_KEYS)
    seeds, spp = cycles["seeds"], cycles["samples"]
    renders, seconds, mean, stderr = refs.render_seeds(scene, name, seeds, tmpdir)

    scene.cycles.seed, scene.cycles.samples = cycles["noise_floor_seed"], cycles["noise_floor_samples"]
    low, low_dt = refs.render_rgb(scene, tmpdir, f"{name}_floor")
    low16 = low.astype(np.float16)
    floor = rel_mse(low16.astype(np.float64), mean)
    print(f"  {name}: Cycles {cycles['noise_floor_samples']} spp (seed {cycles['noise_floor_seed']}) in "
          f"{low_dt:.1f} s: relMSE against the reference {floor:.3e}, mean ratio {low.mean() / mean.mean():.4f}")

    comment = (f"Cycles reference for blend_scenes/{name}.blend: mean of {len(seeds)} seeds {seeds} x {spp} spp "
               f"(CPU, box filter 1 px, max_bounces {scene.cycles.max_bounces}, no denoising/adaptive/clamp); "
               "stderr.* = standard error of the mean over the seeds; cycles64.* = one Cycles render at "
               f"{cycles['noise_floor_samples']} spp, seed {cycles['noise_floor_seed']} (the noise floor)")
    out = refs.write_reference(sidecar["reference"], comment, "tests/refs/make_textured_refs.py", mean, stderr,
                               {f"cycles64.{c}": np.ascontiguousarray(low16[..., i]) for i, c in enumerate("RGB")})
    print(f"  wrote {sidecar['reference']} ({os.path.getsize(out) / 1024:.1f} KiB)")
    if preview_dir:
        refs.save_preview(mean, os.path.join(preview_dir, name + "_cycles.png"))
        refs.save_preview(low, os.path.join(preview_dir, name + "_cycles64.png"))

    refs.store_measured(name, {
        "blender": bpy.app.version_string, "seeds": seeds, "spp_per_seed": spp, "seconds_per_seed": seconds,
        "image_mean_rgb": mean.mean(axis=(0, 1)).tolist(),
        "image_mean_rgb_per_seed": [r.mean(axis=(0, 1)).tolist() for r in renders],
        "pixel_stderr_mean_rgb": stderr.mean(axis=(0, 1)).tolist(),
        "noise_floor": {"seed": cycles["noise_floor_seed"], "spp": cycles["noise_floor_samples"],
                        "seconds": round(low_dt, 2), "rel_mse": floor,
                        "image_mean_rgb": low.mean(axis=(0, 1)).tolist(),
                        "note": "relMSE = mean((x - r)^2 / (r^2 + 0.01)) of the half-float 64-spp render "
                                "against the float32 reference, as the test reads them"},
    })
    return sum(seconds) + low_dt


def main(argv):
    refs.run(argv, NAMES, make, "kajiya_textured_refs_")


if __name__ == "__main__":
    main(sys.argv[1:])
