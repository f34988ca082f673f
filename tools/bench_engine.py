"""Engine benchmark: where Kajiya's time and memory go, on the Cornell box of blend_scenes/.

    ./kajiya bench engine [--quick] [--size 256] [--samples 8] [--threads 2] [--parts ...]
    (= ./kajiya python tools/bench_engine.py ...)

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
Figures are ratios from one run on one machine; absolute seconds depend on its load.
"""
import argparse
import contextlib
import cProfile
import json
import os
import pathlib
import pickle
import platform
import pstats
import re
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from concurrent.futures import ThreadPoolExecutor

import numpy as np

TOOLS = pathlib.Path(__file__).resolve().parent
REPO = TOOLS.parent
if str(TOOLS) not in sys.path:
    sys.path.insert(0, str(TOOLS))
from bench_common import md_table  # noqa: E402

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


def memory_per_path(peak_bytes, film_bytes, scene_bytes, paths_total, threads, wave_size):
    """Bytes beyond the film and the scene data, and that per path in flight (at most 2 x threads waves of
    wave_size paths, fewer when the whole render is smaller) and per path executing (threads waves)."""
    beyond = peak_bytes - film_bytes - scene_bytes
    in_flight = max(1, min(paths_total, 2 * threads * wave_size))
    executing = max(1, min(paths_total, threads * wave_size))
    return beyond, beyond / in_flight, beyond / executing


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
    import bpy
    load_kajiya()
    from kajiya.addon.export import export_scene
    bpy.ops.wm.open_mainfile(filepath=str(REPO / "blend_scenes" / "cornell_box.blend"))
    b_scene = bpy.context.scene
    w = width or b_scene.render.resolution_x
    h = height or b_scene.render.resolution_y
    t0 = time.perf_counter()
    scene, camera, _ = export_scene(bpy.context.evaluated_depsgraph_get(), w, h)
    return scene, camera, time.perf_counter() - t0, int(b_scene.cycles.max_bounces)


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
def bench_throughput(scene, camera, args):
    """Engine renders on 1 and N threads (best of ``repeats``), one recorded render, and the replay of its rays."""
    ec, _, accel_mod = core()
    base = dict(samples=args.samples, max_bounces=args.max_bounces, seed=0)
    thread_counts = sorted({1, args.threads})
    runs = {t: [] for t in thread_counts}
    ec.render(scene, camera, ec.RenderSettings(threads=args.threads, **dict(base, samples=1)))   # warm-up
    for _ in range(args.repeats):
        for t in reversed(thread_counts):
            _, stats, util = timed_render(scene, camera, ec.RenderSettings(threads=t, **base))
            runs[t].append((stats, util))
    best = {t: min(v, key=lambda r: r[0].seconds) for t, v in runs.items()}
    as_threads = min((timed_render(scene, camera, ec.RenderSettings(threads=args.threads, workers="THREADS",
                                                                     **base))[1:] for _ in range(args.repeats)),
                     key=lambda r: r[0].seconds)                       # (stats, utilisation)
    with RayRecorder(accel_mod.Accel) as rec:          # threads: the recorder sees every query in this process
        ec.render(scene, camera, ec.RenderSettings(threads=args.threads, workers="THREADS", **base))
    scene_raw = raw_scene(rec.accels[0].vertices)
    replay(scene_raw, rec.batches[:4], 1)                               # warm-up
    raw = {t: min((replay(scene_raw, rec.batches, t) for _ in range(args.repeats)), key=lambda r: r[0])
           for t in reversed(thread_counts)}
    kinds = [b[0] for b in rec.batches]
    return {"best": best, "threads": as_threads, "raw": raw, "rays_recorded": rec.rays, "batches": len(rec.batches),
            "shadow_batches": kinds.count("OCCLUDED"),
            "shadow_rays": sum(len(b[1]) for b in rec.batches if b[0] == "OCCLUDED"),
            "pixels": camera.width * camera.height, "triangles": len(rec.accels[0].vertices)}


def throughput_section(r, args):
    n, one = r["best"][args.threads], r["best"][1]
    s_n, s_1 = n[0], one[0]
    raw_n, raw_1 = r["raw"][args.threads], r["raw"][1]
    rays = r["rays_recorded"]
    eng = s_n.rays / s_n.seconds
    raw = rays / raw_n[0]
    rows = [
        ("Rays per render (closest hit + shadow), engine count / recorded", f"{s_n.rays} / {rays}"),
        ("Batches (shadow batches); mean rays per batch",
         f"{r['batches']} ({r['shadow_batches']}); {rays / max(r['batches'], 1):.0f}"),
        ("Shadow-ray share of rays", f"{r['shadow_rays'] / max(rays, 1):.1%}"),
        (f"**Engine rays/s**, {args.threads} threads (rays / render wall)", f"{eng:,.0f}"),
        (f"**Raw embreex rays/s**, {args.threads} threads, same rays", f"{raw:,.0f}"),
        ("**Engine / raw throughput**", f"**{eng / raw:.1%}**"),
        ("Raw replay agrees with the engine's answers (finite rays)", f"{raw_n[2]:.4%}"),
        ("Engine thread-seconds inside Embree run() / raw replay thread-seconds",
         f"{s_n.embree_seconds:.3f} / {raw_n[1]:.3f} = {s_n.embree_seconds / max(raw_n[1], 1e-9):.2f}"),
        (f"Embree share of engine time ({args.threads} threads: thread-s / (threads x wall))",
         f"{s_n.embree_seconds / (args.threads * s_n.seconds):.1%}"),
        ("Engine time outside Embree per ray (wall, ns)", f"{(s_n.seconds - raw_n[0]) / max(rays, 1) * 1e9:.0f}"),
        ("Raw embreex rays/s, 1 thread", f"{rays / raw_1[0]:,.0f}"),
        (f"Raw embreex thread scaling 1 -> {args.threads}", f"{raw_1[0] / raw_n[0]:.2f}"),
    ]
    scale = [
        (f"Engine paths/s, 1 thread / {args.threads} threads",
         f"{s_1.paths / s_1.seconds:,.0f} / {s_n.paths / s_n.seconds:,.0f}"),
        (f"**Thread scaling 1 -> {args.threads}** (paths/s ratio)",
         f"**{(s_n.paths / s_n.seconds) / (s_1.paths / s_1.seconds):.2f}**"),
        (f"Workers for {args.threads}: forked processes on Linux (RenderSettings.workers AUTO); as threads instead, "
         "paths/s and scaling", f"{r['threads'][0].paths / r['threads'][0].seconds:,.0f}; "
         f"{(r['threads'][0].paths / r['threads'][0].seconds) / (s_1.paths / s_1.seconds):.2f}"),
        (f"CPU utilisation, {args.threads} workers (parent process CPU s / wall s; forked workers not counted)",
         f"{n[1]:.2f}"),
        ("CPU utilisation, 1 thread", f"{one[1]:.2f}"),
        (f"**Samples/s** (samples per pixel completed per second, {camera_label(r)}), {args.threads} threads",
         f"{s_n.samples_done / s_n.seconds:.2f}"),
        (f"**Paths/s**, {args.threads} threads", f"{s_n.paths / s_n.seconds:,.0f}"),
        ("Rays per path", f"{s_n.rays / s_n.paths:.2f}"),
        ("Render seconds (best of repeats), 1 / N threads", f"{s_1.seconds:.2f} / {s_n.seconds:.2f}"),
    ]
    text = ("## 1. Engine ray throughput against raw embreex, same rays\n\n"
            f"A {args.samples}-spp render at {camera_label(r)} ({r['triangles']} triangles) is rendered with every "
            "Embree batch recorded (`Accel.intersect` / `Accel.occluded` wrapped by the benchmark: rays, extents "
            "and the engine's answers); the batches are then replayed through a bare `embreex` scene built from "
            "the same float32 vertices (robust flag as the engine's), `run(o, d, dists=..., output=1)` and "
            "`query='OCCLUDED'`, spread over the same number of threads. Engine rays/s is the engine's ray count "
            "over the wall time of an *unrecorded* render of the same rays (same seed: the same rays bit for "
            f"bit); best of {args.repeats}.\n\n"
            + md_table(("measure", "value"), rows)
            + "\n## 2-3. Thread scaling, samples/s, paths/s\n\n" + md_table(("measure", "value"), scale))
    return text


def camera_label(r):
    side = int(round(np.sqrt(r["pixels"])))
    return f"{side}x{side}" if side * side == r["pixels"] else f"{r['pixels']} px"


# ------------------------------------------------------------------------------------------- 4: memory
class _CoreUnpickler(pickle.Unpickler):
    """Loads objects pickled from ``kajiya.engine_core.*`` as the plain ``engine_core.*`` (no bpy needed)."""

    def find_class(self, module, name):
        if module.startswith(PKG + "."):
            module = module[len(PKG) + 1:]
        return super().find_class(module, name)


def _film_bytes(film):
    arrays = [v for v in vars(film).values() if isinstance(v, np.ndarray)]
    return sum(a.nbytes for a in arrays) + sum(v.nbytes for v in getattr(film, "passes", {}).values())


def _peak_rss_bytes():
    """This process's peak resident set: /proc VmHWM (per address space, so a forked-and-exec'd worker does not
    inherit its parent's), else ru_maxrss (which on Linux survives exec: the bpy parent's peak)."""
    try:
        with open("/proc/self/status") as fh:
            return next(int(ln.split()[1]) for ln in fh if ln.startswith("VmHWM")) * 1024
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024      # KiB on Linux


def _reset_peak_rss():
    """Start a new peak-RSS window (Linux >= 4.0: writing 5 to clear_refs resets VmHWM); False if impossible."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def memory_worker(argv):
    """In a fresh process: render job ``index`` of the pickle; print its memory figures as JSON.
    mode 'trace': tracemalloc peak (numpy reports its buffers to it); mode 'rss': peak resident set (VmHWM), no
    tracing."""
    path, index, mode = argv[0], int(argv[1]), argv[2]
    sys.path.insert(0, str(REPO))
    import engine_core
    from engine_core.render import prepare
    with open(path, "rb") as fh:
        job = _CoreUnpickler(fh).load()[index]
    scene, camera, settings = job["scene"], job["camera"], engine_core.RenderSettings(**job["settings"])
    _reset_peak_rss()
    out = {"rss_before": _peak_rss_bytes()}
    if mode == "trace":
        tracemalloc.start()
        data = prepare(scene, camera)
        out["scene_bytes"] = tracemalloc.get_traced_memory()[0]
        del data
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
    t0 = time.perf_counter()
    film, stats = engine_core.render(scene, camera, settings)
    out["seconds"] = time.perf_counter() - t0
    if mode == "trace":
        out["peak"] = tracemalloc.get_traced_memory()[1] - base
        tracemalloc.stop()
    out.update(rss_after=_peak_rss_bytes(), film_bytes=_film_bytes(film), paths=stats.paths)
    print("MEMORY " + json.dumps(out))


def parse_size(text):
    """'512' -> (512, 512); '4k' -> (3840, 2160); '320x240' -> (320, 240)."""
    text = text.strip().lower()
    if text == "4k":
        return 3840, 2160
    if "x" in text:
        w, h = text.split("x")
        return int(w), int(h)
    return int(text), int(text)


def bench_memory(args):
    """One fresh process per (resolution, mode); the scenes are exported here and pickled for them."""
    ec, _, _ = core()
    wave = ec.RenderSettings().wave_size
    jobs = []
    for size in args.memory_sizes.split(","):
        w, h = parse_size(size)
        scene, camera, _, _ = export_cornell(w, h)
        spp = args.memory_spp or max(1, -(-2 * args.threads * wave // (w * h)))
        jobs.append({"label": size, "w": w, "h": h, "scene": scene, "camera": camera, "settings": dict(
            samples=spp, threads=args.threads, max_bounces=args.max_bounces, wave_size=wave,
            workers="THREADS")})           # one address space: every wave's arrays are seen by the measurement
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "jobs.pickle"
        with open(path, "wb") as fh:
            pickle.dump(jobs, fh)
        for i, job in enumerate(jobs):
            row = {"label": job["label"], "w": job["w"], "h": job["h"], **job["settings"]}
            for mode in ("trace", "rss"):
                proc = subprocess.run([sys.executable, __file__, "_memory_worker", str(path), str(i), mode],
                                      capture_output=True, text=True)
                if proc.returncode != 0:
                    raise RuntimeError(f"memory worker {job['label']} {mode} failed:\n{proc.stderr}")
                line = [ln for ln in proc.stdout.splitlines() if ln.startswith("MEMORY ")][-1]
                row[mode] = json.loads(line[7:])
            print(f"  memory {job['label']}: {row['trace']['peak'] / 2**20:.1f} MiB traced peak", flush=True)
            results.append(row)
    return results


def memory_section(rows, args):
    mib = 2.0 ** 20
    table = []
    for r in rows:
        tr, rss = r["trace"], r["rss"]
        beyond, per_flight, per_exec = memory_per_path(tr["peak"], tr["film_bytes"], tr["scene_bytes"],
                                                       tr["paths"], r["threads"], r["wave_size"])
        table.append((f"{r['w']}x{r['h']}", r["samples"], f"{tr['paths']:,}", f"{tr['film_bytes'] / mib:.1f}",
                      f"{tr['peak'] / mib:.1f}", f"{beyond / mib:.1f}", f"{per_flight:.0f}", f"{per_exec:.0f}",
                      f"{(rss['rss_after'] - rss['rss_before']) / mib:.0f}",
                      f"{(rss['rss_after'] - rss['rss_before'] - tr['film_bytes']) / mib:.0f}",
                      f"{rss['seconds']:.1f}"))
    head = ("resolution", "spp", "paths", "film MiB", "traced peak MiB", "beyond film + scene MiB",
            "B / path in flight", "B / path executing", "peak RSS growth MiB", "peak RSS growth - film MiB",
            "render s (untraced)")
    return ("## 4. Peak memory\n\n"
            f"Each render runs in a fresh process (core only, the exported scene unpickled), {args.threads} threads, "
            f"waves of {rows[0]['wave_size'] if rows else '?'} paths; spp is chosen so that at least "
            "2 x threads waves exist. *Traced peak*: tracemalloc's peak during `render()` (numpy reports its "
            "buffers to it) above what was allocated before; *beyond film + scene* subtracts the film's arrays and "
            "what `prepare()` keeps (BVH arrays, emitters, light table; Embree's own BVH is not traced). "
            "*Per path in flight* divides by min(paths, 2 x threads x wave_size), the most paths the render loop "
            "holds (the issue's target: < 1 KB, flat in resolution); *per path executing* by min(paths, threads "
            "x wave_size), the waves actually being traced at once. *Peak RSS growth*: the peak resident set "
            "during the render minus before it (VmHWM, reset just before the render), in a second, untraced "
            "process; it includes Embree's BVH, the allocator's slack and the worker threads' stacks.\n\n"
            + md_table(head, table))


# ------------------------------------------------------------------------------------ 5: time to first pixel
def first_pixel_core(scene, camera, args):
    """Seconds from render() to the first on_progress with a sample in the film (progress_interval 0), and
    prepare()'s share of it."""
    ec, render_mod, _ = core()
    t0 = time.perf_counter()
    render_mod.prepare(scene, camera)
    prepare_s = time.perf_counter() - t0
    first = []
    settings = ec.RenderSettings(samples=args.samples, threads=args.threads, max_bounces=args.max_bounces)

    def on_progress(film, fraction, stats):
        if not first and film.count.any():
            first.append((time.perf_counter() - t0, fraction))

    t0 = time.perf_counter()
    _, stats = ec.render(scene, camera, settings, on_progress=on_progress, progress_interval=0.0)
    waves = len(list(render_mod.waves(camera.width * camera.height, args.samples, settings.wave_size)))
    return {"first_s": first[0][0], "first_fraction": first[0][1], "prepare_s": prepare_s,
            "render_s": stats.seconds, "waves": waves}


def first_pixel_addon(args):
    """F12 through bpy.ops.render.render(): seconds to the export, through it, and to the first film update the
    add-on writes into the RenderResult (its on_progress calls output.write_combined)."""
    import importlib
    import bpy
    load_kajiya()
    output = importlib.import_module(f"{PKG}.addon.output")
    engine_mod = importlib.import_module(f"{PKG}.addon.engine")
    bpy.ops.wm.open_mainfile(filepath=str(REPO / "blend_scenes" / "cornell_box.blend"))
    b_scene = bpy.context.scene
    b_scene.render.engine = 'KAJIYA'
    b_scene.render.resolution_x = b_scene.render.resolution_y = args.size
    b_scene.render.resolution_percentage = 100
    b_scene.render.threads_mode, b_scene.render.threads = 'FIXED', args.threads
    b_scene.kajiya.samples, b_scene.kajiya.max_bounces = args.samples, args.max_bounces
    marks = {}
    orig_write, orig_export = output.write_combined, engine_mod.export_scene

    def write_combined(result, film, *a, **kw):
        if "first" not in marks and film.count.any():
            marks["first"] = time.perf_counter()
        return orig_write(result, film, *a, **kw)

    def export_scene(*a, **kw):
        marks["export0"] = time.perf_counter()
        try:
            return orig_export(*a, **kw)
        finally:
            marks["export1"] = time.perf_counter()

    output.write_combined, engine_mod.export_scene = write_combined, export_scene
    try:
        t0 = time.perf_counter()
        bpy.ops.render.render()
        total = time.perf_counter() - t0
    finally:
        output.write_combined, engine_mod.export_scene = orig_write, orig_export
    return {"to_export_s": marks["export0"] - t0, "export_s": marks["export1"] - marks["export0"],
            "first_s": marks.get("first", float("nan")) - t0, "total_s": total}


def first_pixel_section(c, a, args):
    rows = [("Core: render() -> first on_progress with samples in the film", f"{c['first_s']:.3f} s"),
            ("  of which prepare() (BVH build, emitters, light table)", f"{c['prepare_s']:.3f} s"),
            ("  fraction of the render done at that moment", f"{c['first_fraction']:.1%}"),
            ("  whole render, waves", f"{c['render_s']:.2f} s, {c['waves']} waves")]
    if a is not None:
        rows += [("Add-on (bpy.ops.render.render): call -> export starts", f"{a['to_export_s']:.3f} s"),
                 ("  export_scene()", f"{a['export_s']:.3f} s"),
                 ("  call -> first film written to the RenderResult", f"{a['first_s']:.3f} s"),
                 ("  whole F12", f"{a['total_s']:.2f} s")]
    return ("## 5. Time to first pixel\n\n"
            f"Cornell box {args.size}x{args.size}, {args.samples} spp, {args.threads} threads. The core figure "
            "uses `progress_interval=0`; the add-on calls `render()` with the default `progress_interval` "
            "(1 s): its first update cannot come before 1 s of rendering unless the render ends sooner, and when no "
            "wave has landed by then it waits for the next interval.\n\n"
            + md_table(("measure", "value"), rows))


# --------------------------------------------------------------------------------- 6: 1M-triangle export
def grid_object(side, name="bench_grid"):
    """A side x side vertex grid of quads (2 (side - 1)^2 triangles) on the Cornell box floor, built with
    foreach_set (no Python loop per vertex); returns the linked bpy object."""
    import bpy
    x = np.linspace(-0.9, 0.9, side)
    gx, gy = np.meshgrid(x, x, indexing="ij")
    gz = 0.02 + 0.01 * np.sin(9.0 * gx) * np.cos(7.0 * gy)
    co = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1).astype(np.float32)
    i, j = np.meshgrid(np.arange(side - 1), np.arange(side - 1), indexing="ij")
    v0 = (i * side + j).ravel()
    quads = np.stack([v0, v0 + side, v0 + side + 1, v0 + 1], axis=1).astype(np.int32)
    b_mesh = bpy.data.meshes.new(name)
    b_mesh.vertices.add(len(co))
    b_mesh.vertices.foreach_set("co", co.ravel())
    b_mesh.loops.add(quads.size)
    b_mesh.loops.foreach_set("vertex_index", quads.ravel())
    b_mesh.polygons.add(len(quads))
    b_mesh.polygons.foreach_set("loop_start", np.arange(0, quads.size, 4, dtype=np.int32))
    b_mesh.update(calc_edges=True)
    b_obj = bpy.data.objects.new(name, b_mesh)
    bpy.context.scene.collection.objects.link(b_obj)
    return b_obj


def bench_big_mesh(args):
    import bpy
    load_kajiya()
    from kajiya.addon.export import export_scene
    _, render_mod, accel_mod = core()
    bpy.ops.wm.open_mainfile(filepath=str(REPO / "blend_scenes" / "cornell_box.blend"))
    t0 = time.perf_counter()
    b_obj = grid_object(args.grid_side)
    make_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    b_depsgraph = bpy.context.evaluated_depsgraph_get()
    depsgraph_s = time.perf_counter() - t0
    w = h = args.size
    t0 = time.perf_counter()
    scene, camera, report = export_scene(b_depsgraph, w, h)
    export_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    export_scene(b_depsgraph, w, h)
    export_warm_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    accel = accel_mod.Accel(scene.positions, scene.triangles, origin=camera.position)
    accel_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    raw_scene(accel.vertices)
    embree_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    render_mod.prepare(scene, camera)
    prepare_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    raw_scene(accel.vertices, robust=False)
    embree_fast_s = time.perf_counter() - t0
    # profile a cold export (a fresh mesh: Blender computes its caches on the first read), as the first one above
    mesh_data = b_obj.data
    bpy.data.objects.remove(b_obj)
    bpy.data.meshes.remove(mesh_data)
    grid_object(args.grid_side)
    b_depsgraph = bpy.context.evaluated_depsgraph_get()
    export_prof, accel_prof = cProfile.Profile(), cProfile.Profile()
    with _profiling(export_prof):
        export_scene(b_depsgraph, w, h)
    with _profiling(accel_prof):
        accel_mod.Accel(scene.positions, scene.triangles, origin=camera.position)
    e_stats, a_stats = pstats.Stats(export_prof).stats, pstats.Stats(accel_prof).stats
    return {"triangles": report.n_triangles, "make_s": make_s, "depsgraph_s": depsgraph_s, "export_s": export_s,
            "export_warm_s": export_warm_s, "accel_s": accel_s, "embree_s": embree_s, "prepare_s": prepare_s,
            "embree_fast_s": embree_fast_s,
            "profile": top_functions(e_stats, n=12), "profile_total": sum(v[2] for v in e_stats.values()),
            "accel_profile": top_functions(a_stats, n=8), "accel_total": sum(v[2] for v in a_stats.values())}


@contextlib.contextmanager
def _profiling(prof):
    prof.enable()
    try:
        yield prof
    finally:
        prof.disable()


def big_mesh_section(r, args):
    total = r["export_s"] + r["accel_s"]
    rows = [("Triangles (scene total)", f"{r['triangles']:,}"),
            ("Building the mesh in bpy (foreach_set; setup, not timed against the target)", f"{r['make_s']:.2f} s"),
            ("Depsgraph evaluation (evaluated_depsgraph_get)", f"{r['depsgraph_s']:.2f} s"),
            ("**export_scene()**, first after the mesh changed", f"**{r['export_s']:.2f} s**"),
            ("export_scene() again (Blender's mesh caches warm)", f"{r['export_warm_s']:.2f} s"),
            ("**Accel() (Embree BVH, validity filter, normals)**", f"**{r['accel_s']:.2f} s**"),
            ("  of which a bare embreex build + commit of the same vertices", f"{r['embree_s']:.2f} s"),
            ("  (the same bare build without the robust flag)", f"{r['embree_fast_s']:.2f} s"),
            ("**Export + BVH build** (target < 2 s)", f"**{total:.2f} s** ({'meets' if total < 2 else 'misses'})"),
            ("prepare() (Accel + emitters + light table: what render() pays)", f"{r['prepare_s']:.2f} s")]
    prof = [(f"`{label}`", f"{tt:.3f}", f"{ct:.3f}", n) for label, tt, ct, n in r["profile"]]
    aprof = [(f"`{label}`", f"{tt:.3f}", f"{ct:.3f}", n) for label, tt, ct, n in r["accel_profile"]]
    return (f"## 6. A {r['triangles'] / 1e6:.2g}M-triangle scene: export and BVH build\n\n"
            f"A {args.grid_side}x{args.grid_side}-vertex grid of quads added to the Cornell box in bpy, exported "
            "by `kajiya.addon.export.export_scene` from the evaluated depsgraph, then `engine_core.accel.Accel` "
            "built from the exported arrays.\n\n" + md_table(("measure", "value"), rows)
            + f"\nWhere export time goes (cProfile of a cold export of a fresh copy of the grid, "
            f"{r['profile_total']:.2f} s of self time in total; bpy calls such as `foreach_get` and `to_mesh` "
            "appear as C methods):\n\n"
            + md_table(("function", "self s", "cumulative s", "calls"), prof)
            + f"\nWhere Accel() time goes (cProfile, {r['accel_total']:.2f} s; the Embree build is inside the "
            "`TriangleMesh` constructor and the first `run()`, Cython calls cProfile does not see, so they count "
            "as `Accel.__init__`'s self time with its NumPy arithmetic):\n\n"
            + md_table(("function", "self s", "cumulative s", "calls"), aprof))


# ----------------------------------------------------------------------------------- 7: profile of a wave
def profile_wave(scene, camera, args):
    """cProfile of one full wave traced on this thread (render_mod.trace_wave), and its unprofiled wall time."""
    ec, render_mod, _ = core()
    settings = ec.RenderSettings(samples=args.samples, threads=1, max_bounces=args.max_bounces)
    data = render_mod.prepare(scene, camera)
    w = next(render_mod.waves(camera.width * camera.height, args.samples, settings.wave_size))
    wave_args = tuple(w) if isinstance(w, tuple) else (w,)     # (p0, p1, s0, s1), or a Wave record
    paths = (w[1] - w[0]) * (w[3] - w[2]) if isinstance(w, tuple) else int(w.paths)
    plain_s = []
    for _ in range(2):                                             # the first is a warm-up
        t0 = time.perf_counter()
        render_mod.trace_wave(data, camera, settings, *wave_args)
        plain_s.append(time.perf_counter() - t0)
    prof = cProfile.Profile()
    prof.enable()
    render_mod.trace_wave(data, camera, settings, *wave_args)
    prof.disable()
    stats = pstats.Stats(prof).stats
    return {"paths": paths, "plain_s": plain_s[-1], "modules": group_self_time(stats),
            "self": top_functions(stats, n=20), "cumulative": top_functions(stats, n=15, key=3)}


def profile_section(r):
    total = sum(s for _, s, _ in r["modules"])
    mods = [(f"`{m}`", f"{s:.3f}", f"{s / total:.1%}", c) for m, s, c in r["modules"][:15]]
    top = [(f"`{label}`", f"{tt:.3f}", f"{tt / total:.1%}", f"{ct:.3f}", n) for label, tt, ct, n in r["self"]]
    cum = [(f"`{label}`", f"{ct:.3f}", f"{ct / total:.1%}", n) for label, _, ct, n in r["cumulative"]]
    return ("## 7. Profile of one wave\n\n"
            f"One wave of {r['paths']:,} paths traced on one thread under cProfile ({total:.2f} s of profiled "
            f"self time; {r['plain_s']:.2f} s without the profiler). NumPy's operators (`a * b`, indexing) are "
            "not function calls: their time is the *self time of the Python function that uses them*, so a "
            "core module's self time is mostly its array arithmetic; `numpy (C)` rows are NumPy functions and "
            "methods (reductions, `where`, `einsum`...). Embree's `run()` is a Cython method that cProfile does not "
            "see: its time is the self time of `engine_core/accel.py` (`intersect`, `occluded`), with the "
            "float32 copies made there.\n\n"
            "By module (self time):\n\n" + md_table(("module", "self s", "share", "calls"), mods)
            + "\nTop functions by self time:\n\n"
            + md_table(("function", "self s", "share", "cumulative s", "calls"), top)
            + "\nTop functions by cumulative time:\n\n" + md_table(("function", "cumulative s", "share", "calls"),
                                                                   cum))


# ------------------------------------------------------------------------------------------------- main
PARTS = ("throughput", "memory", "first_pixel", "mesh", "profile")


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="bench_engine", description=__doc__,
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
    args = ap.parse_args(argv)
    if args.quick:
        args.size, args.samples, args.repeats = 64, 4, 1
        args.memory_sizes, args.grid_side = "64,256", 355
    args.out = pathlib.Path(args.out or (REPO / ("out/bench_quick" if args.quick else "docs/benchmarks") / "engine.md"))
    args.parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    return args


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["_memory_worker"]:
        return memory_worker(argv[1:])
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
        sections.append(throughput_section(results["throughput"], args))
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
        results["profile"] = profile_wave(scene, camera, args)
        sections.append(profile_section(results["profile"]))
    command = "./kajiya bench engine " + " ".join(argv)     # = ./kajiya python tools/bench_engine.py ...
    quick = "**Quick smoke run** (small sizes; not for quoting). " if args.quick else ""
    head = (f"# Engine benchmark: Cornell box\n\n{quick}"
            f"Command: `{command.strip()}`. Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python "
            f"{platform.python_version()}; load average at the start {load_[0]:.2f}, at the end "
            f"{os.getloadavg()[0]:.2f} (other work on the machine makes absolute seconds noisy: quote the ratios, "
            f"which come from one run). Cornell box export at {args.size}x{args.size}: {export_s * 1e3:.1f} ms; "
            f"max bounces {args.max_bounces}; total benchmark time {time.perf_counter() - started:.0f} s.\n\n")
    text = head + "\n".join(sections)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    print(f"wrote {args.out}")
    return results


if __name__ == "__main__":
    main()
