"""Kajiya's benchmark: speed on the scenes of blend_scenes/, against Cycles in the same process and run.

    ./kajiya bench [--scene cornell_box] [--samples 64] [--threads 2]

Prints and writes docs/benchmarks/speed.md: paths per second for Kajiya and for Cycles (CPU, matched settings from
the scene's sidecar), the ratio, Embree's share of Kajiya's time, and the 1 -> N thread scaling. Figures are ratios
from one run on one machine; absolute seconds depend on the machine and its load.
"""
import argparse
import json
import pathlib
import platform
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import addon_loader  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[1]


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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="cornell_box")
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default=str(REPO / "docs" / "benchmarks" / "speed.md"))
    args = ap.parse_args(argv)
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
            f"Command: `./kajiya bench --scene {args.scene} --samples {args.samples}`\n\n"
            "| measure | value |\n|---|---|\n")
    table = head + "".join(f"| {k} | {v} |\n" for k, v in rows)
    print(table)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(table)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
