"""Shared helpers of the benchmark parts (tools/bench/*.py): scenes, matched renders, references and error metrics.

Everything that needs Blender imports bpy inside the function, so the metrics and the reference reader load in a
plain Python (the unit tests in tests/tools/ use them without bpy).

Conventions: images are (H, W, 3) float64 linear radiance (Rec.709 scene-linear, W m^-2 sr^-1 in Blender's units),
row 0 = top of the picture, for Kajiya's film.mean() and for Cycles' EXR alike. Times are wall-clock seconds from
time.perf_counter(). A reference (tools/references.py) is a per-pixel mean and its standard error, whose square the
metrics subtract as the reference's own variance (0 where it is analytic); pixels that have no exact value (the
furnace's silhouette) are NaN and left out of every metric.

Metrics (over the finite pixels of the reference and all three channels):

    MSE    = mean((x - r)^2)
    RMSE   = sqrt(MSE)
    relMSE = mean((x - r)^2 / (r^2 + 0.01))

The reference r is itself an estimate with variance v per pixel. Independent of x, E[(x - r)^2] = (x - r_true)^2
+ v, so ``ref_var=v`` subtracts v from every squared error (and from r^2 in relMSE's denominator): unbiased for MSE;
for relMSE the remaining relative bias is of order 4 v / (r^2 + 0.01): at most 4e-4 for a reference whose relative
standard error is under 1 %.
"""
import dataclasses
import os
import pathlib
import platform
import re
import tempfile
import time

import numpy as np

TOOLS = pathlib.Path(__file__).resolve().parents[1]
REPO = TOOLS.parent
SCENES = REPO / "blend_scenes"
BENCH_DOCS = REPO / "docs" / "benchmarks"
REFS = BENCH_DOCS / "refs"
QUICK_OUT = REPO / "out" / "bench_quick"         # --quick runs write here, never over the committed docs
REL_EPS = 0.01                                    # relMSE's denominator offset (TESTING.md section E)
import addon_loader  # noqa: E402  (the one open-and-export helper)
from addon_loader import load_sidecar  # noqa: E402
from references import CYCLES_MATCHED, read_exr, read_reference  # the one reference format (bench/__init__: path)

SIDECAR_NOT_CYCLES = {"seeds", "max_bounces_series", "samples", "seed", "time_limit", "noise_floor_seed",
                      "noise_floor_samples"}


# --- scenes -------------------------------------------------------------------------------------------------------

def register_addon():
    """Load this repository as the ``kajiya`` extension in this process's bpy (idempotent); returns the module."""
    return addon_loader.register("kajiya")


def open_scene(name):
    """Open blend_scenes/<name>.blend in bpy; returns (bpy scene, sidecar dict)."""
    return addon_loader.open_scene(name)


def export(b_scene=None, width=None, height=None):
    """Export the open scene to the core: (core Scene, core Camera, export seconds) at ``width`` x ``height``, by
    default the render size (resolution x percentage)."""
    return addon_loader.export_open_scene(width, height, b_scene)


def open_and_export(name, width=None, height=None):
    """Open blend_scenes/<name>.blend and export it: (core Scene, core Camera, export seconds, bpy scene)."""
    b_scene, _ = open_scene(name)
    return (*export(b_scene, width, height), b_scene)


def matched_settings(sidecar, **overrides):
    """The core's RenderSettings matching the sidecar's Cycles block: same max_bounces; BSDF sampling only when
    Cycles uses forward path tracing; no Russian roulette before Cycles' min_light_bounces. 2 threads unless
    overridden. Any RenderSettings field may be overridden (samples, seed, time_limit, estimator, ...)."""
    from kajiya.engine_core import RenderSettings
    cycles = sidecar.get("cycles", {})
    base = RenderSettings()
    kw = {"threads": 2, "max_bounces": int(cycles.get("max_bounces", base.max_bounces)),
          "use_nee": cycles.get("direct_light_sampling_type", "MULTIPLE_IMPORTANCE_SAMPLING")
          != "FORWARD_PATH_TRACING",
          "rr_depth": max(base.rr_depth, int(cycles.get("min_light_bounces", 0)))}
    kw.update(overrides)
    return RenderSettings(**kw)


# --- renders ------------------------------------------------------------------------------------------------------

@dataclasses.dataclass
class Run:
    """One render. image (H, W, 3) float64 linear radiance, top row first; wall_s = export + render (Kajiya) or the
    whole bpy.ops.render.render call (Cycles: sync, BVH build, render, EXR write); render_s = the engine's own render
    time (Kajiya: RenderStats.seconds, which includes its BVH build; Cycles: the EXR's cycles.*.render_time);
    spp = samples per pixel reached (Cycles under a time limit: None, Cycles does not report it); paths = camera
    paths traced (0 when unknown); stats = Kajiya's RenderStats or Cycles' EXR header; film = Kajiya's Film."""
    engine: str
    image: np.ndarray
    wall_s: float
    render_s: float
    spp: object
    paths: int = 0
    stats: object = None
    film: object = None


def render_kajiya(name, reuse=None, **overrides):
    """Open (unless ``reuse`` = (core scene, camera, export_s) is given), export and render ``name`` with Kajiya's
    core at the sidecar-matched settings plus ``overrides`` (RenderSettings fields, e.g. samples=16 or
    samples=1 << 24, time_limit=5.0). Returns a Run."""
    from kajiya.engine_core import render
    sidecar = load_sidecar(name)
    if reuse is None:
        open_scene(name)
        reuse = export()
    scene, camera, export_s = reuse
    settings = matched_settings(sidecar, **overrides)
    t0 = time.perf_counter()
    film, stats = render(scene, camera, settings)
    wall = export_s + time.perf_counter() - t0
    return Run("Kajiya", film.mean(), wall, stats.seconds, stats.samples_done, stats.paths, stats, film)


def setup_cycles(b_scene, sidecar, threads=2):
    """Switch the open scene to Cycles with matched settings (CYCLES_MATCHED + the sidecar's Cycles block) and a
    float32 RGB EXR output."""
    b_scene.render.engine = 'CYCLES'
    for key, value in sidecar.get("cycles", {}).items():
        if key not in SIDECAR_NOT_CYCLES and hasattr(b_scene.cycles, key):
            setattr(b_scene.cycles, key, value)
    for key, value in CYCLES_MATCHED.items():
        setattr(b_scene.cycles, key, value)
    b_scene.render.threads_mode = 'FIXED'
    b_scene.render.threads = threads
    settings = b_scene.render.image_settings
    if hasattr(settings, "media_type"):      # 5.x keeps multilayer apart from the format; 4.x has no media_type
        settings.media_type = 'IMAGE'
    settings.file_format = 'OPEN_EXR'
    settings.color_mode = 'RGB'
    settings.color_depth = '32'
    b_scene.render.use_file_extension = False


def render_cycles(name, samples=16, seed=0, time_limit=0.0, threads=2, reopen=True, max_bounces=None):
    """Render ``name`` with Cycles through bpy.ops.render.render at matched settings. With ``time_limit`` > 0 the
    render runs until Cycles' own time limit (scene.cycles.time_limit, which excludes scene sync) with an
    unbounded sample count. Returns a Run (image read back from the EXR, top row first)."""
    import bpy
    if reopen:
        open_scene(name)
    b_scene, sidecar = bpy.context.scene, load_sidecar(name)
    setup_cycles(b_scene, sidecar, threads)
    if max_bounces is not None:
        b_scene.cycles.max_bounces = max_bounces
    b_scene.cycles.seed = seed
    b_scene.cycles.time_limit = float(time_limit)
    b_scene.cycles.samples = (1 << 24) if time_limit > 0 else int(samples)
    with tempfile.TemporaryDirectory(prefix="kajiya_bench_") as tmp:
        path = pathlib.Path(tmp) / "cycles.exr"
        b_scene.render.filepath = str(path)
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        wall = time.perf_counter() - t0
        if not path.exists():
            raise RuntimeError(f"Cycles wrote no image for {name}")
        image, header = read_exr(path)
        image = image[..., :3]
    render_s = _cycles_seconds(header, "render_time")
    spp = None if time_limit > 0 else int(samples)
    pixels = image.shape[0] * image.shape[1]
    return Run("Cycles", image, wall, render_s if render_s is not None else wall, spp,
               pixels * spp if spp else 0, header)


def cycles_seed_mean(name, seeds, samples, threads=2):
    """Cycles renders of the open scene ``name``, one per seed of ``seeds``, at ``samples`` spp each (the
    converged references): (per-pixel mean (H, W, 3), standard error of that mean over the seeds (ddof 1), each
    render's image mean per channel (K, 3), each render's wall seconds). Welford's running sums: one image held."""
    mean = m2 = None
    image_means, seconds = [], []
    for k, seed in enumerate(seeds, 1):
        run = render_cycles(name, samples=samples, seed=seed, threads=threads, reopen=False)
        if not np.all(np.isfinite(run.image)):
            raise RuntimeError(f"{name} seed {seed}: non-finite pixels")
        if mean is None:
            mean, m2 = np.zeros_like(run.image), np.zeros_like(run.image)
        delta = run.image - mean
        mean += delta / k
        m2 += delta * (run.image - mean)
        image_means.append(run.image.mean(axis=(0, 1)))
        seconds.append(round(run.wall_s, 2))
        print(f"  {name} seed {seed}: {samples} spp in {run.wall_s:.1f} s, image mean {image_means[-1].round(4)}",
              flush=True)
    k = len(seeds)
    stderr = np.sqrt(m2 / (k - 1) / k) if k > 1 else np.zeros_like(mean)
    return mean, stderr, np.array(image_means), seconds


def _cycles_seconds(header, key):
    """Seconds from Cycles' EXR metadata 'cycles.<view layer>.<key>' ('[hh:]mm:ss.ff'), or None."""
    for k, v in header.items():
        if k.startswith("cycles.") and k.endswith("." + key):
            parts = [float(p) for p in re.split("[:]", str(v))]
            seconds = 0.0
            for p in parts:
                seconds = seconds * 60.0 + p
            return seconds
    return None


# --- EXR and references -------------------------------------------------------------------------------------------

def reference_path(name, ref_dir=None):
    return pathlib.Path(ref_dir or REFS) / f"{name}.exr"


def load_reference(name, ref_dir=None):
    """The converged reference of blend_scenes/<name>: <ref_dir or docs/benchmarks/refs>/<name>.exr, a
    references.Reference (made by tools/make_bench_refs.py). Raises FileNotFoundError when it has not been made."""
    return read_reference(reference_path(name, ref_dir))


# --- metrics ------------------------------------------------------------------------------------------------------

def _squared_errors(x, ref, ref_var):
    x, ref = np.asarray(x, np.float64), np.asarray(ref, np.float64)
    if x.shape != ref.shape:
        raise ValueError(f"image {x.shape} and reference {ref.shape} differ in shape")
    valid = np.isfinite(ref)
    d2 = (x[valid] - ref[valid]) ** 2
    r2 = ref[valid] ** 2
    if ref_var is not None:
        v = np.asarray(ref_var, np.float64)[valid]
        d2, r2 = d2 - v, r2 - v
    return d2, r2


def mse(x, ref, ref_var=None):
    """mean((x - r)^2) over the finite pixels of ``ref`` and all channels; with ``ref_var`` (the per-pixel
    variance of the reference mean) that variance is subtracted, which makes it unbiased for the error against the
    true image (it can come out slightly negative when x is as noisy as the reference)."""
    d2, _ = _squared_errors(x, ref, ref_var)
    return float(d2.mean())


def rmse(x, ref, ref_var=None):
    """sqrt(MSE) in the image's radiance units (negative corrected MSE gives 0)."""
    return float(np.sqrt(max(mse(x, ref, ref_var), 0.0)))


def rel_mse(x, ref, ref_var=None, eps=REL_EPS):
    """relMSE = mean((x - r)^2 / (r^2 + eps)), eps = 0.01, over finite reference pixels and channels (unitless).
    With ``ref_var``: mean(((x - r)^2 - v) / (r^2 - v + eps)), the reference's own noise removed from numerator
    and denominator; what bias remains is second order in the reference's noise (relative size ~4 v / (r^2 +
    eps)). The denominator is kept >= eps / 2."""
    d2, r2 = _squared_errors(x, ref, ref_var)
    return float(np.mean(d2 / np.maximum(r2 + eps, 0.5 * eps)))


def errors(image, reference, corrected=True):
    """{'rmse', 'rel_mse', 'rmse_raw', 'rel_mse_raw'} of ``image`` against a Reference: corrected for the
    reference's noise, and raw."""
    var = reference.var if corrected else None
    return {"rmse": rmse(image, reference.mean, var), "rel_mse": rel_mse(image, reference.mean, var),
            "rmse_raw": rmse(image, reference.mean), "rel_mse_raw": rel_mse(image, reference.mean)}


def downscale(mean, var, factor):
    """Box-downscale an (H, W, C) image by an integer factor, and the variance of its estimate (pixels
    independent: the variance of a mean of f² pixels is their mean variance / f²)."""
    if factor == 1:
        return mean, var
    h, w, c = mean.shape
    if h % factor or w % factor:
        raise ValueError(f"{w}x{h} does not downscale by {factor}")
    shape = (h // factor, factor, w // factor, factor, c)
    return mean.reshape(shape).mean(axis=(1, 3)), var.reshape(shape).mean(axis=(1, 3)) / factor ** 2


def loglog_fit(x, y):
    """Least-squares line through (log x, log y) over positive pairs: (slope, intercept) with log = ln;
    y ~ exp(intercept) * x^slope. (nan, nan) with fewer than two points."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return float("nan"), float("nan")
    slope, intercept = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return float(slope), float(intercept)


def time_to_target(t, err, target):
    """Time at which ``err`` falls to ``target``, from measured (t, err) pairs: ('measured', t*) interpolated
    log-log between the two measured points that bracket the target (the first crossing in time order);
    ('below', t_first) when the fastest measured point is already below the target (t* < t_first); else ('fit', t*)
    from the log-log fit of all points (an extrapolation); else ('none', nan)."""
    t, err = np.asarray(t, np.float64), np.asarray(err, np.float64)
    ok = (t > 0) & (err > 0)
    order = np.argsort(t[ok])
    lt, le = np.log(t[ok][order]), np.log(err[ok][order])
    lg = np.log(target)
    below = np.flatnonzero(le <= lg)
    if len(below) and below[0] == 0:
        return "below", float(np.exp(lt[0]))
    if len(below):
        i = below[0]
        f = (lg - le[i - 1]) / (le[i] - le[i - 1])
        return "measured", float(np.exp(lt[i - 1] + f * (lt[i] - lt[i - 1])))
    slope, intercept = loglog_fit(t[ok], err[ok])
    if np.isfinite(slope) and slope < -0.05:                  # a flat curve never gets there
        return "fit", float(np.exp((lg - intercept) / slope))
    return "none", float("nan")


# --- reporting ----------------------------------------------------------------------------------------------------

def machine_line():
    """One line naming the machine and software of this run, for the head of a benchmark table."""
    try:
        load = "load average %.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        load = "load average n/a"
    try:
        import bpy
        blender = f"Blender {bpy.app.version_string}"
    except ImportError:
        blender = "no bpy"
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (f"{platform.machine()}, {cpus} CPUs ({_cpu_model()}), {platform.system()}, "
            f"Python {platform.python_version()}, {blender}, {load} at the start, "
            f"{time.strftime('%Y-%m-%d %H:%M')}")


def _cpu_model():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def md_table(headers, rows):
    """A Markdown table (string) from header names and rows of already-formatted cells."""
    out = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out) + "\n"


def fmt(x, digits=3):
    """A number for a table: '—' for None/NaN, else ``digits`` significant figures."""
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "—"
    return f"{x:.{digits}g}"


def out_dir(quick):
    """Where a part writes: docs/benchmarks/ for a full run, out/bench_quick/ for --quick."""
    d = QUICK_OUT if quick else BENCH_DOCS
    d.mkdir(parents=True, exist_ok=True)
    return d


# --- backends -----------------------------------------------------------------------------------------------------

BACKENDS = ("COMPILED", "NUMPY")                  # RenderSettings.backend values a part compares (AUTO resolves to one)


def add_backend_arg(ap):
    """The parts' ``--backend`` option: a comma-separated list of COMPILED and NUMPY (default both, side by side)."""
    ap.add_argument("--backend", default=",".join(BACKENDS),
                    help=f"Kajiya backends to measure, comma-separated (default {','.join(BACKENDS)})")


def parse_backends(text):
    """('COMPILED', 'NUMPY', ...) from ``--backend``'s text, validated, order kept, duplicates dropped."""
    names = tuple(dict.fromkeys(b.strip().upper() for b in str(text).split(",") if b.strip()))
    unknown = [b for b in names if b not in BACKENDS]
    if unknown or not names:
        raise SystemExit(f"--backend: expected a comma-separated list of {', '.join(BACKENDS)}, got {text!r}")
    return names


def default_backend():
    """The backend a render with RenderSettings' default (AUTO) gets in this process, and why when not compiled:
    one phrase for the head of a part that renders on the default backend only (knobs, presets)."""
    from kajiya.engine_core import kernels
    backend = os.environ.get("KAJIYA_BACKEND", "AUTO").upper()
    chosen, note = kernels.resolve(backend if backend in kernels.BACKENDS else "AUTO")
    return f"Kajiya backend {chosen} (RenderSettings.backend AUTO" + (f"; {note})" if note and chosen != "COMPILED"
                                                                       else ")")
