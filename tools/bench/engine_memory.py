"""Engine benchmark, part 4: peak memory at several resolutions, each render in a fresh process (tracemalloc, which
numpy reports to, and the peak resident set): memory beyond the film, per path in flight. The worker is this module
run as ``python -m bench.engine_memory JOBS.pickle INDEX MODE``."""
import json
import os
import pathlib
import pickle
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np

from .common import REPO, TOOLS, md_table
from .engine import PKG, core, export_cornell


def memory_per_path(peak_bytes, film_bytes, scene_bytes, paths_total, threads, wave_size):
    """Bytes beyond the film and the scene data, and that per path in flight (at most 2 x threads waves of
    wave_size paths, fewer when the whole render is smaller) and per path executing (threads waves)."""
    beyond = peak_bytes - film_bytes - scene_bytes
    in_flight = max(1, min(paths_total, 2 * threads * wave_size))
    executing = max(1, min(paths_total, threads * wave_size))
    return beyond, beyond / in_flight, beyond / executing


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
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(TOOLS), os.environ.get("PYTHONPATH")])))
        for i, job in enumerate(jobs):
            row = {"label": job["label"], "w": job["w"], "h": job["h"], **job["settings"]}
            for mode in ("trace", "rss"):
                proc = subprocess.run([sys.executable, "-m", __spec__.name, str(path), str(i), mode],
                                      capture_output=True, text=True, env=env)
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


if __name__ == "__main__":
    memory_worker(sys.argv[1:])
