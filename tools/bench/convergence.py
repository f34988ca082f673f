"""Error against time and samples: Kajiya and Cycles on the same scenes, same process, same run.

    ./kajiya bench convergence [--quick] [--scenes a,b] [--budgets 1,2.5,5,10,20] [--ladder-seconds 16]
                               [--backend COMPILED,NUMPY]

For each scene, Kajiya on each backend of --backend (default both: "Kajiya COMPILED", "Kajiya NUMPY") and Cycles
render at matched settings (common.py, references.CYCLES_MATCHED: box filter 1 px, no denoising, adaptive
sampling or clamping, the sidecar's bounce limits and light sampling mode), 2 threads each, alternating engine by
engine so that a change in the machine's load hits both:

- an spp ladder 1, 2, 4, ... (a new seed per rung), stopped for an engine once its next rung would take longer
  than --ladder-seconds (or exceed --max-spp);
- fixed time budgets (default 1, 2.5, 5, 10, 20 s): Kajiya's RenderSettings.time_limit, Cycles'
  scene.cycles.time_limit, each with an unbounded sample count; the wall time of every render is measured too.

Each image is compared with the scene's converged reference (tools/make_bench_refs.py): RMSE (radiance units) and
relMSE = mean((x - r)^2 / (r^2 + 0.01)) over pixels and channels, both with the reference's own noise subtracted
(common.py). Reported: error against wall time and against spp; the equal-time RMSE ratio Kajiya / Cycles at each
budget (the headline: Cornell box 256 x 256 at 10 s); the time to reach relMSE 1e-2 and 1e-3 (log-log interpolation
between the measured points that bracket the target, else the log-log fit of all points, marked 'fit'); the
convergence slope d log RMSE / d log spp (least squares over the ladder; -0.5 for independent samples, steeper for
stratified ones at low spp); samples per second. The exact scenes (furnace, closed box) are checked at a few spp:
their error is float round-off.

Writes convergence.md (tables), convergence.png (relMSE vs wall time and RMSE vs spp, log-log, both engines),
strip_<scene>.png (Kajiya | Cycles | difference at the largest equal time budget, else the last common spp rung) and
convergence.json (every measured point) into docs/benchmarks/, or out/bench_quick/ with --quick.
"""
import argparse
import dataclasses
import json
import pathlib
import sys
import time

import numpy as np

from . import common as bc
from . import plots

SCENES = ["cornell_box", "spheres", "light_area_rect"]
EXACT = ["furnace", "closed_box"]
BUDGETS = [1.0, 2.5, 5.0, 10.0, 20.0]
QUICK = {"scenes": ["cornell_box", "light_area_rect"], "exact": ["furnace"], "budgets": [0.5, 1.0, 2.0],
         "ladder_seconds": 3.0, "max_spp": 64}
HEADLINE = ("cornell_box", 10.0)
TARGETS = (1e-2, 1e-3)
ENGINES = ("Kajiya", "Cycles")      # the default engines of plots and summaries; a run's: engines(backends)
UNBOUNDED_SPP = 1 << 24


def engines(backends):
    """The engine labels of a run: 'Kajiya <backend>' per backend, then 'Cycles'."""
    return tuple(f"Kajiya {b}" for b in backends) + ("Cycles",)


def kajiya_engines(names):
    return [e for e in names if e.startswith("Kajiya")]


@dataclasses.dataclass
class Point:
    """One measured render. series 'spp' (fixed samples) or 'time' (time budget); spp = samples per pixel (Kajiya
    under a time limit: mean over pixels; Cycles under a time limit: estimated as render_s x the ladder's spp/s,
    see spp_estimated); wall_s, render_s in seconds (common.Run); errors against the reference."""
    scene: str
    engine: str
    series: str
    seed: int
    spp: float
    budget_s: float
    wall_s: float
    render_s: float
    paths: int
    rmse: float
    rel_mse: float
    rmse_raw: float
    rel_mse_raw: float
    mean_ratio: float = float("nan")     # image mean / reference mean over the reference's finite pixels
    spp_estimated: bool = False


def _point(scene, series, seed, budget, run, ref, pixels):
    e = bc.errors(run.image, ref)
    spp = run.spp if series == "spp" or run.engine == "Cycles" else run.paths / pixels
    valid = np.isfinite(ref.mean)
    ratio = float(run.image[valid].mean() / ref.mean[valid].mean()) if ref.mean[valid].mean() > 0 else float("nan")
    return Point(scene, run.engine, series, seed, spp, budget, run.wall_s, run.render_s, int(run.paths),
                 e["rmse"], e["rel_mse"], e["rmse_raw"], e["rel_mse_raw"], ratio)


def _log(p):
    spp = "?" if p.spp is None else f"{p.spp:.4g}"
    print(f"  {p.scene:16s} {p.engine:6s} {p.series:4s} spp {spp:>7s} budget {p.budget_s:5.1f}  wall {p.wall_s:6.2f} s"
          f"  RMSE {p.rmse:.4g}  relMSE {p.rel_mse:.4g}", flush=True)


def measure_scene(name, ref, budgets, ladder_seconds, max_spp, ladder=None, threads=2, backends=("COMPILED",)):
    """Every render of one scene, the engines (Kajiya per backend, Cycles) alternating. ``ladder``: fixed spp list (no time stop) or None.
    Returns (points, {engine: image}), the images those of the last time budget (else the last ladder rung)."""
    b_scene, _ = bc.open_scene(name)
    core = bc.export(b_scene)                    # the core scene is plain arrays: reused for every Kajiya render
    pixels = core[1].width * core[1].height
    if ref.mean.shape[:2] != (core[1].height, core[1].width):
        raise ValueError(f"{name}: reference {ref.mean.shape[:2]} against a {core[1].height}x{core[1].width} render")
    points, images = [], {}

    def record(run, series, seed, budget, label):
        images[label] = run.image
        points.append(_point(name, series, seed, budget, run, ref, pixels))
        points[-1].engine = label
        _log(points[-1])
        return points[-1]

    def kajiya(backend, series, seed, budget, **kw):
        run = bc.render_kajiya(name, reuse=core, seed=seed, threads=threads, backend=backend, **kw)
        if run.stats.backend != backend:
            raise RuntimeError(f"{name}: asked for {backend}, rendered {run.stats.backend} ({run.stats.backend_note})")
        return record(run, series, seed, budget, f"Kajiya {backend}")

    def cycles(series, seed, budget, **kw):
        return record(bc.render_cycles(name, seed=seed, reopen=False, threads=threads, **kw), series, seed, budget,
                      "Cycles")

    names = engines(backends)
    render = {f"Kajiya {b}": (lambda spp, seed, b=b: kajiya(b, "spp", seed, 0.0, samples=spp)) for b in backends}
    render["Cycles"] = lambda spp, seed: cycles("spp", seed, 0.0, samples=spp)
    rungs = ladder or [2 ** i for i in range(int(np.log2(max_spp)) + 1)]
    alive, strip = set(names), None
    for i, spp in enumerate(rungs):
        for engine in names:
            if engine not in alive:
                continue
            p = render[engine](spp, 1 + i)
            if ladder is None and 2.0 * p.wall_s > ladder_seconds:     # the next rung would take twice as long
                alive.discard(engine)
        if strip is None and len(alive) < len(names):      # the strip compares both engines at the same rung
            strip = dict(images)
        if not alive:
            break
    for j, budget in enumerate(budgets):
        for b in backends:
            kajiya(b, "time", 100 + j, budget, samples=UNBOUNDED_SPP, time_limit=budget)
        cycles("time", 100 + j, budget, time_limit=budget)
    # Cycles does not report the samples of a time-limited render: estimate them from its ladder's rate
    rate = _rate(points, "Cycles")
    for p in points:
        if p.engine == "Cycles" and p.series == "time":
            p.spp, p.spp_estimated = (p.render_s * rate["spp_per_s"] if rate else None), True
    return points, (images if budgets or strip is None else strip)


def _rate(points, engine):
    """Samples per second from the engine's largest ladder rung (engine's own render seconds): spp/s and paths/s."""
    rungs = [p for p in points if p.engine == engine and p.series == "spp" and p.render_s > 0]
    if not rungs:
        return None
    top = max(rungs, key=lambda p: p.spp)
    return {"spp": top.spp, "spp_per_s": top.spp / top.render_s, "paths_per_s": top.paths / top.render_s}


def summarize(points, engine):
    """Per-engine figures of one scene: rate, slopes, times to the relMSE targets, efficiency."""
    mine = [p for p in points if p.engine == engine]
    ladder = sorted((p for p in mine if p.series == "spp"), key=lambda p: p.spp)
    spp = np.array([p.spp for p in ladder], float)
    err = np.array([p.rmse for p in ladder], float)
    out = {"rate": _rate(points, engine), "slope": bc.loglog_fit(spp, err)[0],
           "slope_low": bc.loglog_fit(spp[spp <= 8], err[spp <= 8])[0],
           "slope_high": bc.loglog_fit(spp[spp >= 16], err[spp >= 16])[0]}
    t = np.array([p.wall_s for p in mine], float)
    rel = np.array([p.rel_mse for p in mine], float)
    out["to_target"] = {str(tg): bc.time_to_target(t, rel, tg) for tg in TARGETS}
    timed = [p for p in mine if p.series == "time"]
    if timed:
        last = max(timed, key=lambda p: p.budget_s)
        out["efficiency"] = 1.0 / (last.rel_mse * last.wall_s) if last.rel_mse > 0 else float("nan")
        out["efficiency_budget"] = last.budget_s
        out["mean_ratio"] = last.mean_ratio
    return out


def equal_time_rows(points):
    """(scene, budget, {engine: Point}) for each budget measured by Cycles and at least one Kajiya backend."""
    rows = []
    for scene in dict.fromkeys(p.scene for p in points):
        for budget in sorted({p.budget_s for p in points if p.scene == scene and p.series == "time"}):
            group = {p.engine: p for p in points if p.scene == scene and p.series == "time" and p.budget_s == budget}
            if "Cycles" in group and kajiya_engines(group):
                rows.append((scene, budget, group))
    return rows


def _ratio(a, b):
    return a / b if b > 0 else float("nan")


def _target_cell(how_t):
    how, t = how_t
    if how == "none":
        return "—"
    if how == "below":
        return f"< {t:.3g} s"
    return f"{t:.3g} s" + (" (fit)" if how == "fit" else "")


def write_markdown(path, points, exact_points, summaries, refs, argv, quick, seconds, machine, names=ENGINES):
    eq = equal_time_rows(points)
    head_scene, head_budget = HEADLINE
    ks = kajiya_engines(names)
    lines = ["# Error against time: Kajiya and Cycles\n",
             f"Written by `tools/bench/convergence.py` (do not edit by hand): `./kajiya bench convergence"
             f"{' ' + ' '.join(argv) if argv else ''}`{' (**quick smoke run**)' if quick else ''}, "
             f"{seconds / 60:.1f} min. Machine: {machine}; load average at the end "
             f"{__import__('os').getloadavg()[0]:.2f}. Engines: {', '.join(names)}, on the CPU with 2 threads "
             "each, in one process, alternating render by render.\n",
             "Metrics over all pixels and channels against the converged reference, with the reference's own "
             "variance subtracted (`tools/bench/common.py`): RMSE in radiance units, relMSE = mean((x − r)² / "
             "(r² + 0.01)). Time = measured wall seconds of each render (Kajiya: export + render; Cycles: the whole "
             "`bpy.ops.render.render` call). A Cycles reference counts any difference between the two engines' "
             "converged images as Kajiya's error; the analytic ones judge both.\n"]
    for scene in dict.fromkeys(r[0] for r in eq):
        rows = [r for r in eq if r[0] == scene]
        best = min(rows, key=lambda r: abs(r[1] - head_budget))
        note = "" if best[1] == head_budget else f" (no {head_budget:g} s budget in this run)"
        group, c = best[2], best[2]["Cycles"]
        ratios = "; ".join(f"{e}: {_ratio(group[e].rmse, c.rmse):.3f} (relMSE ratio "
                           f"{_ratio(group[e].rel_mse, c.rel_mse):.3f})" for e in ks if e in group)
        text = f"{scene} {refs[scene]['size']} at {best[1]:g} s{note}: RMSE Kajiya / Cycles, {ratios}"
        lines.append(f"**Headline: {text}.**\n" if scene == head_scene else f"- Equal time, {text}.")
    lines.append("")
    lines.append("References (`tools/make_bench_refs.py`, `docs/benchmarks/refs/`):\n")
    lines += [f"- {name} ({r['size']}): {r['comment']}" for name, r in refs.items()]
    lines.append("\n![error against time](convergence.png)\n")

    lines.append("## Equal time\n")
    lines.append("Budget = the time limit given to every engine. 'at equal wall' rescales the RMSE ratio "
                 "by √(Kajiya wall / Cycles wall), i.e. assumes RMSE ∝ t^−½. Cycles' spp under a time limit is "
                 "estimated (≈) from its render time and its ladder's rate; Kajiya's is the mean over pixels.\n")
    rows = []
    for s, b, group in eq:
        c = group["Cycles"]
        row = [s, f"{b:g}"]
        for e in ks:
            k = group.get(e)
            row += ([f"{k.wall_s:.2f}", bc.fmt(k.spp), bc.fmt(k.rmse), f"**{_ratio(k.rmse, c.rmse):.3f}**",
                     f"{_ratio(k.rmse, c.rmse) * np.sqrt(k.wall_s / c.wall_s):.3f}"] if k else ["—"] * 5)
        row += [f"{c.wall_s:.2f}", "≈" + bc.fmt(c.spp) if c.spp else "—", bc.fmt(c.rmse)]
        rows.append(row)
    heads = ["scene", "budget s"]
    for e in ks:
        short = e.replace("Kajiya ", "")
        heads += [f"{short} wall s", f"{short} spp", f"{short} RMSE", f"{short} RMSE ratio K/C",
                  f"{short} at equal wall"]
    heads += ["Cycles wall s", "Cycles spp", "Cycles RMSE"]
    lines.append(bc.md_table(heads, rows))
    rows = [[s, f"{b:g}"] + [bc.fmt(group[e].rel_mse) if e in group else "—" for e in ks]
            + [bc.fmt(group["Cycles"].rel_mse)]
            + [f"{_ratio(group[e].rel_mse, group['Cycles'].rel_mse):.3f}" if e in group else "—" for e in ks]
            for s, b, group in eq]
    lines.append("relMSE at the same budgets:\n")
    lines.append(bc.md_table(["scene", "budget s"] + [f"{e} relMSE" for e in ks] + ["Cycles relMSE"]
                             + [f"{e.replace('Kajiya ', '')} relMSE ratio K/C" for e in ks], rows))

    lines.append("## Per scene and engine\n")
    lines.append("Samples/s from the largest ladder rung (the engine's own render time). Slope = least-squares "
                 "d log RMSE / d log spp over the ladder (all rungs; spp ≤ 8; spp ≥ 16). Time to a relMSE target: "
                 "log-log interpolation between the two measured renders that bracket it; '(fit)': extrapolated "
                 "from the log-log fit of relMSE against wall time over all of the engine's renders; '<': the "
                 "fastest render was already below it. Efficiency = "
                 "1 / (relMSE × wall s) at the largest budget. Mean / reference: the image mean over the reference's "
                 "at the largest budget (absolute radiance: 1 within noise).\n")
    rows = []
    for scene, per in summaries.items():
        for engine in names:
            s = per[engine]
            rate = s["rate"] or {}
            rows.append([scene, engine, bc.fmt(rate.get("spp_per_s")), bc.fmt(rate.get("paths_per_s")),
                         bc.fmt(s["slope"]), bc.fmt(s["slope_low"]), bc.fmt(s["slope_high"]),
                         _target_cell(s["to_target"][str(TARGETS[0])]), _target_cell(s["to_target"][str(TARGETS[1])]),
                         bc.fmt(s.get("efficiency")), f"{s.get('mean_ratio', float('nan')):.4f}"])
    lines.append(bc.md_table(["scene", "engine", "spp/s", "paths/s", "slope", "slope spp≤8", "slope spp≥16",
                              "t(relMSE 1e-2)", "t(relMSE 1e-3)", "efficiency", "mean / reference"], rows))

    lines.append("## Error against samples per pixel\n")
    rows = []
    for scene in summaries:
        ladder = {(p.engine, p.spp): p for p in points if p.scene == scene and p.series == "spp"}
        for spp in sorted({k[1] for k in ladder}):
            c = ladder.get(("Cycles", spp))
            row = [scene, f"{spp:g}"]
            for e in ks:
                k = ladder.get((e, spp))
                row += ([f"{k.wall_s:.2f}", bc.fmt(k.rmse), f"{_ratio(k.rmse, c.rmse):.3f}" if c else "—"]
                        if k else ["—"] * 3)
            row += [f"{c.wall_s:.2f}", bc.fmt(c.rmse)] if c else ["—"] * 2
            rows.append(row)
    heads = ["scene", "spp"]
    for e in ks:
        short = e.replace("Kajiya ", "")
        heads += [f"{short} wall s", f"{short} RMSE", f"{short} RMSE ratio K/C"]
    lines.append(bc.md_table(heads + ["Cycles wall s", "Cycles RMSE"], rows))

    if exact_points:
        lines.append("## Exact scenes\n")
        lines.append("Scenes whose every (furnace: non-silhouette) pixel has a closed form that both engines reach at "
                     "any spp with these settings (BSDF sampling; the closed box without Russian roulette): the "
                     "error is float round-off, and a larger one would be a bug.\n")
        rows = [[p.scene, p.engine, f"{p.spp:g}", f"{p.wall_s:.2f}", f"{p.rmse:.2e}", f"{p.rel_mse:.2e}"]
                for p in exact_points]
        lines.append(bc.md_table(["scene", "engine", "spp", "wall s", "RMSE", "relMSE"], rows))
    path.write_text("\n".join(lines))


def _reference(name, quick, ref_dir):
    """The scene's reference and where it came from; makes it when missing (quick ones under --quick)."""
    dirs = [pathlib.Path(ref_dir)] if ref_dir else [bc.REFS] + ([bc.QUICK_OUT / "refs"] if quick else [])
    for d in dirs:
        if bc.reference_path(name, d).exists():
            return bc.load_reference(name, d)
    import make_bench_refs
    print(f"  no reference for {name} in {dirs[0]}: making it{' (quick)' if quick else ' (can take minutes)'}",
          flush=True)
    make_bench_refs.main([name, "--out", str(dirs[-1])] + (["--quick"] if quick else []))
    return bc.load_reference(name, dirs[-1])


def _floats(s):
    return [float(v) for v in s.split(",") if v]


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="bench convergence", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smoke run: 2 scenes, budgets 0.5-2 s, to out/bench_quick")
    ap.add_argument("--scenes", help=f"comma-separated (default {','.join(SCENES)})")
    ap.add_argument("--exact", help=f"exact scenes, comma-separated (default {','.join(EXACT)}; '' for none)")
    ap.add_argument("--budgets", help="time budgets in seconds, comma-separated (default 1,2.5,5,10,20)")
    ap.add_argument("--ladder-seconds", type=float,
                    help="an engine's spp ladder stops once its next rung would take longer than this (default 16)")
    ap.add_argument("--max-spp", type=int, help="top of the spp ladder (default 4096)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--refs", help="reference folder (default docs/benchmarks/refs)")
    ap.add_argument("--out", help="output folder (default docs/benchmarks, or out/bench_quick with --quick)")
    bc.add_backend_arg(ap)
    args = ap.parse_args(argv)
    backends = bc.parse_backends(args.backend)
    names = engines(backends)
    q = QUICK if args.quick else {}
    scenes = args.scenes.split(",") if args.scenes else q.get("scenes", SCENES)
    exact = ([s for s in args.exact.split(",") if s] if args.exact is not None else q.get("exact", EXACT))
    budgets = _floats(args.budgets) if args.budgets else q.get("budgets", BUDGETS)
    ladder_seconds = args.ladder_seconds or q.get("ladder_seconds", 16.0)
    max_spp = args.max_spp or q.get("max_spp", 4096)
    out = pathlib.Path(args.out) if args.out else bc.out_dir(args.quick)
    out.mkdir(parents=True, exist_ok=True)

    start, machine = time.perf_counter(), bc.machine_line()
    bc.register_addon()
    points, exact_points, summaries, refs = [], [], {}, {}
    for name in scenes + exact:
        ref = _reference(name, args.quick, args.refs)
        h, w = ref.mean.shape[:2]
        refs[name] = {"size": f"{w}×{h}", "kind": ref.kind, "comment": ref.comment}
        print(f"{name}: {w}x{h}, {ref.kind} reference", flush=True)
        if name in exact:
            exact_points += measure_scene(name, ref, [], 0.0, 0, ladder=[1, 4, 16], threads=args.threads,
                                          backends=backends)[0]
            continue
        pts, images = measure_scene(name, ref, budgets, ladder_seconds, max_spp, threads=args.threads,
                                    backends=backends)
        budget = max(budgets) if budgets else None
        when = f"{budget:g} s each" if budget else "the last spp rung both reached"
        plots.image_strip(out / f"strip_{name}.png", images[names[0]], images["Cycles"],
                          f"{name} {w}x{h}: {names[0]} | Cycles, equal time, {when}")
        points += pts
        summaries[name] = {e: summarize(pts, e) for e in names}
    seconds = time.perf_counter() - start

    md, png, js = out / "convergence.md", out / "convergence.png", out / "convergence.json"
    write_markdown(md, points, exact_points, summaries, refs, argv, args.quick, seconds, machine, names)
    plots.convergence_figure(png, points, refs, names)
    js.write_text(json.dumps({"machine": machine, "argv": argv, "seconds": seconds, "refs": refs,
                              "points": [dataclasses.asdict(p) for p in points + exact_points],
                              "summaries": summaries}, indent=1, default=float) + "\n")
    print(md.read_text())
    print(f"wrote {md}, {png} and {js} in {seconds:.0f} s")
    return 0
