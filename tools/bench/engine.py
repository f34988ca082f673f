"""Engine benchmark: where Kajiya's time and memory go, on the Cornell box of blend_scenes/.

    ./kajiya bench engine [--quick] [--size 256] [--samples 8] [--threads 2] [--parts ...] [--backend COMPILED,NUMPY]

Writes docs/benchmarks/engine.md (``--quick``: out/bench_quick/engine.md, a smoke run) with, from one run:
  1. engine rays/s against raw embreex rays/s on the same rays: every batch the engine sends to Embree is recorded
     (Accel.intersect / Accel.occluded wrapped here) and replayed through a bare embreex scene of the same vertices
     with the same number of threads;
  2. thread scaling 1 -> N (paths/s ratio) and CPU utilisation (process CPU seconds / wall seconds);
  3. samples/s (samples per pixel completed per second) and paths/s;
  4. peak memory at several resolutions (tracemalloc, which numpy reports to, and the peak resident set, each in
     a fresh process): memory beyond the film, per path in flight;
  5. time to first pixel, core and add-on;
  6. export + BVH build of a 1M-triangle mesh, and a profile of the export;
  7. a cProfile of one wave: self time by function and by module.
Parts 1-3 and 7 run once per backend of ``--backend`` (default both, a column each), with the warm-cache cost of
the compiled kernels (engine_core.kernels.warm() in a fresh process); 4-6 on the default backend (AUTO).
Parts 1-3 are here (measure_threads is also the speed part's Kajiya measurement), 4 in engine_memory.py, 5-7 in
engine_timings.py. Figures are ratios from one run on one machine; absolute seconds depend on its load.
"""
import argparse
import contextlib
import importlib
import json
import os
import pathlib
import platform
import re
import subprocess
import sys
import time
import types
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .common import REPO, add_backend_arg, md_table, open_and_export, parse_backends

PKG = "kajiya"          # the name tools/addon_loader.py registers the repository under
FAR = np.float32(3.0e38)

# ---------------------------------------------------------------------------------------------- pure helpers
def t_far(n, t_max):
    """(n,) float32 ray extents as Accel passes them to Embree: t_max (scalar, array or None = infinity) capped."""
    far = np.empty(n, np.float32)
    far[:] = FAR if t_max is None else np.minimum(t_max, FAR)
    return far


def harmless_rays(o, d):
    """Contiguous float32 copies of (o, d) with non-finite rays replaced, as Accel does before Embree; and the
    (N,) bool mask of the finite ones."""
    o, d = np.array(o, np.float32, order="C"), np.array(d, np.float32, order="C")
    ok = np.isfinite(o).all(axis=1) & np.isfinite(d).all(axis=1)
    o[~ok], d[~ok] = 0.0, (0.0, 0.0, 1.0)
    return o, d, ok


def module_of(filename, funcname, repo=REPO):
    """The module a cProfile entry belongs to: a repository path, a site-packages package, 'stdlib', or for C
    functions the package of their type ("numpy (C)", "embreex (C)", "builtins (C)")."""
    if filename == "~":
        m = re.search(r"of '([\w.]+)' objects", funcname) or re.search(r"built-in method ([\w.]+)\.\w+", funcname)
        return (m.group(1).split(".")[0] if m and "." in m.group(1) else "builtins") + " (C)"
    path = pathlib.Path(filename)
    parts = path.parts
    if "site-packages" in parts and parts.index("site-packages") + 1 < len(parts):
        return parts[parts.index("site-packages") + 1].split(".")[0]
    try:
        return path.resolve().relative_to(repo).as_posix()
    except (ValueError, OSError):
        return "stdlib"


def group_self_time(stats, repo=REPO):
    """cProfile stats dict {(file, line, func): (cc, nc, tt, ct, callers)} -> [(module, self seconds, calls)],
    largest first."""
    total = {}
    for (filename, _, funcname), (_, nc, tt, _, _) in stats.items():
        key = module_of(filename, funcname, repo)
        seconds, calls = total.get(key, (0.0, 0))
        total[key] = (seconds + tt, calls + nc)
    return sorted(((k, s, c) for k, (s, c) in total.items()), key=lambda r: -r[1])


def top_functions(stats, n=15, key=2, repo=REPO):
    """[(label, self s, cumulative s, calls)] of the n largest entries by self (key=2) or cumulative (key=3) time."""
    rows = sorted(stats.items(), key=lambda kv: -kv[1][key])[:n]
    out = []
    for (filename, line, funcname), (_, nc, tt, ct, _) in rows:
        where = module_of(filename, funcname, repo)
        label = funcname if filename == "~" else f"{where}:{line} {funcname}"
        out.append((label, tt, ct, nc))
    return out


# ------------------------------------------------------------------------------------- ray recording, replay
class RayRecorder:
    """While active, every Accel.intersect / Accel.occluded call keeps a copy of its rays (as Embree receives
    them) and of the engine's answer: batches of (kind, o, d, far, answer), kind INTERSECT or OCCLUDED."""

    def __init__(self, accel_class):
        self.accel_class = accel_class
        self.batches = []
        self.accels = []

    def _keep(self, accel, kind, o, d, t_max, answer):
        if not any(a is accel for a in self.accels):
            self.accels.append(accel)
        o32, d32, _ = harmless_rays(o, d)
        self.batches.append((kind, o32, d32, t_far(len(o32), t_max), answer))

    def __enter__(self):
        cls, rec = self.accel_class, self
        self._orig = (cls.intersect, cls.occluded)
        orig_hit, orig_occ = self._orig

        def intersect(accel, o, d, t_max=None, *args, **kw):
            hits = orig_hit(accel, o, d, t_max, *args, **kw)
            rec._keep(accel, "INTERSECT", o, d, t_max, np.array(hits.prim, np.int64))
            return hits

        def occluded(accel, o, d, t_max, *args, **kw):
            blocked = orig_occ(accel, o, d, t_max, *args, **kw)
            rec._keep(accel, "OCCLUDED", o, d, t_max, np.array(blocked, bool))
            return blocked

        cls.intersect, cls.occluded = intersect, occluded
        return self

    def __exit__(self, *exc):
        self.accel_class.intersect, self.accel_class.occluded = self._orig
        return False

    @property
    def rays(self):
        return sum(len(b[1]) for b in self.batches)


def raw_scene(vertices, robust=True):
    """A bare embreex scene of (T, 3, 3) float32 triangles, robust as the engine's, committed."""
    from embreex import rtcore as rtc
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh
    scene = rtcs.EmbreeScene(rtc.EmbreeDevice(), robust=robust)
    TriangleMesh(scene, np.ascontiguousarray(vertices, np.float32))
    scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32))
    return scene


def replay(scene, batches, threads):
    """Trace every batch through ``scene`` on ``threads`` threads (batches spread over them as they come).

    Returns (wall seconds, thread-seconds inside run(), fraction of finite rays whose answer matches the recorded
    one). Extents are copied before the clock starts: Embree writes hit distances into them.
    """
    dists = [b[3].copy() for b in batches]
    answers = [None] * len(batches)
    busy = []

    def one(i):
        kind, o, d, _, _ = batches[i]
        t0 = time.perf_counter()
        if kind == "INTERSECT":
            answers[i] = scene.run(o, d, dists=dists[i], output=1)["primID"]
        else:
            answers[i] = scene.run(o, d, dists=dists[i], query="OCCLUDED")
        busy.append(time.perf_counter() - t0)

    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=threads) as pool:
        list(pool.map(one, range(len(batches))))
    wall = time.perf_counter() - t0
    same = total = 0
    for (kind, o, d, _, want), got in zip(batches, answers):
        got = got.astype(np.int64) if kind == "INTERSECT" else got != -1
        ok = np.isfinite(o).all(axis=1)
        same += int(np.count_nonzero((got == want) & ok))
        total += int(np.count_nonzero(ok))
    return wall, float(sum(busy)), same / max(total, 1)

# --------------------------------------------------------------------------------------------- bpy side
def load_kajiya():
    import addon_loader
    return addon_loader.register(PKG)


def export_cornell(width=None, height=None):
    """Open blend_scenes/cornell_box.blend and export it at width x height (default: the file's resolution);
    returns (scene, camera, export seconds, max_bounces of the file)."""
    scene, camera, export_s, b_scene = open_and_export("cornell_box", width, height)
    return scene, camera, export_s, int(b_scene.cycles.max_bounces)


def core():
    """The core's modules as the add-on loaded them (kajiya.engine_core...)."""
    import importlib
    load_kajiya()
    return (importlib.import_module(f"{PKG}.engine_core"), importlib.import_module(f"{PKG}.engine_core.render"),
            importlib.import_module(f"{PKG}.engine_core.accel"))


def timed_render(scene, camera, settings):
    """render() with wall and process CPU seconds around it; returns (film, stats, cpu seconds / wall)."""
    ec, _, _ = core()
    cpu0, t0 = time.process_time(), time.perf_counter()
    film, stats = ec.render(scene, camera, settings)
    return film, stats, (time.process_time() - cpu0) / max(time.perf_counter() - t0, 1e-9)

# ------------------------------------------------------------------------------ 1-3: rays/s, threads, paths/s
def measure_threads(scene, camera, threads, repeats, **settings):
    """Engine renders on 1 and ``threads`` threads after a 1-spp warm-up: {thread count: (RenderStats, CPU
    utilisation)} of the fastest of ``repeats``. ``settings``: RenderSettings fields (samples, max_bounces, seed)."""
    ec, _, _ = core()
    thread_counts = sorted({1, threads})
    runs = {t: [] for t in thread_counts}
    ec.render(scene, camera, ec.RenderSettings(threads=threads, **dict(settings, samples=1)))   # warm-up
    for _ in range(repeats):
        for t in reversed(thread_counts):
            _, stats, util = timed_render(scene, camera, ec.RenderSettings(threads=t, **settings))
            runs[t].append((stats, util))
    return {t: min(v, key=lambda r: r[0].seconds) for t, v in runs.items()}


@contextlib.contextmanager
def forced_processes():
    """Bench-only: every render() inside runs its waves on forked processes, whatever the backend (render.py runs
    the compiled backend on threads) and whatever workers.fork_is_safe says (Python >= 3.12 in a multi-threaded
    process: bpy's). The render module's ``workers`` is swapped for a shim whose Pool forks; nothing else changes."""
    _, render_mod, _ = core()
    workers = importlib.import_module(f"{PKG}.engine_core.workers")

    class Forked(workers.Pool):
        def __init__(self, kind, n, *rest):
            saved = workers.fork_is_safe
            workers.fork_is_safe = lambda: True
            try:
                super().__init__("PROCESSES", n, *rest)
            finally:
                workers.fork_is_safe = saved

    render_mod.workers = types.SimpleNamespace(Pool=Forked)
    try:
        yield
    finally:
        render_mod.workers = workers


def worker_kind(backend, threads):
    """The pool render() uses for ``backend`` with the default workers (AUTO) in this process."""
    if backend == "COMPILED":
        return "THREADS"
    return importlib.import_module(f"{PKG}.engine_core.workers").resolve("AUTO", threads)


def bench_throughput(scene, camera, args):
    """Per backend: engine renders on 1 and N threads (best of ``repeats``), N forked processes, one recorded
    render, and the replay of its rays through a bare embreex scene. {backend: results}."""
    ec, _, accel_mod = core()
    thread_counts = sorted({1, args.threads})
    out, scene_raw = {}, None
    for backend in args.backends:
        print(f"  backend {backend}", flush=True)
        base = dict(samples=args.samples, max_bounces=args.max_bounces, seed=0, backend=backend)
        best = measure_threads(scene, camera, args.threads, args.repeats, **base)
        with forced_processes():
            forked = min((timed_render(scene, camera, ec.RenderSettings(threads=args.threads, workers="PROCESSES",
                                                                         **base))[1:] for _ in range(args.repeats)),
                         key=lambda r: r[0].seconds)                   # (stats, utilisation)
        # threads: the recorder sees every query in this process; the compiled backend's fused bounce traces its
        # rays inside the kernels (kernels/embree.py), so this one render sends the same rays through Accel
        kernel_path = importlib.import_module(f"{PKG}.engine_core.kernels.path") if backend == "COMPILED" else None
        fused = kernel_path.FUSED if kernel_path else None
        with RayRecorder(accel_mod.Accel) as rec:
            if kernel_path:
                kernel_path.FUSED = False
            try:
                ec.render(scene, camera, ec.RenderSettings(threads=args.threads, workers="THREADS", **base))
            finally:
                if kernel_path:
                    kernel_path.FUSED = fused
        if scene_raw is None:
            scene_raw = raw_scene(rec.accels[0].vertices)
            replay(scene_raw, rec.batches[:4], 1)                       # warm-up
        raw = {t: min((replay(scene_raw, rec.batches, t) for _ in range(args.repeats)), key=lambda r: r[0])
               for t in reversed(thread_counts)}
        kinds = [b[0] for b in rec.batches]
        out[backend] = {"best": best, "processes": forked, "raw": raw, "rays_recorded": rec.rays,
                        "batches": len(rec.batches), "shadow_batches": kinds.count("OCCLUDED"),
                        "shadow_rays": sum(len(b[1]) for b in rec.batches if b[0] == "OCCLUDED"),
                        "pixels": camera.width * camera.height, "triangles": len(rec.accels[0].vertices),
                        "kind": worker_kind(backend, args.threads)}
        del rec
    return out


WARM_SCRIPT = """
import json, sys, time
sys.path[:0] = {paths!r}
import addon_loader
addon_loader.register({pkg!r})
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
from {pkg}.engine_core import kernels
reason = kernels.warm()
t2 = time.perf_counter()
print("WARM " + json.dumps({{"numba_import_s": t1 - t0, "warm_s": t2 - t1, "total_s": t2 - t0, "reason": reason}}))
"""


def bench_warm(runs=2):
    """engine_core.kernels.warm() in ``runs`` fresh processes of this Python (the kernels' cache is warm: this
    process rendered with them): [{numba_import_s, warm_s, total_s, reason}], one per process."""
    script = WARM_SCRIPT.format(paths=[str(REPO / "tools"), str(REPO)], pkg=PKG)
    results = []
    for _ in range(runs):
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
        line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("WARM ")), None)
        if line is None:
            raise RuntimeError(f"warm-up process failed ({proc.returncode}): {proc.stderr[-2000:]}")
        results.append(json.loads(line[5:]))
    return results


def _per_backend(results, label_fns):
    """Rows (label, cell per backend) from [(label, fn(backend results) -> cell)]."""
    return [(label, *(fn(r) for r in results.values())) for label, fn in label_fns]


def throughput_section(results, args, warm=None):
    n_t = args.threads

    def eng(r):
        s = r["best"][n_t][0]
        return s.rays / s.seconds

    def raw(r):
        return r["rays_recorded"] / r["raw"][n_t][0]

    def pps(stats):
        return stats.paths / stats.seconds

    def scaling(r):
        return pps(r["best"][n_t][0]) / pps(r["best"][1][0])

    rows = _per_backend(results, [
        ("Rays per render (closest hit + shadow), engine count / recorded",
         lambda r: f"{r['best'][n_t][0].rays} / {r['rays_recorded']}"),
        ("Batches (shadow batches); mean rays per batch",
         lambda r: f"{r['batches']} ({r['shadow_batches']}); {r['rays_recorded'] / max(r['batches'], 1):.0f}"),
        ("Closest-hit rays per Embree call (RenderStats.rays_per_query: wave occupancy)",
         lambda r: f"{r['best'][n_t][0].rays_per_query:,.0f}"),
        ("Shadow-ray share of rays", lambda r: f"{r['shadow_rays'] / max(r['rays_recorded'], 1):.1%}"),
        (f"**Engine rays/s**, {n_t} threads (rays / render wall)", lambda r: f"{eng(r):,.0f}"),
        (f"**Raw embreex rays/s**, {n_t} threads, same rays", lambda r: f"{raw(r):,.0f}"),
        ("**Engine / raw throughput** (target ≥ 50 %)", lambda r: f"**{eng(r) / raw(r):.1%}**"),
        ("Raw replay agrees with the engine's answers (finite rays)", lambda r: f"{r['raw'][n_t][2]:.4%}"),
        ("Engine thread-seconds inside Embree run() / raw replay thread-seconds",
         lambda r: (f"{r['best'][n_t][0].embree_seconds:.3f} / {r['raw'][n_t][1]:.3f} = "
                    f"{r['best'][n_t][0].embree_seconds / max(r['raw'][n_t][1], 1e-9):.2f}")
         if r['best'][n_t][0].embree_seconds > 0 else "— (rays traced inside the compiled bounce)"),
        (f"Embree share of engine time ({n_t} threads: thread-s / (threads x wall))",
         lambda r: f"{r['best'][n_t][0].embree_seconds / (n_t * r['best'][n_t][0].seconds):.1%}"
         if r['best'][n_t][0].embree_seconds > 0 else "—"),
        ("Engine time outside Embree per ray (wall, ns)",
         lambda r: f"{(r['best'][n_t][0].seconds - r['raw'][n_t][0]) / max(r['rays_recorded'], 1) * 1e9:.0f}"),
        ("Raw embreex rays/s, 1 thread", lambda r: f"{r['rays_recorded'] / r['raw'][1][0]:,.0f}"),
        (f"Raw embreex thread scaling 1 -> {n_t}", lambda r: f"{r['raw'][1][0] / r['raw'][n_t][0]:.2f}"),
    ])
    scale = _per_backend(results, [
        (f"Engine paths/s, 1 thread / {n_t} workers (default pool)",
         lambda r: f"{pps(r['best'][1][0]):,.0f} / {pps(r['best'][n_t][0]):,.0f}"),
        (f"Default pool for {n_t} workers (RenderSettings.workers AUTO)", lambda r: r["kind"]),
        (f"**Scaling 1 -> {n_t}**, default pool (paths/s ratio; target ≥ 1.8 compiled)",
         lambda r: f"**{scaling(r):.2f}**"),
        (f"{n_t} forked processes (bench-forced, see below): paths/s; scaling from 1 thread",
         lambda r: f"{pps(r['processes'][0]):,.0f}; {pps(r['processes'][0]) / pps(r['best'][1][0]):.2f}"),
        (f"Forked processes / threads, {n_t} workers (paths/s ratio)",
         lambda r: f"{pps(r['processes'][0]) / pps(r['best'][n_t][0]):.2f}"
                   if r["kind"] == "THREADS" else "(default is processes)"),
        (f"CPU utilisation, {n_t} workers (process CPU s / wall s; forked workers not counted)",
         lambda r: f"{r['best'][n_t][1]:.2f}"),
        ("CPU utilisation, 1 thread", lambda r: f"{r['best'][1][1]:.2f}"),
        (f"**Samples/s** (spp completed per second, {camera_label(next(iter(results.values())))}), {n_t} workers",
         lambda r: f"{r['best'][n_t][0].samples_done / r['best'][n_t][0].seconds:.2f}"),
        (f"**Paths/s**, {n_t} workers", lambda r: f"{pps(r['best'][n_t][0]):,.0f}"),
        ("Rays per path", lambda r: f"{r['best'][n_t][0].rays / r['best'][n_t][0].paths:.2f}"),
        ("Render seconds (best of repeats), 1 / N workers",
         lambda r: f"{r['best'][1][0].seconds:.2f} / {r['best'][n_t][0].seconds:.2f}"),
    ])
    first = next(iter(results.values()))
    heads = ("measure", *results)
    text = ("## 1. Engine ray throughput against raw embreex, same rays\n\n"
            f"Per backend (a column each): a {args.samples}-spp render at {camera_label(first)} "
            f"({first['triangles']} triangles) is rendered with every "
            "Embree batch recorded (`Accel.intersect` / `Accel.occluded` wrapped by the benchmark: rays, extents "
            "and the engine's answers); the batches are then replayed through a bare `embreex` scene built from "
            "the same float32 vertices (robust flag as the engine's), `run(o, d, dists=..., output=1)` and "
            "`query='OCCLUDED'`, spread over the same number of threads. Engine rays/s is the engine's ray count "
            "over the wall time of an *unrecorded* render of the same rays (same seed: the same rays bit for "
            f"bit); best of {args.repeats}. Each backend's rays are recorded and replayed on their own (same sampler, "
            "so the same rays where the waves are laid out alike).\n\n"
            + md_table(heads, rows)
            + "\n## 2-3. Thread scaling, samples/s, paths/s\n\n"
            "Default pool: what `render()` uses with `RenderSettings.workers` AUTO: the compiled backend always "
            "runs threads (its kernels release the GIL); the NumPy core forks processes only where "
            "`workers.fork_is_safe()` (Linux, Python < 3.12 or a single-threaded process), so threads here in "
            "bpy on Python 3.12+. The forked-process row is a bench-only measurement: the benchmark swaps the "
            "render module's `workers` for a pool that forks whatever the backend and Python (the risk "
            "`workers.py` describes, a lock copied mid-use, is accepted for a measurement).\n\n"
            + md_table(heads, scale))
    if warm:
        wrows = [(f"fresh process {i + 1}", f"{w['numba_import_s']:.2f}", f"{w['warm_s']:.2f}",
                  f"**{w['total_s']:.2f}**", w["reason"] or "") for i, w in enumerate(warm)]
        text += ("\n## 1b. Compiled kernels: warm-cache load time\n\n"
                 "`engine_core.kernels.warm()` (loads every kernel from numba's cache and renders a tiny scene) "
                 "in a fresh process of this Python after the add-on is registered, with the cache warm (this "
                 "benchmark has just rendered with the kernels): what a Blender session pays before its first "
                 "compiled render (target ≤ 1.5 s).\n\n"
                 + md_table(("run", "import numba s", "warm() after it s", "total s", "unavailable because"),
                            wrows))
    return text


def camera_label(r):
    side = int(round(np.sqrt(r["pixels"])))
    return f"{side}x{side}" if side * side == r["pixels"] else f"{r['pixels']} px"

# ------------------------------------------------------------------------------------------------- main
PARTS = ("throughput", "memory", "first_pixel", "mesh", "profile")


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="bench engine", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a fast smoke run (small sizes), written to out/bench_quick/")
    ap.add_argument("--size", type=int, default=256, help="Cornell box resolution for parts 1-3, 5, 7")
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=2, help="timed repeats (best kept) in part 1-2")
    ap.add_argument("--max-bounces", type=int, default=None, help="default: the .blend's (Cycles') max bounces")
    ap.add_argument("--memory-sizes", default="64,512,1024,4k")
    ap.add_argument("--memory-spp", type=int, default=0, help="0: enough for 2 x threads waves")
    ap.add_argument("--grid-side", type=int, default=709, help="vertices per side: 2 (side-1)^2 triangles")
    ap.add_argument("--parts", default=",".join(PARTS), help="comma-separated subset of " + ",".join(PARTS))
    ap.add_argument("--no-addon", action="store_true", help="skip the add-on time to first pixel")
    ap.add_argument("--out", default=None)
    add_backend_arg(ap)
    args = ap.parse_args(argv)
    args.backends = parse_backends(args.backend)
    if args.quick:
        args.size, args.samples, args.repeats = 64, 4, 1
        args.memory_sizes, args.grid_side = "64,256", 355
    args.out = pathlib.Path(args.out or (REPO / ("out/bench_quick" if args.quick else "docs/benchmarks") / "engine.md"))
    args.parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    return args


def main(argv=None):
    from .engine_memory import bench_memory, memory_section
    from .engine_timings import (big_mesh_section, bench_big_mesh, first_pixel_addon, first_pixel_core,
                                 first_pixel_section, profile_section, profile_wave)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    load_ = os.getloadavg()
    started = time.perf_counter()
    scene, camera, export_s, file_bounces = export_cornell(args.size, args.size)
    if args.max_bounces is None:
        args.max_bounces = file_bounces
    sections, results = [], {}
    if "throughput" in args.parts:
        print("1-3: throughput, threads, rays", flush=True)
        results["throughput"] = bench_throughput(scene, camera, args)
        results["warm"] = bench_warm() if "COMPILED" in args.backends else None
        sections.append(throughput_section(results["throughput"], args, results["warm"]))
    if "memory" in args.parts:
        print("4: memory", flush=True)
        results["memory"] = bench_memory(args)
        sections.append(memory_section(results["memory"], args))
    if "first_pixel" in args.parts:
        print("5: time to first pixel", flush=True)
        scene, camera, _, _ = export_cornell(args.size, args.size)
        results["first_pixel"] = first_pixel_core(scene, camera, args)
        results["first_pixel_addon"] = None if args.no_addon else first_pixel_addon(args)
        sections.append(first_pixel_section(results["first_pixel"], results["first_pixel_addon"], args))
    if "mesh" in args.parts:
        print("6: 1M-triangle export", flush=True)
        results["mesh"] = bench_big_mesh(args)
        sections.append(big_mesh_section(results["mesh"], args))
    if "profile" in args.parts:
        print("7: profile of one wave", flush=True)
        scene, camera, _, _ = export_cornell(args.size, args.size)
        results["profile"] = {b: profile_wave(scene, camera, args, b) for b in args.backends}
        sections += [profile_section(r, b) for b, r in results["profile"].items()]
    command = "./kajiya bench engine " + " ".join(argv)
    quick = "**Quick smoke run** (small sizes; not for quoting). " if args.quick else ""
    head = (f"# Engine benchmark: Cornell box\n\n{quick}"
            f"Command: `{command.strip()}`. Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python "
            f"{platform.python_version()}; load average at the start {load_[0]:.2f}, at the end "
            f"{os.getloadavg()[0]:.2f} (other work on the machine makes absolute seconds noisy: quote the ratios, "
            f"which come from one run). Cornell box export at {args.size}x{args.size}: {export_s * 1e3:.1f} ms; "
            f"max bounces {args.max_bounces}; backends {', '.join(args.backends)} (parts 1-3, 7; parts 4-6 on the default, AUTO); total benchmark time {time.perf_counter() - started:.0f} s.\n\n")
    text = head + "\n".join(sections)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    print(f"wrote {args.out}")
    return results
