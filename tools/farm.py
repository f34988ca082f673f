"""Render an animation (or a hero frame) on a Dask cluster: ``./kajiya farm SCENE.blend OUT_DIR``.

    ./kajiya farm SCENE.blend OUT_DIR [--frames 1-250] [--samples N] [--splits K] [--scheduler tcp://host:port]
                                      [--workers N] [--retries R]

1. One bpy process (tools/farm_blender.py) exports each frame's core scene once into OUT_DIR/.kajiya-farm/scene/,
   content-addressed (unchanged geometry is written, and read by a worker, once).
2. Tasks are (frame, samples [s0, s1)): K consecutive ranges per frame. They run on a LocalCluster of this machine
   (processes, one per core, loopback only) or, with --scheduler, on a cluster started with ``dask scheduler`` and
   ``dask worker`` (README: the workers need this checkout on PYTHONPATH, its venv, and OUT_DIR on a shared disk).
   Workers import engine_core only: no Blender. Each finished task's sums are kept in OUT_DIR/.kajiya-farm/splits/
   (temp + rename), so a job run again resumes from them.
3. A frame's tasks are merged in sample order (engine_core/farm.merge): the film of one machine rendering every
   sample with the same seed, bit for bit. With a noise threshold a frame gets no further splits once its merged
   relative error reaches it. OUT_DIR/frame_NNNN.exr (multilayer: Combined and every enabled pass, stamped with
   seed, samples and relative error) and frame_NNNN.png are written under temporary names and renamed.

Exit status: 0 done; 2 bad input (the scene cannot be opened or exported); 1 a task failed (the message names the
frame); 130 interrupted (finished tasks are kept; run the same command again to resume).
"""
import argparse
import json
import logging
import os
import pathlib
import pickle
import subprocess
import sys
import time
from collections import deque

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))       # engine_core, for this process and (inherited) the LocalCluster's workers

PROG = "kajiya farm"
BAD_INPUT, FAILED, CANCELLED = 2, 1, 130


class FarmError(RuntimeError):
    """A task failed for good (after its retries): the message names the frame and its samples."""


def say(message):
    print(f"{PROG}: {message}", file=sys.stderr, flush=True)


def split_path(job_dir, frame, info, s0, s1):
    """Where a finished task's sums are kept: named by the frame's content hashes, so a changed scene never
    reuses them."""
    return pathlib.Path(job_dir) / "splits" / \
        f"{frame:04d}-{info['geometry'][:12]}-{info['rest'][:12]}-{s0:06d}-{s1:06d}.pkl"


def save_split(path, result):
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.stem}.tmp-{os.getpid()}")
    with open(tmp, "wb") as fh:
        pickle.dump(result, fh, protocol=5)
    os.replace(tmp, path)


def load_split(path):
    try:
        with open(path, "rb") as fh:
            return pickle.load(fh)
    except (OSError, EOFError, pickle.UnpicklingError):
        return None                     # a damaged file: rendered again


class Progress:
    """``kajiya farm | 7/12 tasks | 58.3 % | elapsed 0:03 | ETA 0:02`` on stderr, about once a second."""

    def __init__(self, total, stream=sys.stderr, interval=1.0):
        self.total, self.done, self.stream, self.interval = total, 0, stream, interval
        self.start = self.last = time.perf_counter()
        self.rendered = 0               # tasks rendered by this run (not loaded from disk): the ETA's rate

    def step(self, rendered=True, force=False):
        self.done += 1
        self.rendered += bool(rendered)
        now = time.perf_counter()
        if force or now - self.last >= self.interval or self.done == self.total:
            self.last = now
            print(self.line(now), file=self.stream, flush=True)

    def line(self, now):
        elapsed = now - self.start
        left = self.total - self.done
        eta = elapsed / self.rendered * left if self.rendered else None
        return (f"{PROG} | {self.done}/{self.total} tasks | {100 * self.done / max(self.total, 1):.1f} % | "
                f"elapsed {_clock(elapsed)} | ETA {'--:--' if eta is None else _clock(eta)}")


def _clock(seconds):
    s = int(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


def write_exr(path, film, info, samples):
    """The frame's multilayer EXR (Combined RGBA and every pass, float32, Blender's "<layer>.<pass>.<channel>"
    names), stamped like addon/engine.py, written beside ``path`` and renamed into place."""
    import numpy as np
    import OpenEXR
    layer = info["layer"]
    rgba = film.combined_rgba()
    channels = {f"{layer}.Combined.{c}": np.ascontiguousarray(rgba[..., i]) for i, c in enumerate("RGBA")}
    for name, letters in info["passes"]:
        pixels = film.pass_pixels(name)
        for i, c in enumerate(letters):
            channels[f"{layer}.{name}.{c}"] = np.ascontiguousarray(pixels[..., i], np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "Kajiya Seed": str(info["seed"]), "Kajiya Samples": str(samples)}
    if film.batches > 1:
        rel, rel_se = film.relative_error()
        header["Kajiya Relative Error"] = f"{rel:.5f} +- {rel_se:.5f}"
    tmp = path.with_name(f"{path.stem}.tmp-{os.getpid()}{path.suffix}")
    OpenEXR.File(header, channels).write(str(tmp))
    os.replace(tmp, path)


def run_job(manifest, job_dir, out_dir, client, splits, retries=2, progress=None, stop_after=None,
            task=None):
    """Render every frame of ``manifest`` (tools/farm_blender.export_frames) on ``client`` (a distributed Client):
    ``splits`` sample ranges per frame, merged in order, one EXR per frame in ``out_dir``. Returns
    {frame: (Film, samples merged, tasks rendered by this run)}. ``stop_after``: stop (KeyboardInterrupt) once this
    many tasks have been rendered (tests: an interrupted job); ``task``: the worker function (tests)."""
    from distributed import wait
    from engine_core import farm
    task = task or farm.render_split
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    frames = sorted(int(f) for f in manifest["frames"])
    plans = {f: farm.split_plan(manifest["frames"][str(f)]["samples"], splits) for f in frames}
    total = sum(len(p) for p in plans.values())
    progress = progress or Progress(total)
    state = {f: {"film": None, "next": 0, "got": {}, "halted": False, "rendered": 0} for f in frames}
    queue = deque((f, i) for f in frames for i in range(len(plans[f])))
    width = 2 * max(1, sum(client.nthreads().values()))
    inflight = {}
    rendered = 0
    done = {}

    def frame_file(f):
        info = manifest["frames"][str(f)]
        return farm.FrameFile(f, str(pathlib.Path(job_dir) / "scene"), info["geometry"], info["rest"])

    def advance(f):                     # merge the frame's finished prefix in sample order; halt or finish it
        st, info = state[f], manifest["frames"][str(f)]
        if st["film"] is None:
            st["film"] = farm.Film(info["width"], info["height"], batches=info["batches"])
        while st["next"] in st["got"] and not st["halted"]:
            farm.add_split(st["film"], st["got"].pop(st["next"]))
            st["next"] += 1
            threshold = info["noise_threshold"]
            if threshold > 0 and st["next"] < len(plans[f]) and st["film"].samples_min >= 2:
                rel, _ = st["film"].relative_error()
                if 0 < rel <= threshold:
                    st["halted"] = True
                    for _ in range(len(plans[f]) - st["next"]):
                        progress.step(rendered=False)
        if st["next"] == len(plans[f]) or st["halted"]:
            film = st["film"]
            film.finish()
            samples = plans[f][st["next"] - 1][1]
            write_exr(out_dir / f"frame_{f:04d}.exr", film, info, samples)
            done[f] = (film, samples, st["rendered"])

    try:
        while queue or inflight:
            while queue and len(inflight) < width:
                f, i = queue.popleft()
                if state[f]["halted"] or f in done:
                    continue
                s0, s1 = plans[f][i]
                path = split_path(job_dir, f, manifest["frames"][str(f)], s0, s1)
                kept = load_split(path) if path.exists() else None
                if kept is not None:            # a finished task of an earlier run
                    state[f]["got"][i] = kept
                    progress.step(rendered=False)
                    advance(f)
                    continue
                fut = client.submit(task, frame_file(f), s0, s1, retries=retries, pure=False,
                                    key=f"kajiya-frame{f}-samples{s0}-{s1}-{time.time_ns()}")
                inflight[fut] = (f, i, path)
            if not inflight:
                continue
            finished, _ = wait(list(inflight), return_when="FIRST_COMPLETED")
            for fut in finished:
                f, i, path = inflight.pop(fut)
                s0, s1 = plans[f][i]
                try:
                    result = fut.result()
                except Exception as exc:
                    raise FarmError(f"frame {f} (samples {s0}-{s1}) failed on the farm: "
                                    f"{type(exc).__name__}: {exc}") from exc
                if state[f]["halted"]:
                    continue
                save_split(path, result)
                state[f]["got"][i] = result
                state[f]["rendered"] += 1
                rendered += 1
                progress.step()
                advance(f)
                if stop_after is not None and rendered >= stop_after:
                    raise KeyboardInterrupt
    finally:
        for fut in inflight:
            fut.cancel()
    return done


def warm_kernels():
    """Compile the kernels once here (or load them: a no-op on a warm cache) before a LocalCluster starts: its
    workers share this machine's kernel cache, and would otherwise each compile them at once (about 60 s)."""
    if os.environ.get("KAJIYA_BACKEND", "AUTO").upper() == "NUMPY":
        return
    from engine_core import kernels
    t0 = time.perf_counter()
    reason = kernels.warm()
    if reason is None and time.perf_counter() - t0 > 5.0:
        say(f"compiled the kernels in {time.perf_counter() - t0:.0f} s (first run on this machine only)")


def start_cluster(address=None, n_workers=None):
    """(client, cluster or None): a Client of the cluster at ``address``, or of a new LocalCluster here
    (processes, one single-threaded worker per core, listening on loopback only)."""
    from distributed import Client, LocalCluster
    if address:
        return Client(address), None
    n = n_workers or max(1, len(os.sched_getaffinity(0)))
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    return Client(cluster), cluster


def main(argv=None):
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("blend")
    ap.add_argument("out_dir")
    ap.add_argument("--frames", help="e.g. 1-250 or 1,5,9-12 (default: the scene's frame range)")
    ap.add_argument("--samples", type=int, help="samples per pixel (default: the scene's)")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--splits", type=int, default=4, help="sample ranges per frame (tasks per frame)")
    ap.add_argument("--scheduler", help="tcp://host:port of a running dask scheduler (default: a LocalCluster)")
    ap.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core)")
    ap.add_argument("--retries", type=int, default=2, help="times a failed task is tried again")
    args = ap.parse_args(argv)

    import render_files
    out_dir = pathlib.Path(args.out_dir).resolve()
    _, problem = render_files.preflight(args.blend, [out_dir / "frame.exr"], f"to {args.out_dir}")
    if problem:
        say(problem)
        return BAD_INPUT
    job_dir = out_dir / ".kajiya-farm"
    cmd = [sys.executable, str(HERE / "farm_blender.py"), "export", str(pathlib.Path(args.blend).resolve()),
           str(job_dir)]
    for flag in ("frames", "samples", "seed"):
        if getattr(args, flag) is not None:
            cmd += [f"--{flag}", str(getattr(args, flag))]
    if subprocess.run(cmd).returncode != 0:
        return BAD_INPUT                # farm_blender said which frame and why
    manifest = json.loads((job_dir / "manifest.json").read_text())
    if not args.scheduler:
        warm_kernels()
    client, cluster = start_cluster(args.scheduler, args.workers)
    try:
        say(f"dashboard: {client.dashboard_link}")
        say(f"{len(manifest['frames'])} frames x {args.splits} splits on "
            f"{sum(client.nthreads().values())} worker threads")
        t0 = time.perf_counter()
        done = run_job(manifest, job_dir, out_dir, client, args.splits, args.retries)
        pairs = []
        for f in sorted(done):
            pairs += [str(out_dir / f"frame_{f:04d}.exr"), str(out_dir / f"frame_{f:04d}.png")]
        if pairs and subprocess.run([sys.executable, str(HERE / "farm_blender.py"), "png",
                                     str(pathlib.Path(args.blend).resolve()), *pairs]).returncode != 0:
            say("the PNGs could not be written (the EXRs are)")
            return FAILED
        print(f"wrote {len(done)} frames to {out_dir} in {time.perf_counter() - t0:.1f} s", flush=True)
        return 0
    except FarmError as exc:
        say(str(exc))
        return FAILED
    except KeyboardInterrupt:
        say("interrupted; finished tasks are kept: run the same command again to resume")
        return CANCELLED
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


if __name__ == "__main__":
    sys.exit(main())
