"""Kajiya's benchmark: one command, several parts, Kajiya against Cycles in the same process and run.

    ./kajiya bench [--quick] [--skip PART,...]     every part, in order (about 25 minutes on 2 cores; --quick: a
                                                   smoke run of each, written to out/bench_quick/)
    ./kajiya bench PART [args]                     one part; `./kajiya bench PART --help` lists its options

Parts, one module each in this package (each writes into docs/benchmarks/, or out/bench_quick/ with --quick):

    speed        Kajiya (engine.measure_threads, the engine part's measurement) against Cycles   -> speed.md
    convergence  error against time and spp, both engines, equal-time ratios, slopes; image strips
                 (references: tools/make_bench_refs.py)                           -> convergence.md/.png, strip_*.png
    equal_spp    equal-spp relMSE per object region over K seeds, Kajiya / Cycles with a bootstrap
                 95 % interval (which engine is noisier at the same samples, and where)         -> equal_spp.md
    engine       engine rays/s against raw embreex, memory, time to first pixel, profile          -> engine.md
    knobs        bias and variance per setting over K seeds                                       -> knobs.md
    presets      measured time and error of the Preview / Production / Reference presets          -> presets.md/.png
    farm         ./kajiya farm on 1 and 2 LocalCluster workers, per-task overhead, N-worker model  -> farm.md

Helpers: common.py (scenes, matched renders, metrics), plots.py (matplotlib), nodes.py (a standalone benchmark
of the shader-node evaluator: `./kajiya python tools/bench/nodes.py`). The reference format is tools/references.py.

speed, convergence and engine measure each Kajiya backend of `--backend` (default COMPILED,NUMPY) side by side;
knobs and presets render on the default backend (AUTO) and name it. Figures are from one run on one machine: quote
the ratios; absolute seconds depend on the machine and its load.
"""
import argparse
import importlib
import pathlib
import sys
import time
import traceback

# tools/ (addon_loader, references) and the repository (engine_core, for its constants) on the path, once
for _path in (pathlib.Path(__file__).resolve().parents[1], pathlib.Path(__file__).resolve().parents[2]):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

PARTS = ("speed", "convergence", "equal_spp", "engine", "knobs", "presets", "farm")    # each a module of this package with main(argv)


def run_part(name, argv):
    """Run one part with ``argv``; returns (status, seconds): 'ok' or 'failed'."""
    t0 = time.perf_counter()
    print(f"[bench] {name} {' '.join(argv)}".rstrip(), flush=True)
    try:
        code = importlib.import_module(f"{__name__}.{name}").main(list(argv))             # an exit code, or the part's results (ok)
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

