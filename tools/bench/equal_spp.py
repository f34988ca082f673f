"""Equal-spp noise, Kajiya against Cycles: which engine's estimator is noisier at the same samples, and where.

    ./kajiya bench equal_spp [--quick] [--scenes spheres] [--seeds 32] [--spp 64] [--backend COMPILED]

Per scene, ``--seeds`` renders of ``--spp`` samples on each engine (Kajiya per backend of ``--backend``; Cycles at
matched settings, common.py), each against the scene's converged reference (docs/benchmarks/refs/, its own noise
subtracted): relMSE per pixel e = ((x - r)^2 - v) / max(r^2 - v + 0.01, 0.005), as common.rel_mse. It is split by
the object a pixel shows (Cycles' Object Index pass at 1 spp, every mesh given its own index, 0 = the world: one
jittered sample per pixel, so a pixel on an object's edge goes to either side), as each region's share of the
image's relMSE (the shares sum to it). The ratio Kajiya / Cycles of the mean share over the seeds comes with a
bootstrap 95 % interval (the seeds of each engine resampled on their own), and a wider one at 1 - 0.05 / m for the m
rows of the table (Bonferroni): with no difference anywhere, one of m 95 % intervals excludes 1 with probability up
to 1 - 0.95^m, so only the wider interval makes one region's difference a finding. Cycles' seeds (0 ..) stay apart
from its reference's (tools/make_bench_refs.SEED0 on).

Writes equal_spp.md into docs/benchmarks/ (out/bench_quick/ with --quick: 4 seeds of 16 spp).
"""
import argparse
import pathlib
import tempfile
import time

import numpy as np

from . import common as bc

SCENES = ["spheres"]
QUICK = {"seeds": 4, "spp": 16}
BOOTSTRAP = 4000
WORLD = "(world)"


# --- pure helpers (tests/tools/test_bench_equal_spp.py) ------------------------------------------------------------

def pixel_rel_mse(x, ref, ref_var, eps=bc.REL_EPS):
    """(H, W) relMSE of each pixel (mean over its channels), the reference's noise subtracted as common.rel_mse
    does; NaN where the reference is not finite."""
    x, ref, v = (np.asarray(a, np.float64) for a in (x, ref, ref_var))
    e = ((x - ref) ** 2 - v) / np.maximum(ref ** 2 - v + eps, 0.5 * eps)
    return e.mean(axis=-1)


def region_shares(e, index, labels):
    """{label: its share of the image's relMSE}: sum of e over the region's finite pixels / finite pixels of the
    image, for index value k = position in ``labels``. The shares of all labels sum to the image's relMSE."""
    finite = np.isfinite(e)
    n = max(int(finite.sum()), 1)
    return {label: float(e[finite & (index == k)].sum()) / n for k, label in enumerate(labels)}


def ratio_interval(a, b, rng, resamples=BOOTSTRAP, level=0.95):
    """(mean(a) / mean(b), the (1 - level) / 2 and (1 + level) / 2 quantiles of that ratio over bootstrap
    resamples of a and of b, each on its own): a, b the per-seed values of two independent engines. NaNs when
    mean(b) is not positive (a region whose error the reference's noise correction took to 0 or below)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if not b.mean() > 0.0:
        return float("nan"), float("nan"), float("nan")
    ia = rng.integers(0, len(a), (resamples, len(a)))
    ib = rng.integers(0, len(b), (resamples, len(b)))
    with np.errstate(divide="ignore", invalid="ignore"):
        boot = a[ia].mean(axis=1) / b[ib].mean(axis=1)
    lo, hi = np.nanpercentile(boot, [50 * (1 - level), 50 * (1 + level)])
    return float(a.mean() / b.mean()), float(lo), float(hi)


# --- renders ------------------------------------------------------------------------------------------------------

def object_regions(b_scene):
    """(index (H, W) int, labels): the mesh each pixel's centre sees in the open scene (Cycles' Object Index pass,
    1 spp, each mesh given pass_index 1.. in name order; 0 the world), labels[k] its name. The objects' pass indices
    and the view layer's toggle are restored."""
    import bpy
    import OpenEXR
    meshes = sorted(o.name for o in b_scene.objects if o.type == 'MESH')
    saved = {n: bpy.data.objects[n].pass_index for n in meshes}
    layer = b_scene.view_layers[0]
    saved_toggle = layer.use_pass_object_index
    compat = bc.addon_loader.compat()
    try:
        for k, n in enumerate(meshes, 1):
            bpy.data.objects[n].pass_index = k
        layer.use_pass_object_index = True
        bc.setup_cycles(b_scene, {})
        b_scene.cycles.samples = 1
        compat.set_multilayer_exr(b_scene.render.image_settings)
        with tempfile.TemporaryDirectory(prefix="kajiya_bench_") as tmp:
            path = pathlib.Path(tmp) / "index.exr"
            b_scene.render.filepath = str(path)
            bpy.ops.render.render(write_still=True)
            with OpenEXR.File(str(path)) as f:
                channels = {n: np.asarray(c.pixels) for part in f.parts for n, c in part.channels.items()}
    finally:
        for n, k in saved.items():
            bpy.data.objects[n].pass_index = k
        layer.use_pass_object_index = saved_toggle
    key = next(k for k in channels if "Object Index" in k or "IndexOB" in k)
    index = np.rint(channels[key]).astype(np.int64)
    return (index[..., 0] if index.ndim == 3 else index), [WORLD] + meshes


def measure(name, seeds, spp, backends):
    """({engine: (seeds, regions + 1) per-seed shares, the image's relMSE last}, labels, the (H, W) region index,
    {engine: render seconds})."""
    reference = bc.load_reference(name)
    scene, camera, export_s, b_scene = bc.open_and_export(name)
    index, labels = object_regions(b_scene)
    engines, seconds = {}, {}

    def row(image):
        if not np.all(np.isfinite(image)):
            raise RuntimeError(f"{name}: a render with non-finite pixels")
        e = pixel_rel_mse(image, reference.mean, reference.var)
        shares = list(region_shares(e, index, labels).values())     # in the order of labels
        return shares + [sum(shares)]                     # the shares sum to the image's relMSE

    for backend in backends:
        t0 = time.perf_counter()
        engines[f"Kajiya {backend}"] = np.array([row(bc.render_kajiya(name, reuse=(scene, camera, export_s),
                                                                      samples=spp, seed=s, backend=backend).image)
                                                 for s in range(seeds)])
        seconds[f"Kajiya {backend}"] = time.perf_counter() - t0
        print(f"  {name} Kajiya {backend}: {seeds} x {spp} spp in {seconds[f'Kajiya {backend}']:.1f} s", flush=True)
    t0 = time.perf_counter()
    engines["Cycles"] = np.array([row(bc.render_cycles(name, samples=spp, seed=s, reopen=False).image)
                                  for s in range(seeds)])
    seconds["Cycles"] = time.perf_counter() - t0
    print(f"  {name} Cycles: {seeds} x {spp} spp in {seconds['Cycles']:.1f} s", flush=True)
    return engines, labels, index, seconds


def section(name, engines, labels, index, seconds, seeds, spp, rng):
    """The Markdown section of one scene."""
    rows = []
    cycles = engines["Cycles"]
    kajiyas = [e for e in engines if e != "Cycles"]
    shown = [k for k in range(len(labels) + 1) if k == len(labels) or (index == k).any()]
    wide = 1 - 0.05 / len(shown)
    for k in shown:
        label = "whole image" if k == len(labels) else labels[k]
        pixels = int(index.size if k == len(labels) else (index == k).sum())
        cells = [f"**{label}**" if k == len(labels) else label, pixels, bc.fmt(cycles[:, k].mean(), 4)]
        for e in kajiyas:
            ratio, lo, hi = ratio_interval(engines[e][:, k], cycles[:, k], rng)
            _, wlo, whi = ratio_interval(engines[e][:, k], cycles[:, k], rng, level=wide)
            cells += [bc.fmt(engines[e][:, k].mean(), 4), f"**{ratio:.3f}** [{lo:.3f}, {hi:.3f}]",
                      f"[{wlo:.3f}, {whi:.3f}]"]
        rows.append(cells)
    headers = ["region (the object a pixel shows)", "pixels", "Cycles relMSE share"]
    for e in kajiyas:
        headers += [f"{e} share", f"{e} / Cycles [95 %]", f"[{100 * wide:.1f} %, Bonferroni]"]
    whole = {e: engines[e][:, -1] for e in engines}
    spread = "; ".join(f"{e} {v.min():.3g}-{v.max():.3g}" for e, v in whole.items())
    times = ", ".join(f"{e} {s:.0f} s" for e, s in seconds.items())
    return (f"## {name}\n\n{seeds} seeds x {spp} spp per engine (render time: {times}). One render's relMSE ranges "
            f"over the seeds: {spread}.\n\n" + bc.md_table(headers, rows) + "\n")


def _reference_seed0():
    """The first seed of the converged references (tools/make_bench_refs.SEED0), which Cycles' seeds here stay
    below."""
    import make_bench_refs
    return make_bench_refs.SEED0


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench equal_spp", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="4 seeds of 16 spp, to out/bench_quick/")
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--seeds", type=int, default=32)
    ap.add_argument("--spp", type=int, default=64)
    bc.add_backend_arg(ap)
    ap.set_defaults(backend="COMPILED")
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds, args.spp = QUICK["seeds"], QUICK["spp"]
    seed0 = _reference_seed0()
    if not 2 <= args.seeds <= seed0:
        ap.error(f"--seeds: from 2 (the interval resamples the seeds) to {seed0} (Cycles' seeds 0.. stay apart "
                 f"from its references')")
    backends = bc.parse_backends(args.backend)
    bc.register_addon()
    rng = np.random.default_rng(0)
    started, load = time.perf_counter(), bc.machine_line()
    parts = []
    for name in [s for s in args.scenes.split(",") if s]:
        engines, labels, index, seconds = measure(name, args.seeds, args.spp, backends)
        parts.append(section(name, engines, labels, index, seconds, args.seeds, args.spp, rng))
    head = (f"# Equal-spp noise: Kajiya against Cycles\n\nCommand: `./kajiya bench equal_spp"
            f"{' --quick' if args.quick else ''}`. {load}; {time.perf_counter() - started:.0f} s in all.\n\n"
            + __doc__.split("\n\n", 2)[2].split("\n\nWrites")[0].replace("\n", " ") + "\n\n")
    out = bc.out_dir(args.quick) / "equal_spp.md"
    out.write_text(head + "".join(parts))
    print(f"wrote {out}", flush=True)
    return 0
