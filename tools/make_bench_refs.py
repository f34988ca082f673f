"""Make the converged references of the benchmark: docs/benchmarks/refs/<scene>.exr.

    ./kajiya python tools/make_bench_refs.py [scene ...] [--seeds K] [--spp N] [--out DIR] [--quick]

Each reference is in tools/references.py's format: R, G, B = the per-pixel mean (float32, linear, row 0 = top) and
stderr.R/G/B = the standard error of that mean (half), so a benchmark can subtract the reference's own noise from
its squared errors (bench/common.rel_mse/rmse with ref_var = stderr^2). Pixels with no exact value are NaN. Two kinds:

- ``cycles``: Cycles on the CPU at the settings of the scene's sidecar plus references.CYCLES_MATCHED (box filter
  1 px, no denoising, adaptive sampling, clamping or guiding), K independent seeds x N spp each. mean = the mean
  of the K renders; stderr = sqrt(their sample variance (ddof 1) / K), the standard error of the mean.
  Seeds start at 1001, apart from the seeds the benchmark itself uses (0 ..< 1000).
- ``analytic``: the closed form. furnace: 0.8 on the sphere, 1.0 on the background, NaN on the silhouette
  pixels (the sidecar's pixel classes); closed_box: Le (1 - rho^(N+2)) / (1 - rho) for the sidecar's
  max_bounces N, every pixel; light_area_rect: albedo / pi x the floor irradiance of Lambert's polygon formula
  averaged over each pixel's footprint (16 x 16 midpoints, tests/light_closed_forms.py). stderr = 0.

Default sizes: cornell_box 16 x 512 spp (8192 spp: 5.4e8 paths, about 10 min at the Cycles paths/s of
docs/benchmarks/speed.md on 2 cores), spheres 16 x 1024 spp (16384 spp: 2.0e8 paths); the analytic ones take seconds.
The script prints the time it took.
``--quick`` makes 4 x 16 spp references in out/bench_quick/refs/ for smoke runs (never over the committed ones).
"""
import argparse
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from bench import common as bc  # noqa: E402
from references import write_reference  # noqa: E402

SEED0 = 1001
# scene -> (kind, seeds, spp per seed); analytic kinds ignore seeds and spp
PLAN = {
    "cornell_box": ("cycles", 16, 512),
    "spheres": ("cycles", 16, 1024),
    "light_area_rect": ("analytic", 0, 0),
    "furnace": ("analytic", 0, 0),
    "closed_box": ("analytic", 0, 0),
}
QUICK_SEEDS, QUICK_SPP = 4, 16


def cycles_reference(name, seeds, spp):
    """(mean, standard error of the mean, comment) over ``seeds`` Cycles renders of ``spp`` samples each."""
    bc.open_scene(name)
    mean, stderr, _, seconds = bc.cycles_seed_mean(name, range(SEED0, SEED0 + seeds), spp)
    comment = (f"Cycles reference for blend_scenes/{name}.blend: mean of {seeds} seeds {SEED0}..{SEED0 + seeds - 1} "
               f"x {spp} spp ({seeds * spp} spp), matched settings (box filter 1 px, no denoising/adaptive/clamp/"
               f"guiding, sidecar bounce limits); stderr.* = sqrt(sample variance over the seeds / {seeds}), the "
               f"standard error of the mean; {sum(seconds):.0f} s of rendering")
    return mean, stderr, comment


def analytic_reference(name):
    """(mean, zero standard error, comment) from the scene's closed form."""
    sidecar = bc.load_sidecar(name)
    h_w = sidecar["resolution"][::-1]
    if name == "furnace":
        classes = np.array([list(row) for row in sidecar["expected"]["pixel_classes"]])
        grey = np.where(classes == "#", sidecar["expected"]["sphere"],
                        np.where(classes == ".", sidecar["expected"]["background"], np.nan))
        comment = "analytic: sphere 0.8, background 1.0, silhouette pixels NaN (left out)"
    elif name == "closed_box":
        exp, n = sidecar["expected"], int(sidecar["cycles"]["max_bounces"])
        rho, Le = exp["albedo"], exp["emitted_radiance"]
        grey = np.full(h_w, Le * (1.0 - rho ** (n + 2)) / (1.0 - rho))
        comment = f"analytic: Le (1 - rho^(N+2)) / (1 - rho) with Le {Le}, rho {rho}, max_bounces N = {n}"
    elif name.startswith("light_"):
        sys.path.insert(0, str(bc.REPO / "tests"))
        import light_closed_forms
        grey = light_closed_forms.floor_radiance_image(sidecar, subsamples=16)
        comment = "analytic: albedo / pi x floor irradiance (closed form), 16 x 16 midpoints per pixel footprint"
    else:
        raise ValueError(f"no closed form for {name}")
    mean = np.repeat(np.asarray(grey, np.float64)[..., None], 3, axis=2)
    return mean, np.zeros_like(mean), comment


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenes", nargs="*", default=list(PLAN), help=f"default: {' '.join(PLAN)}")
    ap.add_argument("--seeds", type=int, help="Cycles seeds per scene (default: the plan's)")
    ap.add_argument("--spp", type=int, help="samples per seed (default: the plan's)")
    ap.add_argument("--out", help="folder (default docs/benchmarks/refs, or out/bench_quick/refs with --quick)")
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_SEEDS} seeds x {QUICK_SPP} spp, to out/")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out) if args.out else (bc.QUICK_OUT / "refs" if args.quick else bc.REFS)
    start = time.perf_counter()
    for name in args.scenes:
        kind, seeds, spp = PLAN.get(name, ("cycles", 16, 512))
        t0 = time.perf_counter()
        if kind == "cycles":
            seeds = args.seeds or (QUICK_SEEDS if args.quick else seeds)
            spp = args.spp or (QUICK_SPP if args.quick else spp)
            mean, stderr, comment = cycles_reference(name, seeds, spp)
        else:
            mean, stderr, comment = analytic_reference(name)
        path = write_reference(bc.reference_path(name, out), mean, stderr, kind, comment, "tools/make_bench_refs.py")
        finite = np.isfinite(mean)
        rel_se = np.sqrt(np.mean(stderr[finite] ** 2)) / np.mean(np.abs(mean[finite]))
        print(f"{name}: {kind}, wrote {path} ({path.stat().st_size // 1024} KiB) in {time.perf_counter() - t0:.1f} s;"
              f" image mean {np.nanmean(mean, axis=(0, 1)).round(5)}, relative RMS standard error {rel_se:.2e}",
              flush=True)
    print(f"total {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
