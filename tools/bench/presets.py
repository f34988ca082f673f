"""Measured time and error of the sampling presets, and what adaptive sampling buys and costs.

    ./kajiya bench presets [--quick] [--scenes cornell_box,spheres] [--seeds-bias K]

For each benchmark scene and each preset of addon/presets.py (Preview, Production, Reference), the scene is opened
in bpy, the preset picked in scene.kajiya, and its RenderSettings (scene.kajiya.to_core) rendered by the core on
2 threads at the scene's resolution. Measured: render seconds (wall clock, RenderStats.seconds, BVH build
included), mean samples per pixel, relMSE = mean((x - r)^2 / (r^2 + 0.01)) against the converged reference
(docs/benchmarks/refs/<scene>.exr from tools/make_bench_refs.py, else the Cycles reference
tests/refs/<scene>_cycles.exr; the reference's own variance is subtracted), and the image-mean ratio x / r (clamping
and bounce caps show as < 1).

Two studies of adaptive sampling, at Production's threshold and cap with clamping off, so only the sampling differs:
- equal budget: adaptive against uniform sampling given at least as many samples (ceil of adaptive's mean spp):
  relMSE, and the 99th percentile of the per-pixel relative error (adaptive's aim is no noisy pixel anywhere);
- stopping-rule bias on the Cornell box at 1/4 resolution: the mean over K seeds of adaptive renders against the
  same mean of uniform renders (image-mean ratio with its standard error).

Writes presets.md and presets.png (relMSE against render time of each preset, one panel per scene) into
docs/benchmarks/ (or out/bench_quick/ with --quick) and, for a full run, the figures the presets'
tooltips quote: addon/preset_figures.json. --quick renders every scene at 1/4 resolution (its reference averaged
over 4 x 4 blocks: the box filter makes that exact) and never touches the committed files.
"""
import argparse
import json
import math
import time

import numpy as np
from engine_core.vec import LUMINANCE

from . import common as bc
from . import plots

SCENES = ("cornell_box", "spheres")
PRESET_KEYS = ("PREVIEW", "PRODUCTION", "REFERENCE")
FIGURES = bc.REPO / "addon" / "preset_figures.json"


def reference(name, down):
    """(mean, var) (H, W, 3) of the scene's reference, averaged over down x down blocks, and its file."""
    path = bc.reference_path(name)
    if not path.exists():
        path = bc.REPO / "tests" / "refs" / f"{name}_cycles.exr"
    ref = bc.read_reference(path)
    mean, var = ref.mean, ref.var
    h, w = mean.shape[0] // down * down, mean.shape[1] // down * down      # the render's size: floor division
    mean, var = bc.downscale(mean[:h, :w], var[:h, :w], down)
    return mean, var, str(path.relative_to(bc.REPO))


def open_and_export(name, down):
    b_scene, sidecar = bc.open_scene(name)
    r = b_scene.render
    scene, camera, _ = bc.export(b_scene, r.resolution_x // down, r.resolution_y // down)
    return b_scene, sidecar, scene, camera


def measure(scene, camera, settings, ref, ref_var):
    from kajiya.engine_core import render
    film, stats = render(scene, camera, settings)
    x = film.mean()
    per_pixel = np.mean(np.maximum((x - ref) ** 2 - ref_var, 0.0) / (ref ** 2 + bc.REL_EPS), axis=2)
    return {"seconds": stats.seconds, "spp_mean": stats.samples_mean, "spp_min": stats.samples_done,
            "spp_max": stats.samples_max, "relmse": bc.rel_mse(x, ref, ref_var),
            "rel_p99": float(np.sqrt(np.percentile(per_pixel, 99))),
            "mean_ratio": float(np.mean(x @ LUMINANCE) / np.mean(ref @ LUMINANCE)),
            "rounds": stats.adaptive_rounds}


def preset_settings(b_scene, key, threads):
    b_scene.kajiya.preset = key
    settings = b_scene.kajiya.to_core(b_scene)
    settings.threads = threads
    return settings


def run_presets(names, down, threads):
    out, sources = {k: {} for k in PRESET_KEYS}, {}
    for name in names:
        b_scene, _, scene, camera = open_and_export(name, down)
        ref, ref_var, sources[name] = reference(name, down)
        for key in PRESET_KEYS:
            m = measure(scene, camera, preset_settings(b_scene, key, threads), ref, ref_var)
            out[key][name] = m
            print(f"{name} {key}: {m['seconds']:.1f} s, {m['spp_mean']:.0f} spp, relMSE {m['relmse']:.3g}", flush=True)
    return out, sources


def run_equal_budget(names, down, threads):
    import dataclasses
    rows = {}
    for name in names:
        b_scene, _, scene, camera = open_and_export(name, down)
        ref, ref_var, _ = reference(name, down)
        adaptive_settings = dataclasses.replace(preset_settings(b_scene, "PRODUCTION", threads), clamp_indirect=0.0,
                                                clamp_direct=0.0)
        a = measure(scene, camera, adaptive_settings, ref, ref_var)
        uniform = dataclasses.replace(adaptive_settings, use_adaptive=False, samples=int(math.ceil(a["spp_mean"])))
        u = measure(scene, camera, uniform, ref, ref_var)
        rows[name] = {"adaptive": a, "uniform": u}
        print(f"{name} equal budget: adaptive {a['spp_mean']:.1f} spp relMSE {a['relmse']:.3g}, uniform "
              f"{uniform.samples} spp relMSE {u['relmse']:.3g}", flush=True)
    return rows


def run_bias(k, threads, name="cornell_box", down=4):
    """Image-mean ratio adaptive / uniform over K seeds each (Production's threshold, no clamp)."""
    import dataclasses
    from kajiya.engine_core import render
    b_scene, _, scene, camera = open_and_export(name, down)
    base = dataclasses.replace(preset_settings(b_scene, "PRODUCTION", threads), clamp_indirect=0.0)
    means = {"adaptive": [], "uniform": []}
    spp = []
    for seed in range(k):
        film, stats = render(scene, camera, dataclasses.replace(base, seed=seed))
        means["adaptive"].append(float(np.mean(film.mean() @ LUMINANCE)))
        spp.append(stats.samples_mean)
    n_uniform = int(math.ceil(np.mean(spp)))
    for seed in range(k):
        film, _ = render(scene, camera, dataclasses.replace(base, seed=seed, use_adaptive=False, samples=n_uniform))
        means["uniform"].append(float(np.mean(film.mean() @ LUMINANCE)))
    a, u = np.array(means["adaptive"]), np.array(means["uniform"])
    ratio = a.mean() / u.mean()
    se = ratio * math.sqrt(a.var(ddof=1) / (k * a.mean() ** 2) + u.var(ddof=1) / (k * u.mean() ** 2))
    print(f"bias {name}: adaptive / uniform image mean {ratio:.5f} +- {se:.5f} (K = {k})", flush=True)
    return {"scene": name, "down": down, "k": k, "ratio": ratio, "ratio_se": se, "spp_mean": float(np.mean(spp)),
            "uniform_spp": n_uniform}


def report(args, presets, sources, budget, bias, seconds, down):
    from kajiya.addon import presets as addon_presets
    scale = "full resolution" if down == 1 else f"1/{down} resolution (--quick)"
    lines = [f"# Sampling presets: measured time and error\n",
             f"Machine: {bc.machine_line()}. Command: `./kajiya bench presets{' --quick' if args.quick else ''}` "
             f"({seconds / 60:.0f} min). Scenes at {scale}, core render on {args.threads} threads "
             f"({bc.default_backend()}), one seed. "
             "The machine is shared: seconds are noisy (quote ratios); relMSE = mean((x - r)^2 / (r^2 + 0.01)), "
             "the reference's own variance subtracted. References: "
             + ", ".join(f"`{s}`" for s in sources.values()) + ".\n"]
    lines.append("## Presets\n")
    rows = []
    for key in PRESET_KEYS:
        p = addon_presets.PRESETS[key]
        what = (f"{'adaptive ' + format(p['adaptive_threshold'], 'g') + ', max ' if p['use_adaptive_sampling'] else ''}"
                f"{p['samples']} spp, {p['max_bounces']} bounces, clamp {p['sample_clamp_indirect']:g}")
        for name, m in presets[key].items():
            rows.append([addon_presets.LABELS[key], what, name, f"{m['seconds']:.1f}", f"{m['spp_mean']:.0f}",
                         bc.fmt(m["relmse"]), bc.fmt(m["rel_p99"]), f"{m['mean_ratio']:.4f}"])
    lines.append(bc.md_table(["preset", "settings", "scene", "seconds", "mean spp", "relMSE",
                              "p99 pixel rel. error", "image mean / ref"], rows))
    lines.append("\n## Adaptive against uniform sampling at an equal sample budget\n")
    lines.append("Production's threshold and cap without clamping; uniform gets ceil(adaptive's mean spp). Adaptive "
                 "sampling equalises the per-pixel relative error (Cycles' rule): it wins where the noise is uneven "
                 "and can lose on relMSE, a mean, where it is even (error-equalised allocation ties uniform on a mean "
                 "error in theory; its pilot and window cost samples).\n")
    rows = []
    for name, r in budget.items():
        a, u = r["adaptive"], r["uniform"]
        rows.append([name, f"{a['spp_mean']:.1f} ({a['spp_min']}..{a['spp_max']})", f"{math.ceil(a['spp_mean'])}",
                     bc.fmt(a["relmse"]), bc.fmt(u["relmse"]), f"{u['relmse'] / a['relmse']:.2f}",
                     bc.fmt(a["rel_p99"]), bc.fmt(u["rel_p99"]), f"{a['seconds']:.1f} / {u['seconds']:.1f}"])
    lines.append(bc.md_table(["scene", "adaptive spp mean (min..max)", "uniform spp", "relMSE adaptive",
                              "relMSE uniform", "gain (uniform / adaptive)", "p99 rel. error adaptive",
                              "p99 rel. error uniform", "seconds adaptive / uniform"], rows))
    if bias:
        lines.append("\n## Bias of the stopping rule\n")
        lines.append(f"{bias['scene']} at 1/{bias['down']} resolution, Production's threshold without clamping, "
                     f"K = {bias['k']} seeds: mean image luminance of adaptive renders ({bias['spp_mean']:.0f} spp "
                     f"mean) over that of uniform renders ({bias['uniform_spp']} spp): **{bias['ratio']:.5f} ± "
                     f"{bias['ratio_se']:.5f}**. The skewed worst case is measured in tests/core/test_adaptive.py.\n")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench presets", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1/4 resolution, results in out/bench_quick/")
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seeds-bias", type=int, default=8, help="seeds of the bias study (0 = skip)")
    args = ap.parse_args(argv)
    bc.register_addon()
    start = time.perf_counter()
    names = [n for n in args.scenes.split(",") if n]
    down = 4 if args.quick else 1
    presets, sources = run_presets(names, down, args.threads)
    budget = run_equal_budget(names, down, args.threads)
    k = min(args.seeds_bias, 2) if args.quick else args.seeds_bias
    bias = run_bias(k, args.threads, down=8 if args.quick else 4) if k >= 2 else None
    text = report(args, presets, sources, budget, bias, time.perf_counter() - start, down)
    out = bc.out_dir(args.quick) / "presets.md"
    out.write_text(text)
    print(text)
    from kajiya.addon import presets as addon_presets
    plots.error_time_figure(out.with_suffix(".png"), [
        {"scene": name, "preset": addon_presets.LABELS[key], "seconds": m["seconds"], "rel_mse": m["relmse"]}
        for key in PRESET_KEYS for name, m in presets[key].items()], "presets, relMSE against time")
    print(f"wrote {out} and {out.with_suffix('.png')}")
    if not args.quick:
        figures = {key: {name: {f: round(m[f], 6) for f in ("seconds", "relmse", "spp_mean", "mean_ratio")}
                         for name, m in presets[key].items()} for key in PRESET_KEYS}
        FIGURES.write_text(json.dumps({"source": "docs/benchmarks/presets.md", "machine": bc.machine_line(),
                                       "presets": figures}, indent=1) + "\n")
        print(f"wrote {FIGURES} (the presets' tooltips)")
    return 0
