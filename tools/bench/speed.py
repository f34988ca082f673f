"""The speed part: Kajiya's paths/s on 1 and N threads (engine.measure_threads, the engine part's own measurement)
per backend against Cycles at matched settings (common.render_cycles), per scene -> speed.md. Also: a
``--time-limit`` render per scene and backend (does the render end on time?) and the wave occupancy
(RenderStats.rays_per_query).

    ./kajiya bench speed [--scenes cornell_box,spheres] [--samples 64] [--threads 2] [--time-limit 10]
                         [--backend COMPILED,NUMPY] [--quick]
"""
import argparse
import os
import pathlib

from . import common as bc
from .engine import measure_threads

SCENES = ("cornell_box", "spheres")
UNBOUNDED_SPP = 1 << 24             # a time-limited render's sample count: the time limit ends it


def measure_scene(name, backends, samples, threads, time_limit):
    """{backend: {"n": stats N threads, "one": stats 1 thread, "limited": stats of the time-limited render},
    "Cycles": Run, "export_s", "pixels"} for one scene."""
    scene, camera, export_s, b_scene = bc.open_and_export(name)
    bounces = b_scene.cycles.max_bounces
    out = {"export_s": export_s, "pixels": camera.width * camera.height}
    for backend in backends:
        print(f"  {name} {backend}", flush=True)
        best = measure_threads(scene, camera, threads, 1, samples=samples, max_bounces=bounces, backend=backend)
        limited = None
        if time_limit > 0:
            limited = bc.render_kajiya(name, reuse=(scene, camera, export_s), samples=UNBOUNDED_SPP,
                                       time_limit=time_limit, threads=threads, backend=backend).stats
        out[backend] = {"n": best[threads][0], "one": best[1][0], "limited": limited}
        if out[backend]["n"].backend != backend:
            raise RuntimeError(f"{name}: asked for {backend}, rendered {out[backend]['n'].backend} "
                               f"({out[backend]['n'].backend_note})")
    out["Cycles"] = bc.render_cycles(name, samples=samples, threads=threads)
    return out


def _share(embree_seconds, seconds):
    """Embree's share of the time, or a dash where the rays were traced inside the compiled bounce (its time in
    Embree is not measured there: kernels/embree.py; engine.md replays the same rays through embreex)."""
    return f"{embree_seconds / seconds:.1%}" if embree_seconds > 0 else "— (traced in the kernels)"


def scene_table(name, r, backends, samples, threads, time_limit):
    pixels = r["pixels"]
    cy = r["Cycles"]
    cy_pps = pixels * samples / cy.wall_s

    def pps(s):
        return s.paths / s.seconds

    def row(label, fn, cycles="—"):
        return (label, *(fn(r[b]) for b in backends), cycles)

    rows = [
        row("**Paths/s**, N threads", lambda k: f"{pps(k['n']):,.0f}", f"{cy_pps:,.0f}"),
        row("**Kajiya / Cycles paths/s** (target ≥ 1.0)", lambda k: f"**{pps(k['n']) / cy_pps:.3f}**"),
        row("Render seconds / Cycles wall seconds", lambda k: f"{k['n'].seconds / cy.wall_s:.2f}",
            f"{cy.wall_s:.2f} s wall ({cy.render_s:.2f} s render)"),
        row(f"**Thread scaling 1 -> {threads}** (paths/s ratio; target ≥ 1.8 compiled)",
            lambda k: f"**{pps(k['n']) / pps(k['one']):.2f}**"),
        row("Paths/s, 1 thread", lambda k: f"{pps(k['one']):,.0f}"),
        row("Embree share of wall time, 1 thread", lambda k: _share(k['one'].embree_seconds, k['one'].seconds)),
        row(f"Embree thread-seconds / ({threads} x wall), {threads} threads",
            lambda k: _share(k['n'].embree_seconds, threads * k['n'].seconds)),
        row("Rays per path (closest hit + shadow)", lambda k: f"{k['n'].rays / k['n'].paths:.2f}"),
        row("Kajiya rays/s", lambda k: f"{k['n'].rays / k['n'].seconds:,.0f}"),
        row("**Closest-hit rays per Embree call** (RenderStats.rays_per_query: wave occupancy)",
            lambda k: f"**{k['n'].rays_per_query:,.0f}**"),
    ]
    if time_limit > 0:
        rows.append(row(f"**Render seconds of a {time_limit:g} s time_limit render** (target ≤ {time_limit + 0.5:g})",
                        lambda k: f"**{k['limited'].seconds:.2f}**" if k["limited"] else "—"))
        rows.append(row("  its mean spp, rays per Embree call",
                        lambda k: f"{k['limited'].paths / pixels:.1f}, {k['limited'].rays_per_query:,.0f}"
                        if k["limited"] else "—"))
    rows.append(("Export seconds (depsgraph -> arrays)", *[f"{r['export_s']:.3f}"] * len(backends), "—"))
    side = f"{pixels} pixels"
    return (f"## {name}, {side}, {samples} spp, {threads} threads\n\n"
            + bc.md_table(("measure", *(f"Kajiya {b}" for b in backends), "Cycles"), rows))


def main(argv=None):
    """The speed part: paths/s per backend, Kajiya/Cycles ratio, thread scaling, Embree share, time limit."""
    ap = argparse.ArgumentParser(prog="bench speed", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", help="one scene (the same as --scenes NAME)")
    ap.add_argument("--scenes", default=",".join(SCENES), help=f"comma-separated (default {','.join(SCENES)})")
    ap.add_argument("--samples", type=int, help="samples per pixel (default 64; 8 with --quick)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--time-limit", type=float, help="seconds of a time-limited render per scene and backend "
                                                     "(default 10; 1 with --quick; 0: none)")
    bc.add_backend_arg(ap)
    ap.add_argument("--quick", action="store_true", help="8 spp, written to out/bench_quick/speed.md")
    ap.add_argument("--out", help="default docs/benchmarks/speed.md (out/bench_quick/speed.md with --quick)")
    args = ap.parse_args(argv)
    args.samples = args.samples or (8 if args.quick else 64)
    time_limit = args.time_limit if args.time_limit is not None else (1.0 if args.quick else 10.0)
    scenes = [args.scene] if args.scene else [s for s in args.scenes.split(",") if s]
    backends = bc.parse_backends(args.backend)
    out = pathlib.Path(args.out) if args.out else bc.out_dir(args.quick) / "speed.md"
    machine = bc.machine_line()
    bc.register_addon()

    tables = [scene_table(name, measure_scene(name, backends, args.samples, args.threads, time_limit), backends,
                          args.samples, args.threads, time_limit) for name in scenes]
    command = "./kajiya bench speed " + " ".join(argv or [])
    head = (f"# Speed: Kajiya's backends against Cycles\n\n"
            f"Machine: {machine}; load average at the end {os.getloadavg()[0]:.2f}. "
            f"Command: `{command.strip()}`{' (**quick smoke run**)' if args.quick else ''}. "
            "Kajiya: best of one render per thread count after a 1-spp warm-up (the compiled kernels loaded), "
            "default workers (the compiled backend on threads; the NumPy core on threads too in bpy on Python "
            "3.12+, see `engine.md` for forked processes); paths/s = camera paths / `RenderStats.seconds` (BVH build "
            "included). Cycles: paths / wall seconds of `bpy.ops.render.render` (sync, BVH, render, EXR write), "
            "matched settings (`common.py`). The time-limited render asks for unbounded samples with "
            "`time_limit`; its seconds are `RenderStats.seconds`.\n\n")
    text = head + "\n".join(tables)
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out}")
    return 0
