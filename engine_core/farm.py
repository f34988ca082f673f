"""Farm rendering, the workers' side: a frame's scene as content-addressed files, one task's samples, the merge.

No bpy and no Blender: a worker needs numpy and embreex (numba when present). tools/farm.py (the driver) and
tools/farm_blender.py (the bpy export) use it; Dask is only the transport, imported by the driver.

    save_frame   the core Scene, Camera and RenderSettings of one frame -> two blobs named by their sha256: the
                 geometry (positions, triangles, normals, UVs, attributes, instances, placements) and the rest (materials,
                 lights, world, camera, settings, passes). A frame whose geometry did not change names the blob the
                 previous frame wrote: nothing is written or read again (workers cache loaded blobs by hash).
    render_split samples [s0, s1) of a frame on this worker -> a SplitResult of float64 sums per block of the
                 film's summation tree (render.render_samples; film.py says why that order is exact)
    merge        SplitResults in sample order -> the Film one machine would have made, bit for bit

Exact: K splits of s samples give the film of one render() of K s samples with the same seed, for Combined, every
pass and the batch sums Std Error reads, because each pixel's sums are added along one tree over the sample index
whatever the split (film.py); the merge adds the blocks in sample order.
"""
import dataclasses
import hashlib
import os
import pathlib
import pickle
import time
from dataclasses import dataclass, field

import numpy as np

from .film import Film  # noqa: F401  (the driver's merge target)
from .render import instanced, prepare, render_samples

GEOMETRY = ("positions", "triangles", "material_idx", "normals", "uvs", "attributes", "object_index", "instances",
            "placements")
_BLOBS = {}          # sha256 -> unpickled blob, this process's cache (a worker renders many splits of a frame)
_PREPARED = {}       # (geometry sha, rest sha) -> (PreparedScene, Camera, RenderSettings): the last frame only


@dataclass
class FrameFile:
    """Where one frame's scene is: two blob names in ``folder`` (``folder``/<sha>.pkl)."""
    frame: int
    folder: str
    geometry: str        # sha256 of the geometry blob
    rest: str            # sha256 of the materials/lights/camera/settings blob
    written: int = 0     # bytes this save wrote (0: both blobs were there already)


@dataclass
class SplitResult:
    """One task's sums: per block [a, b) of the summation tree its Film's arrays, and what it cost."""
    frame: int
    s0: int
    s1: int
    blocks: list                      # [(a, b, {field: array})], field in sum, sum_sq, count, batch_sum,
                                      # batch_count, pass:<name>
    seconds: dict = field(default_factory=dict)   # load, prepare, render (this worker's wall clock)
    paths: int = 0
    worker: str = ""                  # host:pid that ran it


def _unpickler(fh):
    """A pickle reader that maps the core's classes to this process's engine_core: the exporter runs the core as
    part of the extension package (kajiya.engine_core, bl_ext.<repo>.kajiya.engine_core), a worker as
    engine_core."""
    class CoreUnpickler(pickle.Unpickler):
        def find_class(self, module, name):
            at = module.find("engine_core")
            if at > 0 and module[at - 1] == ".":
                module = __package__ + module[at + len("engine_core"):]
            elif at == 0:
                module = __package__ + module[len("engine_core"):]
            return super().find_class(module, name)
    return CoreUnpickler(fh)


def _write_blob(folder, obj):
    """Pickle ``obj`` into ``folder``/<sha256>.pkl unless that file exists; returns (sha, bytes written)."""
    data = pickle.dumps(obj, protocol=5)
    sha = hashlib.sha256(data).hexdigest()
    path = pathlib.Path(folder) / f"{sha}.pkl"
    if path.exists():
        return sha, 0
    tmp = path.with_name(f"{sha}.tmp-{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return sha, len(data)


def save_frame(folder, frame, scene, camera, settings, passes=()):
    """Write one frame's core scene (``scene``: engine_core Scene) for the workers; returns a FrameFile.
    ``passes``: [(name, channel letters)] the frame's EXR gets besides Combined."""
    pathlib.Path(folder).mkdir(parents=True, exist_ok=True)
    geometry = {name: getattr(scene, name) for name in GEOMETRY}
    rest = {"scene": {f.name: getattr(scene, f.name) for f in dataclasses.fields(scene) if f.name not in GEOMETRY},
            "camera": camera, "settings": settings, "passes": list(passes)}
    g, g_bytes = _write_blob(folder, geometry)
    r, r_bytes = _write_blob(folder, rest)
    return FrameFile(frame, str(folder), g, r, g_bytes + r_bytes)


def _blob(folder, sha):
    if sha not in _BLOBS:
        if len(_BLOBS) > 8:
            _BLOBS.clear()
        with open(pathlib.Path(folder) / f"{sha}.pkl", "rb") as fh:
            _BLOBS[sha] = _unpickler(fh).load()
    return _BLOBS[sha]


def load_frame(frame_file):
    """(Scene, Camera, RenderSettings, passes) of a FrameFile."""
    from .scene import Scene
    geometry = _blob(frame_file.folder, frame_file.geometry)
    rest = _blob(frame_file.folder, frame_file.rest)
    return Scene(**geometry, **rest["scene"]), rest["camera"], rest["settings"], rest["passes"]


def render_split(frame_file, s0, s1, threads=1):
    """Render samples [s0, s1) of a frame here; a SplitResult. The prepared scene of the last frame is kept, so the
    next split of the same frame on this worker starts tracing at once."""
    t0 = time.perf_counter()
    key = (frame_file.geometry, frame_file.rest)
    if key not in _PREPARED:
        scene, camera, settings, _ = load_frame(frame_file)
        t1 = time.perf_counter()
        settings = dataclasses.replace(settings, threads=threads, workers="THREADS", time_limit=0.0)
        _PREPARED.clear()
        _PREPARED[key] = (prepare(scene, camera, settings.debug.prune, instanced(scene, settings)), camera,
                          settings)
    else:
        t1 = t0
    prepared, camera, settings = _PREPARED[key]
    t2 = time.perf_counter()
    blocks = []
    for a, b, film in render_samples(prepared, camera, settings, s0, s1):
        arrays = {"sum": film.sum, "sum_sq": film.sum_sq, "count": film.count, "batch_sum": film.batch_sum,
                  "batch_count": film.batch_count}
        arrays.update({"pass:" + n: v for n, v in film.passes.items()})
        blocks.append((a, b, arrays))
    t3 = time.perf_counter()
    return SplitResult(frame_file.frame, int(s0), int(s1), blocks,
                       {"load": t1 - t0, "prepare": t2 - t1, "render": t3 - t2},
                       paths=int(camera.width * camera.height * (s1 - s0)),
                       worker=f"{os.uname().nodename}:{os.getpid()}")


def add_split(film, result):
    """Add one SplitResult's blocks to ``film`` (a Film, its tree open): splits in sample order, each once."""
    for a, b, x in result.blocks:
        passes = {f[5:]: v for f, v in x.items() if f.startswith("pass:")}
        film.add_node(slice(None), (b - a).bit_length() - 1, x["sum"], x["sum_sq"], x["count"], passes or None,
                      x["batch_sum"], x["batch_count"])


def merge(width, height, batches, results):
    """The Film of SplitResults covering samples [0, n) in order (each once): render()'s film, bit for bit."""
    film = Film(width, height, batches=batches)
    for r in sorted(results, key=lambda r: r.s0):
        add_split(film, r)
    film.finish()
    return film


def split_plan(samples, splits):
    """[(s0, s1)] ``splits`` near-equal consecutive sample ranges covering [0, samples) (none empty)."""
    splits = max(1, min(int(splits), int(samples)))
    edges = [samples * i // splits for i in range(splits + 1)]
    return [(edges[i], edges[i + 1]) for i in range(splits)]
