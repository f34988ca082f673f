"""What each knob buys: bias² and variance per setting on the Cornell box, K seeds each, against a reference.

    ./kajiya bench knobs [--quick] [--size 128] [--spp 16] [--seeds 8] [--threads 2]

Writes docs/benchmarks/knobs.md (``--quick``: out/bench_quick/knobs.md, a smoke run). Knobs, one at a time from the
default (RenderSettings' defaults with the reference's max bounces): max_bounces, estimator, sample clamp (direct and
indirect together), light_samples, stratified, rr_depth. Each setting renders the box K times with seeds 1..K.

Metrics (per pixel p and channel, then averaged over the N = H·W·3 pixel-channels):
    m_p   mean of the K renders;   s²_p  their sample variance (ddof 1);   r_p  the reference;   v_p  its variance
    variance  = mean_p s²_p                                   the variance of one render
    bias²     = mean_p [(m_p - r_p)² - s²_p / K - v_p]        unbiased: E (m - r)² = b² + σ²/K + v
    MSE       = variance + max(bias², 0)                      the expected squared error of one render
    relMSE    = the same with weights 1 / (r_p² + 0.01)       (TESTING.md section E)
    mean bias = mean over pixels and seeds of the renders / mean of the reference - 1
    efficiency = 1 / (MSE · t), t the mean seconds per render, relative to the default setting's
The ± of bias² is the standard error of its pixel mean (pixels taken as independent).
"""
import argparse
import os
import pathlib
import platform
import sys
import time

import numpy as np

from .common import REL_EPS, REPO, default_backend, downscale, open_and_export, read_reference

PKG = "kajiya"
REFERENCES = (REPO / "docs" / "benchmarks" / "refs" / "cornell_box.exr",   # converged, made by the benchmark
              REPO / "tests" / "refs" / "cornell_box_cycles.exr")           # Cycles, 4 seeds x 256 spp

# knob name, RenderSettings fields it sets, levels (the default's level is added where it is missing)
KNOBS = (
    ("max_bounces", ("max_bounces",), (0, 1, 2, 4, 12)),
    ("estimator", ("estimator",), ("PATH", "DIRECT", "WHITTED")),
    # 10 and 1 are Cycles-like values; on this box no single contribution exceeds 1 at these spp (measured: the
    # image is bit-identical), so 0.3 shows where the clamp starts to bite
    ("clamp", ("clamp_direct", "clamp_indirect"), (0.0, 10.0, 1.0, 0.3)),
    ("light_samples", ("light_samples",), (1, 2, 4)),
    ("stratified", ("stratified",), (True, False)),
    ("rr_depth", ("rr_depth",), (1, 3, 8)),
)


# ---------------------------------------------------------------------------------------------- pure helpers
def configs(default, knobs=KNOBS):
    """[(knob, level, overrides)] for every level of every knob, the default's own level included (and added
    where the knob's list lacks it); ``default`` maps field -> value. Rows with equal settings share a key."""
    rows = []
    for knob, fields, levels in knobs:
        own = default[fields[0]]
        for level in (levels if own in levels else (own,) + tuple(levels)):
            rows.append((knob, level, {f: level for f in fields}))
    return rows


def settings_key(default, overrides):
    """A hashable key of the full settings a row renders with (rows with equal keys are rendered once)."""
    merged = dict(default, **overrides)
    return tuple(sorted(merged.items()))


def decompose(images, ref, ref_var=None, weights=None):
    """Bias² and variance of a renderer from K independent renders (K, H, W, C) against ``ref`` (H, W, C).

    ref_var: (H, W, C) variance of the reference's own estimate (0 if None), subtracted from bias². Pixels where
    ``ref`` is NaN are left out.
    weights: (H, W, C) per-pixel weights of the means (None: 1; relMSE: 1 / (ref² + 0.01)).
    Returns dict: variance, bias2, bias2_se, mse, mean_bias, mean_bias_se (see the module docstring).
    """
    images = np.asarray(images, np.float64)
    k = len(images)
    if k < 2:
        raise ValueError("need at least two renders for a variance")
    ref = np.asarray(ref, np.float64)
    valid = np.isfinite(ref)                                  # NaN marks pixels a reference leaves out
    images, ref = images[:, valid], ref[valid]
    v = np.zeros_like(ref) if ref_var is None else np.asarray(ref_var, np.float64)[valid]
    w = np.ones_like(ref) if weights is None else np.asarray(weights, np.float64)[valid]
    m = images.mean(axis=0)
    s2 = images.var(axis=0, ddof=1)
    q = w * ((m - ref) ** 2 - s2 / k - v)                     # per pixel, unbiased for w b²
    variance, bias2 = float(np.mean(w * s2)), float(np.mean(q))
    frame_means = images.mean(axis=1)
    ref_mean = float(ref.mean())
    mean_bias_se = np.sqrt(frame_means.var(ddof=1) / k + v.sum() / ref.size ** 2) / ref_mean
    return {"variance": variance, "bias2": bias2, "bias2_se": float(q.std() / np.sqrt(q.size)),
            "mse": variance + max(bias2, 0.0), "mean_bias": float(frame_means.mean() / ref_mean - 1.0),
            "mean_bias_se": float(mean_bias_se)}


def rel_weights(ref):
    """relMSE's per-pixel weights 1 / (r² + 0.01)."""
    return 1.0 / (np.asarray(ref, np.float64) ** 2 + REL_EPS)


def efficiency(mse, seconds, mse_default, seconds_default):
    """1 / (MSE t) relative to the default's: > 1 means less error per unit of time."""
    return (mse_default * seconds_default) / (mse * seconds) if mse > 0 and seconds > 0 else float("nan")


def fmt_level(level):
    if isinstance(level, float):
        return "off" if level == 0 else f"{level:g}"
    return str(level)


# ------------------------------------------------------------------------------------------------ reference
def load_reference(path=None):
    """(mean (H, W, 3), variance of that mean (H, W, 3), description): ``path``, else the first of REFERENCES
    that exists (tools/references.py's format)."""
    path = pathlib.Path(path) if path else next((p for p in REFERENCES if p.exists()), None)
    if path is None or not path.exists():
        raise FileNotFoundError(f"no reference among {[str(p) for p in REFERENCES]}")
    ref = read_reference(path)
    return ref.mean, ref.var, (f"`{path.relative_to(REPO)}` ({ref.mean.shape[1]}x{ref.mean.shape[0]}; its variance: "
                               "its stderr channels squared)")


# ------------------------------------------------------------------------------------------------- renders
def export_cornell(size):
    """Cornell box exported by the add-on at size x size; returns (scene, camera, the file's max bounces)."""
    scene, camera, _, b_scene = open_and_export("cornell_box", size, size)
    return scene, camera, int(b_scene.cycles.max_bounces)


def measure(args):
    """Every configuration rendered with seeds 1..K and decomposed; returns (rows, reference description, default).

    Renders are interleaved (seed by seed, every configuration in turn, each round starting at another one), so a
    change in the machine's load spreads over all configurations instead of landing on one: their times stay
    comparable.
    """
    import importlib
    scene, camera, file_bounces = export_cornell(args.size)
    ec = importlib.import_module(f"{PKG}.engine_core")
    ref, ref_var, ref_text = load_reference(args.reference)
    factor = ref.shape[0] // args.size
    if factor * args.size != ref.shape[0] or ref.shape[0] != ref.shape[1]:
        raise ValueError(f"--size {args.size} must divide the reference's {ref.shape[1]}x{ref.shape[0]}")
    ref, ref_var = downscale(ref, ref_var, factor)
    weights = rel_weights(ref)
    base = ec.RenderSettings()
    default = {"max_bounces": file_bounces, "estimator": base.estimator, "clamp_direct": base.clamp_direct,
               "clamp_indirect": base.clamp_indirect, "light_samples": base.light_samples,
               "stratified": base.stratified, "rr_depth": base.rr_depth}
    common = {"samples": args.spp, "threads": args.threads}
    rows = configs(default)
    unique = {}
    for _, _, overrides in rows:
        unique.setdefault(settings_key(default, overrides), overrides)
    images = {key: [] for key in unique}
    seconds = {key: [] for key in unique}
    cpu = {key: [] for key in unique}
    ec.render(scene, camera, ec.RenderSettings(samples=1, threads=args.threads))        # warm-up
    t0 = time.perf_counter()
    order = list(unique.items())
    for seed in range(1, args.seeds + 1):
        shift = (seed - 1) * max(1, len(order) // args.seeds)     # each seed starts the round elsewhere
        for key, overrides in order[shift % len(order):] + order[:shift % len(order)]:
            settings = ec.RenderSettings(seed=seed, **dict(default, **overrides), **common)
            cpu0 = time.process_time()
            film, stats = ec.render(scene, camera, settings)
            cpu[key].append(time.process_time() - cpu0)
            images[key].append(film.mean())
            seconds[key].append(stats.seconds)
        done = time.perf_counter() - t0
        print(f"  seed {seed}/{args.seeds}: {len(unique)} settings, {done:.0f} s so far, about "
              f"{done * (args.seeds - seed) / seed:.0f} s to go", flush=True)
    results = {key: {"seconds": float(np.mean(seconds[key])), "cpu_seconds": float(np.mean(cpu[key])),
                     "abs": decompose(np.stack(images[key]), ref, ref_var),
                     "rel": decompose(np.stack(images[key]), ref, ref_var, weights)} for key in unique}
    default_key = settings_key(default, {})
    out = [(knob, level, settings_key(default, o) == default_key, results[settings_key(default, o)])
           for knob, level, o in rows]
    return out, ref_text, default


def knobs_markdown(rows, ref_text, default, args, elapsed):
    d = next(r for r in rows if r[2])[3]
    table = []
    for knob, level, is_default, r in rows:
        a, rel = r["abs"], r["rel"]
        table.append((knob, fmt_level(level) + (" (default)" if is_default else ""), f"{r['seconds']:.2f}",
                      f"{r['cpu_seconds']:.2f}",
                      f"{a['variance']:.3e}", f"{a['bias2']:.2e} ± {a['bias2_se']:.1e}", f"{a['mse']:.3e}",
                      f"{rel['mse']:.3e}", f"{100 * a['mean_bias']:+.2f} ± {100 * a['mean_bias_se']:.2f} %",
                      f"{efficiency(a['mse'], r['seconds'], d['abs']['mse'], d['seconds']):.2f}",
                      f"{efficiency(rel['mse'], r['seconds'], d['rel']['mse'], d['seconds']):.2f}"))
    head = ("knob", "setting", "s / render", "CPU s / render", "variance", "bias² ± se", "MSE", "relMSE", "image-mean bias",
            "efficiency (MSE)", "efficiency (relMSE)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in table]
    by = {(k, lv): r for k, lv, _, r in rows}
    strat = by[("stratified", False)], by[("stratified", True)]
    (ind, st) = (strat[0]["abs"], strat[1]["abs"])
    gain = efficiency(st["mse"], strat[1]["seconds"], ind["mse"], strat[0]["seconds"])
    notes = [f"- Stratification gain (independent / stratified): variance x{ind['variance'] / st['variance']:.2f}, "
             f"efficiency x{gain:.2f}."]
    for mode in ("DIRECT", "WHITTED"):
        r, p = by[("estimator", mode)], by[("estimator", "PATH")]
        notes.append(f"- {mode} against PATH: image-mean bias {100 * r['abs']['mean_bias']:+.1f} % "
                     f"(PATH {100 * p['abs']['mean_bias']:+.2f} %), time x{r['seconds'] / p['seconds']:.2f}, "
                     f"bias² / PATH's MSE = {r['abs']['bias2'] / p['abs']['mse']:.1f}.")
    defaults = ", ".join(f"{k}={fmt_level(v)}" for k, v in default.items())
    quick = "**Quick smoke run** (not for quoting). " if args.quick else ""
    return (f"# Bias and variance per knob: Cornell box\n\n{quick}"
            f"Command: `./kajiya bench knobs {' '.join(args.argv)}`. "
            f"Cornell box at {args.size}x{args.size}, {args.spp} spp, K = {args.seeds} seeds (1..K) per setting, "
            f"{args.threads} threads; {platform.machine()}, {os.cpu_count()} CPUs, load average "
            f"{os.getloadavg()[0]:.2f} at the end; {elapsed:.0f} s in all; {default_backend()}. Default: {defaults}; every other row "
            "changes one knob (clamp sets sample_clamp_direct and sample_clamp_indirect together).\n\n"
            f"Reference: {ref_text}, box-downscaled to {args.size}x{args.size} where smaller (its variance divided "
            "by the pixels averaged). A Cycles reference is a separate renderer: the default row's bias² is the "
            "floor, the residual difference between the engines plus the reference's noise not removed by the "
            "subtraction (with the Cycles reference, v_p is its stderr², which the bias² column subtracts). Its "
            "bounce limit is the .blend's max bounces, so max_bounces 12 shows the (tiny) energy of bounces 9-12.\n\n"
            "Metrics, over the H·W·3 pixel-channels p: m_p is the mean of the K renders, s²_p their sample "
            "variance, r_p the reference, v_p its variance.\n\n"
            "- **variance** = mean_p s²_p: the variance of one render.\n"
            "- **bias²** = mean_p [(m_p − r_p)² − s²_p / K − v_p] (unbiased: E(m − r)² = b² + σ²/K + v); "
            "± is the standard error of that pixel mean.\n"
            "- **MSE** = variance + max(bias², 0): the expected squared error of one render; **relMSE** the same "
            "with weights 1 / (r_p² + 0.01).\n"
            "- **image-mean bias** = mean of the renders over pixels, channels and seeds / the reference's - 1 "
            "(± from the spread of the K frame means and the reference's noise).\n"
            "- **efficiency** = 1 / (MSE · t), t the mean seconds per render, relative to the default's "
            "(> 1: less error per second). **CPU s / render** (process CPU seconds, all threads) is shown "
            "beside the wall time because it hardly moves with the load other programs put on the machine: "
            "when the two disagree across rows, the wall times were disturbed.\n\n"
            + "\n".join(lines) + "\n\n" + "\n".join(notes) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench knobs", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="64x64, 4 spp, 3 seeds, written to out/bench_quick/")
    ap.add_argument("--size", type=int, default=128, help="must divide the reference's resolution (256)")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--reference", default=None, help="EXR reference (default: the first of " +
                    ", ".join(str(p.relative_to(REPO)) for p in REFERENCES) + ")")
    ap.add_argument("--out", default=None)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(argv)
    args.argv = argv
    if args.quick:
        args.size, args.spp, args.seeds = 64, 4, 3
    out = pathlib.Path(args.out or (REPO / ("out/bench_quick" if args.quick else "docs/benchmarks") / "knobs.md"))
    t0 = time.perf_counter()
    rows, ref_text, default = measure(args)
    text = knobs_markdown(rows, ref_text, default, args, time.perf_counter() - t0)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    print(f"wrote {out}")
    return rows
