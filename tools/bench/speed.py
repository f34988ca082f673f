"""The speed part: Kajiya's paths/s on 1 and N threads (engine.measure_threads, the engine part's own measurement)
against Cycles at matched settings (common.render_cycles) on one scene -> speed.md.

    ./kajiya bench speed [--scene cornell_box] [--samples 64] [--threads 2] [--quick]
"""
import argparse
import pathlib
import platform

from . import common as bc
from .engine import measure_threads


def main(argv=None):
    """The speed part: paths/s, Kajiya/Cycles ratio, thread scaling, Embree share -> speed.md."""
    ap = argparse.ArgumentParser(prog="bench speed", description=main.__doc__)
    ap.add_argument("--scene", default="cornell_box")
    ap.add_argument("--samples", type=int, help="samples per pixel (default 64; 8 with --quick)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="8 spp, written to out/bench_quick/speed.md")
    ap.add_argument("--out", help="default docs/benchmarks/speed.md (out/bench_quick/speed.md with --quick)")
    args = ap.parse_args(argv)
    args.samples = args.samples or (8 if args.quick else 64)
    out = pathlib.Path(args.out) if args.out else bc.out_dir(args.quick) / "speed.md"

    scene, camera, export_s, b_scene = bc.open_and_export(args.scene)
    best = measure_threads(scene, camera, args.threads, 1, samples=args.samples,
                           max_bounces=b_scene.cycles.max_bounces)
    k1, kn = best[1][0], best[args.threads][0]
    cy = bc.render_cycles(args.scene, samples=args.samples, threads=args.threads)
    pixels = camera.width * camera.height
    cy_paths_per_s = pixels * args.samples / cy.wall_s
    kn_paths_per_s, k1_paths_per_s = kn.paths / kn.seconds, k1.paths / k1.seconds
    rows = [
        ("Kajiya paths/s", f"{kn_paths_per_s:.0f}"),
        ("Cycles paths/s (CPU, same settings)", f"{cy_paths_per_s:.0f}"),
        ("Kajiya / Cycles throughput", f"{kn_paths_per_s / cy_paths_per_s:.3f}"),
        ("Kajiya render seconds / Cycles render seconds", f"{kn.seconds / cy.wall_s:.2f}"),
        (f"Thread scaling 1 -> {args.threads} (paths/s ratio)", f"{kn_paths_per_s / k1_paths_per_s:.2f}"),
        ("Embree share of wall time, 1 thread", f"{k1.embree_seconds / k1.seconds:.1%}"),
        (f"Embree thread-seconds / ({args.threads} x wall), {args.threads} threads",
         f"{kn.embree_seconds / (args.threads * kn.seconds):.1%}"),
        ("Rays per path (closest hit + shadow)", f"{kn.rays / kn.paths:.2f}"),
        ("Kajiya rays/s", f"{kn.rays / kn.seconds:.0f}"),
        ("Export seconds (depsgraph -> arrays)", f"{export_s:.3f}"),
    ]
    head = (f"# Speed: {args.scene}, {pixels} pixels, {args.samples} spp\n\n"
            f"Machine: {platform.machine()}, {platform.python_version()}, threads {args.threads}. "
            f"Command: `./kajiya bench speed --scene {args.scene} --samples {args.samples}`"
            f"{' (**quick smoke run**)' if args.quick else ''}\n\n")
    table = head + bc.md_table(("measure", "value"), rows)
    print(table)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(table)
    print(f"wrote {out}")
    return 0
