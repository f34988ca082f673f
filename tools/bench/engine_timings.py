"""Engine benchmark, parts 5-7: time to first pixel (core and add-on), export and BVH build of a 1M-triangle mesh
with a profile of the export, and a cProfile of one wave (self time by function and by module)."""
import contextlib
import cProfile
import pstats
import time

import numpy as np

from .common import md_table, open_scene
from .engine import PKG, core, group_self_time, load_kajiya, raw_scene, top_functions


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
    open_scene("cornell_box")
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
    open_scene("cornell_box")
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
def profile_wave(scene, camera, args, backend="NUMPY"):
    """cProfile of one full wave traced on this thread (render_mod.trace_wave) on ``backend`` (COMPILED: the
    kernels packed into the prepared scene as render() does, the wave as large as render() makes it), and its
    unprofiled wall time."""
    ec, render_mod, _ = core()
    settings = ec.RenderSettings(samples=args.samples, threads=1, max_bounces=args.max_bounces, backend=backend)
    data = render_mod.prepare(scene, camera)
    chosen, note = render_mod._backend(data, settings)
    if chosen != backend:
        raise RuntimeError(f"profile: asked for {backend}, got {chosen} ({note})")
    size = render_mod._wave_paths(settings, camera, backend)
    w = next(render_mod.waves(camera.width * camera.height, args.samples, size))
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
    embree = sum(tt for (f, _, fn), (_, _, tt, _, _) in stats.items() if f.endswith("accel.py")
                 and fn in ("intersect", "occluded"))
    return {"paths": paths, "plain_s": plain_s[-1], "modules": group_self_time(stats), "embree_self_s": embree,
            "self": top_functions(stats, n=20), "cumulative": top_functions(stats, n=15, key=3)}


def profile_section(r, backend="NUMPY"):
    total = sum(s for _, s, _ in r["modules"])
    mods = [(f"`{m}`", f"{s:.3f}", f"{s / total:.1%}", c) for m, s, c in r["modules"][:15]]
    top = [(f"`{label}`", f"{tt:.3f}", f"{tt / total:.1%}", f"{ct:.3f}", n) for label, tt, ct, n in r["self"]]
    cum = [(f"`{label}`", f"{ct:.3f}", f"{ct / total:.1%}", n) for label, _, ct, n in r["cumulative"]]
    compiled = ("The compiled backend's kernels are numba dispatchers, which cProfile does not see as calls: "
                "their machine code's time is the self time of the Python function that calls them (`kernels/"
                "path.py` `trace`, the wave loop); the other Python rows are the glue around them. "
                if backend == "COMPILED" else "")
    return (f"## 7. Profile of one wave: {backend} backend\n\n"
            f"One wave of {r['paths']:,} paths traced on one thread under cProfile ({total:.2f} s of profiled "
            f"self time; {r['plain_s']:.2f} s without the profiler; `accel.py` intersect/occluded self time, "
            f"which holds Embree's run(), {r['embree_self_s']:.3f} s = {r['embree_self_s'] / max(total, 1e-9):.1%})."
            f" {compiled}NumPy's operators (`a * b`, indexing) are "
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
