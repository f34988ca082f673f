"""Kajiya's benchmark: one command, several parts, Kajiya against Cycles in the same process and run.

    ./kajiya bench [--quick] [--skip PART,...]     every part, in order (about 25 minutes on 2 cores; --quick: a
                                                   smoke run of each, written to out/bench_quick/)
    ./kajiya bench PART [args]                     one part; `./kajiya bench PART --help` lists its options

Parts (each writes its table into docs/benchmarks/, or out/bench_quick/ with --quick):

    speed        paths/s of Kajiya (1 and N threads) and Cycles on one scene, Embree's share   -> speed.md
    convergence  error against time and spp, both engines, equal-time ratios, slopes   -> convergence.md/.png
                 (tools/bench_convergence.py; references from tools/make_bench_refs.py)
    engine       engine rays/s against raw embreex, memory, time to first pixel, profile  (tools/bench_engine.py)
    knobs        bias and variance per setting over K seeds                             (tools/bench_knobs.py)
    presets      measured time and error of the Preview / Production / Reference presets (tools/bench_presets.py)

Figures are from one run on one machine: quote the ratios; absolute seconds depend on the machine and its load.
"""
import argparse
import importlib
import json
import pathlib
import platform
import sys
import tempfile
import time
import traceback

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import addon_loader  # noqa: E402

TOOLS = pathlib.Path(__file__).resolve().parent
REPO = TOOLS.parent
PARTS = {"speed": None, "convergence": "bench_convergence", "engine": "bench_engine", "knobs": "bench_knobs",
         "presets": "bench_presets"}


def kajiya_speed(name, samples, threads):
    import bpy
    from kajiya.addon.export import export_scene
    from kajiya.engine_core import RenderSettings, render

    bpy.ops.wm.open_mainfile(filepath=str(REPO / "blend_scenes" / f"{name}.blend"))
    b_scene = bpy.context.scene
    w, h = b_scene.render.resolution_x, b_scene.render.resolution_y
    t0 = time.perf_counter()
    scene, camera, _ = export_scene(bpy.context.evaluated_depsgraph_get(), w, h)
    export_s = time.perf_counter() - t0
    _, stats = render(scene, camera, RenderSettings(samples=samples, threads=threads,
                                                    max_bounces=b_scene.cycles.max_bounces))
    return {"pixels": w * h, "export_s": export_s, "seconds": stats.seconds, "paths": stats.paths,
            "paths_per_s": stats.paths / stats.seconds, "rays": stats.rays,
            "embree_thread_s": stats.embree_seconds, "rays_per_s": stats.rays / stats.seconds}


def cycles_speed(name, samples, threads):
    import bpy
    bpy.ops.wm.open_mainfile(filepath=str(REPO / "blend_scenes" / f"{name}.blend"))
    scene = bpy.context.scene
    with open(REPO / "blend_scenes" / f"{name}.json") as fh:
        cycles = json.load(fh)["cycles"]
    for key, value in cycles.items():
        if key not in ("seeds",) and hasattr(scene.cycles, key):
            setattr(scene.cycles, key, value)
    scene.render.engine = 'CYCLES'
    scene.cycles.samples = samples
    scene.render.threads_mode = 'FIXED'
    scene.render.threads = threads
    with tempfile.TemporaryDirectory() as tmp:
        scene.render.filepath = str(pathlib.Path(tmp) / "c.exr")
        scene.render.image_settings.file_format = 'OPEN_EXR'
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        seconds = time.perf_counter() - t0
    pixels = scene.render.resolution_x * scene.render.resolution_y
    return {"seconds": seconds, "paths_per_s": pixels * samples / seconds}


def speed_main(argv=None):
    """The speed part: paths/s, Kajiya/Cycles ratio, thread scaling, Embree share -> speed.md."""
    ap = argparse.ArgumentParser(prog="bench speed", description=speed_main.__doc__)
    ap.add_argument("--scene", default="cornell_box")
    ap.add_argument("--samples", type=int, help="samples per pixel (default 64; 8 with --quick)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="8 spp, written to out/bench_quick/speed.md")
    ap.add_argument("--out", help="default docs/benchmarks/speed.md (out/bench_quick/speed.md with --quick)")
    args = ap.parse_args(argv)
    args.samples = args.samples or (8 if args.quick else 64)
    args.out = args.out or str(REPO / ("out/bench_quick" if args.quick else "docs/benchmarks") / "speed.md")
    addon_loader.register()

    k1 = kajiya_speed(args.scene, args.samples, 1)
    kn = kajiya_speed(args.scene, args.samples, args.threads)
    cy = cycles_speed(args.scene, args.samples, args.threads)
    rows = [
        ("Kajiya paths/s", f"{kn['paths_per_s']:.0f}"),
        ("Cycles paths/s (CPU, same settings)", f"{cy['paths_per_s']:.0f}"),
        ("Kajiya / Cycles throughput", f"{kn['paths_per_s'] / cy['paths_per_s']:.3f}"),
        ("Kajiya render seconds / Cycles render seconds", f"{kn['seconds'] / cy['seconds']:.2f}"),
        (f"Thread scaling 1 -> {args.threads} (paths/s ratio)", f"{kn['paths_per_s'] / k1['paths_per_s']:.2f}"),
        ("Embree share of wall time, 1 thread", f"{k1['embree_thread_s'] / k1['seconds']:.1%}"),
        (f"Embree thread-seconds / ({args.threads} x wall), {args.threads} threads",
         f"{kn['embree_thread_s'] / (args.threads * kn['seconds']):.1%}"),
        ("Rays per path (closest hit + shadow)", f"{kn['rays'] / kn['paths']:.2f}"),
        ("Kajiya rays/s", f"{kn['rays_per_s']:.0f}"),
        ("Export seconds (depsgraph -> arrays)", f"{kn['export_s']:.3f}"),
    ]
    head = (f"# Speed: {args.scene}, {kn['pixels']} pixels, {args.samples} spp\n\n"
            f"Machine: {platform.machine()}, {platform.python_version()}, threads {args.threads}. "
            f"Command: `./kajiya bench speed --scene {args.scene} --samples {args.samples}`"
            f"{' (**quick smoke run**)' if args.quick else ''}\n\n"
            "| measure | value |\n|---|---|\n")
    table = head + "".join(f"| {k} | {v} |\n" for k, v in rows)
    print(table)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(table)
    print(f"wrote {out}")
    return 0


def run_part(name, argv):
    """Run one part with ``argv``; returns (status, seconds): 'ok', 'failed' or 'missing' (its module is absent)."""
    t0 = time.perf_counter()
    module = PARTS[name]
    if module is not None and not (TOOLS / f"{module}.py").exists():
        print(f"[bench] {name}: skipped, tools/{module}.py is not there yet", flush=True)
        return "missing", 0.0
    print(f"[bench] {name} {' '.join(argv)}".rstrip(), flush=True)
    try:
        main_fn = speed_main if module is None else importlib.import_module(module).main
        code = main_fn(list(argv))             # an exit code, or the part's results (ok)
        status = "failed" if isinstance(code, int) and not isinstance(code, bool) and code != 0 else "ok"
    except SystemExit as exc:                   # argparse and parts that exit
        status = "ok" if exc.code in (None, 0) else "failed"
    except Exception:                           # one broken part must not cost the others' results
        traceback.print_exc()
        status = "failed"
    seconds = time.perf_counter() - t0
    print(f"[bench] {name}: {status} in {seconds:.0f} s", flush=True)
    return status, seconds


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in PARTS:
        status, _ = run_part(argv[0], argv[1:])
        return 0 if status != "failed" else 1
    ap = argparse.ArgumentParser(prog="bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a fast smoke run of every part, to out/bench_quick/")
    ap.add_argument("--skip", default="", help=f"comma-separated parts to leave out ({', '.join(PARTS)})")
    args = ap.parse_args(argv)
    skip = {p for p in args.skip.split(",") if p}
    unknown = skip - set(PARTS)
    if unknown:
        ap.error(f"unknown parts {sorted(unknown)}")
    start, results = time.perf_counter(), {}
    for name in PARTS:
        if name not in skip:
            results[name] = run_part(name, ["--quick"] if args.quick else [])
    print("[bench] summary: " + ", ".join(f"{n} {s} ({t:.0f} s)" for n, (s, t) in results.items())
          + f"; total {time.perf_counter() - start:.0f} s", flush=True)
    return 1 if any(s == "failed" for s, _ in results.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
