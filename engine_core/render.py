"""The render loop: splits (pixel, sample) pairs into waves, traces them on a pool of workers (threads or
forked processes: workers.py), accumulates the film.

A wave (adaptive.Wave) is a set of pixels, each with its own run of consecutive sample indices, of about
``wave_size`` paths. Uniform sampling cuts waves from a range of pixels for one sample or (small images) a block of
samples over all pixels; adaptive sampling (adaptive.py) plans rounds of waves from the film's per-pixel error.
Waves are accumulated in submission order and a planner decides only at BARRIERs, once every earlier wave is in
the film, so the image is the same bit for bit whatever the thread count. Memory stays bounded: at most
``2 * threads`` waves are in flight.
"""
import contextlib
import dataclasses
import functools
import os
import threading
import time
from concurrent.futures import wait, FIRST_COMPLETED
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import adaptive, geometry, kernels, workers
from .accel import Accel
from .adaptive import BARRIER, Wave
from .camera import camera_rays, camera_sample, ray_cones
from .film import Film
from .bsdfs import principled
from .integrators.passes import PassRequest, bounce_pass_names
from .integrators import shading
from .integrators.path import STRATIFIED_DIMS, radiance
from .lights import mesh_emitters, selection
from .lights import world as world_light
from .lights.light_set import LightSet
from .sampling.sampler import Sampler


@dataclass(frozen=True)
class DebugSwitches:
    """What tests and debugging switch, kept out of the settings an artist sets (RenderSettings.debug)."""
    strategy: str = "MIS"      # MIS; LIGHT = light sampling alone (strategy-agreement tests); BSDF = use_nee False
    prune: bool = True         # run only the stages the scene needs (False: every stage; the same image: a test)
    nan: bool = False          # raise NonFiniteSample at the first non-finite sample (pixel and sample ids)
    instancing: bool = True    # placed copies as Embree instances where the compiled kernels trace (False: always
                               #   written out as triangles; the reference the instanced render is tested against)


@dataclass
class RenderSettings:
    samples: int = 64          # samples per pixel
    max_bounces: int = 12      # Cycles' meaning: paths of up to max_bounces + 1 reflections
    use_nee: bool = True       # next-event estimation with MIS (False: BSDF sampling only)
    rr_depth: int = 3          # reflections before Russian roulette may end a path
    estimator: str = "PATH"    # PATH (Kajiya), DIRECT (terms i <= 1) or WHITTED (delta chains + direct light)
    stratified: bool = True    # Owen-scrambled Sobol for the leading dimensions; False: independent hashing
    light_samples: int = 1     # shadow rays per vertex
    aovs: tuple = ()           # first-hit passes to compute (names in integrators/passes.py AOV_CHANNELS)
    bounce_passes: int = 0     # Neumann-term passes (Bounce 0 .. Bounce k-1+), 0 = none
    error_batches: int = 1     # independent sample batches per pixel (B > 1: an honest Std Error, see Film)
    transparent: bool = False  # transparent film: the world seen directly goes to alpha 0 (an "Alpha" film pass)
    noise_threshold: float = 0.0  # stop once the image's relative RMS error (calibrated Std Error) is below this
    clamp_direct: float = 0.0  # Cycles' sample_clamp_direct: max channel of a direct-light contribution (0 = off)
    clamp_indirect: float = 0.0  # Cycles' sample_clamp_indirect (0 = off)
    pilot_samples: int = 4     # spp after which the time to reach noise_threshold is predicted
    use_adaptive: bool = False  # adaptive sampling (adaptive.py): ``samples`` becomes the per-pixel cap
    adaptive_threshold: float = 0.01  # per-pixel relative standard error (3x3 window) a pixel stops at
    adaptive_min_samples: int = 0     # pilot spp (rounded up to a power of two, >= 4); 0 = about sqrt(samples)
    adaptive_radius: int = 1   # half width of the window the error is measured over (0 = the pixel alone)
    seed: int = 0
    time_limit: float = 0.0    # seconds, 0 = none; the first sample of every pixel is rendered whatever it is
    threads: int = 2           # workers tracing waves at once
    workers: str = "AUTO"      # THREADS, PROCESSES (forked, Linux) or AUTO (processes on Linux): workers.py
    wave_size: int = 1 << 16   # paths per wave
    backend: str = "AUTO"      # AUTO (compiled kernels when numba loads; $KAJIYA_BACKEND overrides it), COMPILED (an
                               #   error if numba does not load) or NUMPY: kernels/
    debug: DebugSwitches = field(default_factory=DebugSwitches)


@dataclass
class RenderStats:
    samples_done: int = 0      # samples every pixel has
    paths: int = 0             # camera paths traced
    seconds: float = 0.0
    cancelled: bool = False
    triangles_dropped: int = 0  # degenerate, non-finite or far triangles left out of the BVH
    triangles_nonfinite: int = 0  # of those: a vertex NaN, inf or beyond float32's range
    triangles_far: int = 0     # of those: over accel.FAR_ABSOLUTE across, beyond float32 intersection
    triangles_outliers: int = 0  # kept, but over accel.OUTLIER_RATIO times the scene: left out of its bounds
    far_extent: float = 0.0    # the largest far or outlier triangle's size, m
    scene_extent: float = 0.0  # the scene's robust size it was judged against, m
    rays: int = 0              # Embree queries (closest hit + shadow)
    nan_samples: int = 0       # non-finite samples dropped by the NaN firewall
    relative_error: float = 0.0   # last relative RMS error estimate (when measured: noise_threshold or batches > 1)
    predicted_seconds: float = 0.0  # after the pilot: time to reach noise_threshold (error ~ 1 / sqrt(spp))
    predicted_samples: int = 0  # after the pilot: spp to reach noise_threshold
    converged: bool = False    # stopped because noise_threshold was reached
    bad_rays: int = 0          # non-finite rays kept from Embree (treated as misses / unoccluded)
    embree_seconds: float = 0.0  # thread-seconds inside Embree's run()
    rays_per_query: float = 0.0  # closest-hit rays per Embree call: how full the waves stay (this process's calls)
    samples_mean: float = 0.0  # mean samples per pixel (differs from samples_done under adaptive sampling)
    samples_max: int = 0       # most samples any pixel has
    adaptive_rounds: int = 0   # adaptive decisions taken after the pilot
    adaptive_active: int = 0   # pixels still above the threshold and below the cap at the last decision
    adaptive_capped: int = 0   # pixels above the threshold that reached the cap (``samples``)
    pixels: int = 0            # pixels in the film
    adaptive_converged: bool = False  # adaptive sampling ended because every pixel met its threshold
    backend: str = ""          # the backend that rendered: COMPILED or NUMPY (kernels/)
    backend_note: str = ""     # why it is not the compiled one ("compiled kernels unavailable: <reason>"), or ""


@dataclass
class PreparedScene:
    """A Scene prepared for tracing (``prepare``): the accelerator, the light table and the per-triangle and
    per-material arrays, every position in the accelerator's frame. The integrator's stages read it as ``scene``."""
    accel: object                # accel.Accel
    lights: object               # lights.selection.LightTable (emissive triangles, Blender lights, world)
    material_idx: np.ndarray     # (T,) int64 material row per scene triangle
    materials: object            # scene.Materials (lobe weights and parameters per row)
    active_lobes: tuple          # lobe kinds any used material has (principled.active_lobes): the others are pruned
    corner_normals: np.ndarray = None  # (T', 3, 3) per accelerator primitive, or None (flat shading)
    object_index: np.ndarray = None    # (T,) object pass index per scene triangle, or None
    uvs: np.ndarray = None             # (T, 3, 2) UV per scene triangle corner, or None
    attributes: dict = None            # name -> (T, 3, k) per-corner attributes the shader programs read
    instances: object = None           # scene.Instances the shader programs read (object space, Object Info)
    camera: object = None              # scene.Camera, for Texture Coordinate > Camera and Window
    kernels: object = None             # kernels.path.Packed: the compiled backend's arrays (None: the NumPy core)

    @property
    def emission(self):
        return self.materials.emission

    @cached_property
    def lambertian(self):
        """(M,) bool: materials whose only lobe is Lambert's (shading.lambertian_materials), computed once."""
        return shading.lambertian_materials(self.materials)

    @property
    def world(self):
        return self.lights.world

    @cached_property
    def uses_footprint(self):
        """Whether a shader program reads the rays' footprints (a Bump node): only then are ray cones traced."""
        return any(p is not None and "bump" in p.all_ops for p in self.materials.programs or [])

    @cached_property
    def uses_light_path(self):
        """Whether a shader program reads the rays' kind and depth (a Light Path node): only then are they kept."""
        programs = self.materials.programs or []
        return any(p is not None and "input.light_path" in p.all_ops for p in programs)

    @cached_property
    def textured(self):
        """(M,) bool: materials with a shader program (per-hit values), computed once."""
        return self.materials.textured


def prepare(scene, camera, prune=True, instanced=False):
    """Build the accelerator (camera-relative) and the arrays the estimator reads. ``instanced``: keep the scene's
    placed copies as Embree instances (only the compiled kernels trace those: render() asks where they will run),
    but for emissive prototypes, which the light table samples as world-space triangles; otherwise every copy is
    written out (placement.place)."""
    if scene.placements is not None:
        scene = scene.flattened(_emissive_prototypes(scene) if instanced else None)
    accel = Accel(scene.positions, scene.triangles, origin=camera.position, placements=scene.placements)
    emitters = mesh_emitters.build(accel, scene.material_idx, scene.materials.emission, scene, camera)
    normals = None
    if scene.normals is not None:    # per accelerator primitive (no copy when none was dropped)
        normals = geometry.shading_normals(accel, scene.normals if len(accel.tri_idx) == len(scene.triangles)
                                           else scene.normals[accel.tri_idx])
    world = scene.world if scene.world is not None else world_light.build_world(scene.world_radiance)
    lights = scene.lights if scene.lights is not None else LightSet.empty()
    lights = dataclasses.replace(lights, position=lights.position - accel.origin)   # world -> the BVH's frame
    table = selection.build(emitters, lights, world, scene_radius=_scene_radius(accel))
    used = scene.used_materials()
    accel.finish()                   # the BVH, built meanwhile: before any worker traces (or forks)
    return PreparedScene(accel=accel, lights=table, material_idx=scene.material_idx, materials=scene.materials,
                     active_lobes=principled.active_lobes(scene.materials, used, prune),
                     corner_normals=normals, object_index=scene.object_index, uvs=scene.uvs,
                     attributes=scene.attributes, instances=scene.instances, camera=camera)


def _emissive_prototypes(scene):
    """(P,) bool: prototypes with an emissive material (constant or textured emission)."""
    emissive = scene.materials.emissive
    return np.array([bool(emissive[p.material_idx].any()) for p in scene.placements.prototypes], bool)


def _scene_radius(accel):
    """Radius of a sphere about the bounding box's centre holding every valid triangle but the outliers (at least
    1e-6 m; accel.OUTLIER_RATIO); float32 arithmetic on the accelerator's float32 vertices (one pass; the light
    selection needs no more precision). Only the light selection uses it: any radius keeps the estimate unbiased."""
    if accel.in_bounds.all():        # the vertices the primitives use, once each (the same min, max and radius)
        used = np.zeros(len(accel.positions), bool)
        used[accel.prim_corners.reshape(-1)] = True
        v = accel.positions if used.all() else accel.positions[used]
    else:
        v = accel.vertices[accel.in_bounds].reshape(-1, 3)
    placed = accel.instanced is not None and len(accel.instanced.proto) > 0
    if len(v) == 0 and not placed:
        return 1.0
    if len(v):
        lo = np.array([v[:, k].min() for k in range(3)])    # per column: the values of min(axis=0), faster
        hi = np.array([v[:, k].max() for k in range(3)])
    if placed:                       # the placed copies: a box around each moved box, its corners as points
        c_lo, c_hi = accel.instanced.bounds()
        lo, hi = (c_lo, c_hi) if len(v) == 0 else (np.minimum(lo, c_lo), np.maximum(hi, c_hi))
        v = np.concatenate([v, np.array([[(c_lo, c_hi)[i >> k & 1][k] for k in range(3)] for i in range(8)],
                                        np.float32)])
    center = (0.5 * (lo.astype(np.float64) + hi)).astype(np.float32)
    offset = v - center
    return max(float(np.sqrt(np.max(np.einsum("ij,ij->i", offset, offset)))), 1e-6)


def waves(n_pixels, n_samples, wave_size, max_samples_per_wave=None, first_sample=0, single_first=False):
    """Yield Waves covering samples [first_sample, n_samples) of every pixel once, sample-major: a range of pixels
    for one sample, or (small images) a block of samples over all pixels. A block is an aligned power-of-two run
    of sample indices (tree_blocks): one node of the film's summation tree (film.py), its sum the same whatever
    else the wave holds. ``single_first``: the first block of a small image is the first sample alone (a time
    limit waits for every pixel's first sample, and no longer)."""
    def block(p0, p1, s0, s1):
        n = p1 - p0
        return Wave(np.arange(p0, p1, dtype=np.int64), np.full(n, s0, np.int64), np.full(n, s1 - s0, np.int64))
    if n_pixels >= wave_size:
        for s in range(first_sample, n_samples):
            for p in range(0, n_pixels, wave_size):
                yield block(p, min(p + wave_size, n_pixels), s, s + 1)
    else:
        per = max(1, wave_size // max(n_pixels, 1))
        if max_samples_per_wave:
            per = min(per, max_samples_per_wave)
        first_end = min(first_sample + 1, n_samples) if single_first else first_sample
        for s0, s1 in tree_blocks(first_sample, first_end) + tree_blocks(first_end, n_samples,
                                                                          1 << (per.bit_length() - 1)):
            yield block(0, n_pixels, s0, s1)


def tree_blocks(s0, s1, largest=None):
    """[(a, b), ...] the maximal aligned power-of-two runs [a, b) (a a multiple of b - a) that cover [s0, s1) in
    order, each at most ``largest`` long (a power of two; None: no limit): the nodes of the summation tree."""
    out = []
    s = int(s0)
    while s < s1:
        size = s & -s if s else 1 << (int(s1).bit_length())
        while size > s1 - s or (largest is not None and size > largest):
            size >>= 1
        out.append((s, s + size))
        s += size
    return out


REFILL_WAVES = 4     # a compiled wave holds this many times RenderSettings.wave_size paths (its live slots)
MIN_WAVES = 8        # waves a render is cut into at least (small images: fewer samples per wave), for the workers
MIN_WAVE_PATHS = 1024


class NonFiniteSample(FloatingPointError):
    """Raised by the NaN firewall in debug mode (RenderSettings.debug.nan) at the first non-finite sample."""


def trace_wave(prepared, camera, settings, wave, stop=None):
    """Trace the samples of ``wave`` (adaptive.Wave: a run of consecutive sample indices per pixel).

    Returns a WaveResult of per-pixel sums in the order of wave.pixels: L and L² (float64), valid sample counts,
    other passes, batch sums and counts. A pixel's run is summed in sample order, whatever else the wave holds.
    The NaN firewall: a sample whose radiance is not finite is dropped (its pixel does not count it) and counted.
    The compiled backend's per-path arrays live in a workspace held for the wave (kernels/path.workspace).
    """
    began = time.perf_counter()
    if prepared.kernels is None:
        result = _trace_wave(prepared, camera, settings, wave, stop, None)
    else:
        compiled, _ = kernels.load()
        with compiled.workspace():
            result = _trace_wave(prepared, camera, settings, wave, stop, compiled)
    result.seconds = time.perf_counter() - began
    return result


def _trace_wave(prepared, camera, settings, wave, stop, compiled):
    """trace_wave's work; ``compiled`` the loaded kernels/path module for the compiled backend, else None."""
    n_pix = len(wave.pixels)
    start = np.cumsum(wave.count) - wave.count                          # (n_pix,) row of each run's first path
    sampler = Sampler(stratified=settings.stratified, stratified_dims=STRATIFIED_DIMS,
                      batches=settings.error_batches)
    request = _pass_request(settings, camera, prepared.accel.origin)
    started = None
    if compiled is not None:                         # the compiled backend (kernels/): its own keys and camera rows
        pixel, sample = compiled.wave_rows(wave)     # the same rows as below, in memory reused wave after wave
        acc, started, inside = compiled.trace(prepared, camera, settings, pixel, sample, sampler, request, stop)
        if started.all():
            started = None
        else:                                        # a stop request ended the refills: those rows never ran
            _drop_rows(acc, ~started)
    else:
        pixel = np.repeat(wave.pixels, wave.count)
        sample = (np.repeat(wave.first - start, wave.count) + np.arange(int(wave.count.sum()))).astype(np.uint64)
        keys = sampler.keys(settings.seed, pixel, sample)
        u_camera = camera_sample(sampler, keys, camera)
        o, d, t_max, inside = camera_rays(camera, pixel, u_camera, prepared.accel.origin)
        cones = ray_cones(camera, pixel, u_camera) if prepared.uses_footprint else None
        acc = radiance(prepared, o, d, t_max, keys, settings, request, cones, sampler)
    if inside is not None and not inside.all():      # outside a fisheye's image circle: black and opaque (Cycles)
        _drop_rows(acc, ~inside)
        acc.alpha[~inside] = 1.0
    finite = np.all(np.isfinite(acc.L), axis=1)
    n_bad = int(np.count_nonzero(~finite))
    if n_bad:
        if settings.debug.nan:
            first = int(np.flatnonzero(~finite)[0])
            raise NonFiniteSample(f"non-finite radiance {acc.L[first]} at pixel {int(pixel[first])}, "
                                  f"sample {int(sample[first])}")
        _drop_rows(acc, ~finite)
    counted = finite if started is None else finite & started      # the samples each pixel now has

    run = _tree_run(wave)
    compiled_sums = compiled.run_sums if compiled is not None and run else None

    def per_pixel(x, square=False):                                      # (N, C) -> (n_pix, C) run sums
        """The run sums of x (or x * x), new arrays: the compiled backend's Accumulator is reused by the next
        wave."""
        if compiled_sums is not None and x.dtype == np.float64 and x.ndim == 2 and x.flags.c_contiguous:
            return compiled_sums(x, run, square)     # the same additions in one compiled pass (kernels/sums.py)
        if square:
            x = x * x
        if run:                       # one node of the film's tree: the pairwise sum of its halves (film.py)
            node = _pairwise(x.reshape((n_pix, run) + x.shape[1:]))
            return np.array(node) if run == 1 else node          # a run of one is a view of x itself
        return np.add.reduceat(x, start, axis=0)
    passes = {name: per_pixel(value) for name, value in acc.aov.items()}
    if request.bounces:
        terms = per_pixel(acc.terms.reshape(len(acc.terms), -1)).reshape(n_pix, request.bounces, 3)
        for i, name in enumerate(bounce_pass_names(request.bounces)):
            passes[name] = terms[:, i]
    if request.transparent:
        passes["Alpha"] = per_pixel(acc.alpha[:, None])
    L_sum = per_pixel(acc.L)
    if run:
        count = np.count_nonzero(counted.reshape(n_pix, run), axis=1).astype(np.int64)
    else:
        count = np.add.reduceat(counted.astype(np.int64), start)
    b = max(1, settings.error_batches)
    if b == 1:                        # one batch: its sums are the pixel's (the same additions in the same order)
        batch_sum, batch_count = L_sum[:, None], count[:, None]
    else:
        batch_sum, batch_count = _batch_sums(acc.L, counted, sample, wave, b, per_pixel if run else None)
    return WaveResult(L_sum, per_pixel(acc.L, square=True), count, passes or None, batch_sum, batch_count, n_bad,
                      paths=len(pixel) if started is None else int(np.count_nonzero(started)))


def _batch_sums(L, counted, sample, wave, b, tree_sum):
    """(batch_sum (n_pix, B, 3), batch_count (n_pix, B)) of a wave's samples, sample s in batch s mod B: along the
    film's tree (``tree_sum``: L in its batch's column, 0 elsewhere) or, for adaptive rounds, in sample order."""
    n_pix = len(wave.pixels)
    in_batch = (sample % np.uint64(b)).astype(np.int64)
    slot = np.repeat(np.arange(n_pix), wave.count) * b + in_batch                          # s in s mod B
    if tree_sum is not None:
        one_hot = np.zeros((len(L), b, 3))
        one_hot[np.arange(len(L)), in_batch] = L
        batch_sum = tree_sum(one_hot.reshape(len(L), 3 * b)).reshape(n_pix, b, 3)
    else:
        batch_sum = np.stack([np.bincount(slot, L[:, c], n_pix * b) for c in range(3)], axis=1)
        batch_sum = batch_sum.reshape(n_pix, b, 3)
    return batch_sum, np.bincount(slot, counted, n_pix * b).astype(np.int64).reshape(n_pix, b)


def _tree_run(wave):
    """The run length when ``wave`` is one node of the film's summation tree (every pixel the same aligned
    power-of-two run of samples: uniform sampling's waves), else 0 (adaptive rounds: sums in sample order)."""
    if not len(wave.count):
        return 0
    n, first = int(wave.count[0]), int(wave.first[0])
    if n & (n - 1) or first % n or np.any(wave.count != n) or np.any(wave.first != first):
        return 0
    return n


def _pairwise(x):
    """(n_pix, 2^k, ...) -> (n_pix, ...): each pixel's run summed as the sum of its two halves, recursively."""
    while x.shape[1] > 1:
        x = x[:, 0::2] + x[:, 1::2]
    return x[:, 0]


@dataclass
class WaveResult:
    L_sum: np.ndarray        # (n_pix, 3) sum of L over the wave's valid samples
    L_sq_sum: np.ndarray     # (n_pix, 3) sum of L^2
    count: np.ndarray        # (n_pix,) valid samples per pixel
    passes: dict             # name -> (n_pix, C) sums, or None
    batch_sum: np.ndarray    # (n_pix, B, 3)
    batch_count: np.ndarray  # (n_pix, B)
    n_bad: int               # non-finite samples dropped
    counters: tuple = None   # (rays, Embree seconds, bad rays) of a forked worker for this wave (workers.py)
    paths: int = 0           # camera paths traced (fewer than the wave's when a stop request cut it short)
    seconds: float = 0.0     # wall seconds the wave took in its worker


def _drop_rows(acc, bad):
    """Zero every output of the paths in ``bad``: they reach neither the film nor any pass."""
    acc.L[bad] = 0.0
    if acc.terms is not None:
        acc.terms[bad] = 0.0
    for value in acc.aov.values():
        value[bad] = 0.0
    acc.alpha[bad] = 0.0


def _pass_request(settings, camera, origin):
    m = np.asarray(camera.world_from_camera, np.float64)
    return PassRequest(aovs=tuple(settings.aovs), bounces=int(settings.bounce_passes),
                       eye=m[:3, 3] - np.asarray(origin, np.float64), forward=-m[:3, 2] / np.linalg.norm(m[:3, 2]),
                       transparent=bool(settings.transparent))


def _check_noise(film, stats, settings, elapsed):
    """Measure the relative error; after the pilot predict the spp and time to reach the target (error ~ n^-1/2).
    Returns True when the target is met."""
    rel, _ = film.relative_error()
    stats.relative_error = rel
    n = film.samples_min
    if n >= settings.pilot_samples and stats.predicted_samples == 0 and rel > 0:
        stats.predicted_samples = int(np.ceil(n * (rel / settings.noise_threshold) ** 2))
        stats.predicted_seconds = elapsed * stats.predicted_samples / n
    return 0 < rel <= settings.noise_threshold


def render(scene, camera, settings, should_stop=None, on_progress=None, progress_interval=1.0):
    """Render ``scene`` through ``camera``; returns (Film, RenderStats).

    should_stop(): polled about every 0.1 s; when it returns True the render returns within one wave, with each
    pixel normalised by its own sample count. on_progress(film, fraction, stats): called from this thread about
    every ``progress_interval`` seconds, as soon as the first wave is in the film, and once at the end. With ``noise_threshold`` the render also stops once
    the film's relative error is below it, and stats carries the pilot's prediction of the time that takes.
    With ``use_adaptive`` each pixel stops at ``adaptive_threshold`` or at ``samples`` (adaptive.py). A
    ``time_limit`` stops the render once it has passed and every pixel has its first sample: a limit shorter than
    one pass of samples renders one pass, never a partly black image.
    """
    start = time.perf_counter()
    settings = normalized(settings)
    prepared = prepare(scene, camera, settings.debug.prune, instanced(scene, settings))
    backend, note = _backend(prepared, settings)
    return _render_prepared(prepared, camera, settings, backend, note, start, should_stop, on_progress,
                            progress_interval)


def normalized(settings):
    """The settings a render runs with: a halting rule needs an honest error, so two independently scrambled
    batches (see Film.std_error) when noise_threshold or adaptive sampling is on."""
    if (settings.noise_threshold > 0 or settings.use_adaptive) and settings.error_batches < 2:
        settings = dataclasses.replace(settings, error_batches=2)
    return settings


def render_samples(prepared, camera, settings, s0, s1):
    """Samples [s0, s1) of every pixel (uniform sampling), for a farm (engine_core/farm.py): a list of
    (a, b, Film), one Film per maximal aligned block [a, b) of the film's summation tree (render.tree_blocks), each
    holding that block's sums alone. Added to a Film in sample order with Film.add_node they give, bit for bit, the
    film of render() over every sample (film.py). ``settings`` as given to render() for the whole frame: no halting
    or time limit applies inside the range (the farm halts between ranges)."""
    if settings.use_adaptive:
        raise ValueError("render_samples: adaptive sampling plans every pixel's samples from the whole film")
    settings = dataclasses.replace(normalized(settings), noise_threshold=0.0, time_limit=0.0)
    backend, note = _backend(prepared, settings)
    out = []
    for a, b in tree_blocks(s0, s1):
        film, _ = _render_prepared(prepared, camera, settings, backend, note, time.perf_counter(),
                                   sample_range=(a, b))
        out.append((a, b, film))
    return out


def _render_prepared(prepared, camera, settings, backend, note, start, should_stop=None, on_progress=None,
                     progress_interval=1.0, sample_range=None):
    """render()'s loop over a prepared scene; ``sample_range`` (a, b): only those samples (render_samples)."""
    film = Film(camera.width, camera.height, batches=settings.error_batches)
    accel = prepared.accel
    stats = RenderStats(triangles_dropped=accel.n_dropped, triangles_nonfinite=accel.n_nonfinite,
                        triangles_far=accel.n_far, triangles_outliers=accel.n_outliers,
                        far_extent=accel.far_extent, scene_extent=accel.scene_extent,
                        pixels=camera.width * camera.height, backend=backend, backend_note=note or "")
    work, planner = _plan(film, settings, _wave_paths(settings, camera, backend), sample_range)
    halt = threading.Event()         # set when the render stops: compiled waves stop refilling
    last_report, shown_any = start, False
    checked = None                   # (samples_min, adaptive round) at the last noise check
    pending = []                     # futures in submission order
    forked = [0, 0.0, 0]             # Embree counters reported by forked workers
    kind = "THREADS" if backend == "COMPILED" else settings.workers      # nogil kernels: threads scale
    deadline = start + settings.time_limit if settings.time_limit > 0 else float("inf")
    # The time limit leaves no pixel black: it applies once every pixel's first sample is in the film (the
    # opening waves, which hold them, have all landed), as Cycles checks its limit only after a pass of samples
    opening = _Opening(sample_range[0] if sample_range else 0)

    def stopped():                   # polled by compiled waves before each refill: the limit, or the loop's halt
        return halt.is_set() or (time.perf_counter() >= deadline and opening.done.is_set())
    # NumPy waves cannot stop early (their camera paths all start at once): one after the opening waves starts only
    # if it is due to end by the deadline, given the longest wave so far and the waves ahead of it
    whole_waves = backend != "COMPILED" and deadline < float("inf")
    wave_seconds = 0.0
    held = None                      # the wave that ended the opening, drawn but held back by the deadline
    with _idle_trimmed(backend), workers.Pool(kind, max(1, settings.threads),
                                              functools.partial(trace_wave, stop=stopped), prepared, camera,
                                              settings) as pool:
        exhausted = at_barrier = False
        while True:
            stop = should_stop is not None and should_stop()
            out_of_time = (settings.time_limit > 0 and time.perf_counter() - start >= settings.time_limit
                           and opening.done.is_set())
            state = (film.samples_min, planner.rounds if planner else 0)
            if settings.noise_threshold > 0 and state != checked and film.samples_min >= 2:
                checked = state
                stats.converged = _check_noise(film, stats, settings, time.perf_counter() - start) or stats.converged
            if stop or out_of_time or stats.converged:
                stats.cancelled = bool(stop)
                halt.set()
                for f, _ in pending:
                    f.cancel()
                pending = [(f, w) for f, w in pending if not f.cancelled()]
                exhausted, held = True, None
            while not exhausted and not at_barrier and len(pending) < 2 * max(1, settings.threads):
                if (whole_waves and held is None and opening.past
                        and not _ends_in_time(len(pending), settings.threads, wave_seconds, deadline)):
                    break                    # decided before drawing: an adaptive round is planned only to run
                w = next(work, None) if held is None else held
                if w is None or w is BARRIER:
                    exhausted, at_barrier, held = w is None, w is BARRIER, None
                    opening.drawn_past(w)
                    break
                opens = opening.drawn(w)
                if whole_waves and not opens and not _ends_in_time(len(pending), settings.threads, wave_seconds,
                                                                   deadline):
                    held = w
                    break
                held = None
                pending.append((pool.submit(w), w))
            if not pending:
                if at_barrier:               # the film now holds every wave so far: the planner may decide
                    at_barrier = False
                    continue
                break
            wait([pending[0][0]], timeout=0.1, return_when=FIRST_COMPLETED)
            while pending and pending[0][0].done():   # accumulate strictly in submission order
                f, w = pending.pop(0)
                r = f.result()
                opening.landed(w)
                if planner is None:      # uniform: along the summation tree (film.py), any split gives the same
                    film.add_node(_as_slice(w.pixels), int(w.count[0]).bit_length() - 1, r.L_sum, r.L_sq_sum,
                                  r.count, r.passes, r.batch_sum, r.batch_count)
                else:
                    film.add(w.pixels, r.L_sum, r.L_sq_sum, r.count, r.passes, r.batch_sum, r.batch_count)
                stats.paths += r.paths
                stats.nan_samples += r.n_bad
                wave_seconds = max(wave_seconds, r.seconds)
                if r.counters is not None:
                    forked = [a + b for a, b in zip(forked, r.counters)]
            now = time.perf_counter()
            first_pixels = stats.paths > 0 and not shown_any      # the first wave is shown as soon as it lands
            if on_progress is not None and (first_pixels or now - last_report >= progress_interval):
                last_report, shown_any = now, True
                _fill_sample_stats(stats, film, planner)
                on_progress(film, _fraction(stats, settings, planner), stats)
    film.finish()
    _fill_sample_stats(stats, film, planner)
    if film.batches > 1 and film.samples_min >= film.batches:
        stats.relative_error = film.relative_error()[0]
    stats.rays, stats.embree_seconds = prepared.accel.rays + forked[0], prepared.accel.seconds + forked[1]
    stats.bad_rays = prepared.accel.bad_rays + forked[2]
    stats.rays_per_query = prepared.accel.hit_rays / max(prepared.accel.hit_queries, 1)
    stats.seconds = time.perf_counter() - start
    if on_progress is not None:
        on_progress(film, _fraction(stats, settings, planner), stats)
    return film, stats


class _Opening:
    """The render's opening waves, those holding some pixel's first sample (sample index ``first``): ``done`` is
    set once every one of them has landed in the film, so that no pixel is still without a sample. Waves are drawn
    sample-major (waves(), the adaptive planner's pilot before its first barrier), so the opening waves come first
    and end at the first wave that opens no pixel, at a barrier, or at the end of the work."""

    def __init__(self, first):
        self.first, self.in_flight, self.past = first, set(), False
        self.done = threading.Event()

    def drawn(self, wave):
        """Note ``wave``, about to be submitted; returns whether it opens a pixel."""
        opens = not self.past and bool(np.any(wave.first == self.first))
        if opens:
            self.in_flight.add(id(wave))
        else:
            self.drawn_past(wave)
        return opens

    def drawn_past(self, _wave):
        """No opening wave comes after this one: a wave that opens no pixel, a barrier, or None (no more work)."""
        self.past = True
        self._check()

    def landed(self, wave):
        """``wave`` is in the film."""
        self.in_flight.discard(id(wave))
        self._check()

    def _check(self):
        if self.past and not self.in_flight:
            self.done.set()


def _wave_paths(settings, camera, backend):
    """Paths per wave: wave_size (compiled: REFILL_WAVES times it, its slots refilled from the rest: kernels/path.py),
    but small enough that a render has MIN_WAVES waves to share among its workers. Not the thread count: the
    waves, and so the image bit for bit, are the same on any number of threads."""
    target = settings.wave_size * (REFILL_WAVES if backend == "COMPILED" else 1)
    total = camera.width * camera.height * max(settings.samples, 1)
    return max(min(target, -(-total // MIN_WAVES)), MIN_WAVE_PATHS)


def _requested(settings):
    """The backend asked for: the setting, or for AUTO $KAJIYA_BACKEND (a studio's or the test suite's choice for
    every render of the process)."""
    if settings.backend == "AUTO":
        return os.environ.get("KAJIYA_BACKEND", "AUTO").upper()
    return settings.backend


def instanced(scene, settings):
    """Whether the scene's placed copies stay Embree instances: the render runs on the compiled kernels, and they
    trace this scene's rays themselves (kernels/path.can_instance)."""
    if scene.placements is None or not settings.debug.instancing:
        return False
    backend, _ = kernels.resolve(_requested(settings))
    return backend == "COMPILED" and kernels.load()[0].can_instance(scene, settings.debug.prune)


def _backend(prepared, settings):
    """(backend, note): COMPILED with the kernels' arrays packed into ``prepared``, or NUMPY and why (kernels/).
    A scene feature the compiled stages do not model renders on the NumPy core, whatever was asked."""
    requested = _requested(settings)
    backend, note = kernels.resolve(requested)
    if backend == "COMPILED":
        compiled, _ = kernels.load()
        missing = compiled.unsupported(prepared, settings)
        if missing:
            kernels.RENDERS["NUMPY"] += 1
            return "NUMPY", f"compiled kernels do not cover {missing}; rendering with the NumPy core"
        prepared.kernels = compiled.pack(prepared)
        kernels.RENDERS["COMPILED"] += 1
        return backend, None
    if requested == "NUMPY":
        kernels.RENDERS["NUMPY chosen"] += 1
        return backend, None
    kernels.RENDERS["NUMPY"] += 1
    return backend, f"compiled kernels unavailable: {note}; rendering with the NumPy core"


def _as_slice(pixels):
    """A wave's pixel indices as a slice when they are one contiguous run (uniform waves): cheaper to index."""
    if len(pixels) and int(pixels[-1]) - int(pixels[0]) == len(pixels) - 1:
        return slice(int(pixels[0]), int(pixels[-1]) + 1)
    return pixels


def _plan(film, settings, wave_size, sample_range=None):
    """(generator of Waves and BARRIERs, adaptive.Planner or None): uniform sampling, or adaptive rounds."""
    n_pixels = film.width * film.height
    # a halting rule looks at the film after every couple of samples, so small images get thin waves
    thin = 2 if settings.noise_threshold > 0 else None
    single_first = settings.time_limit > 0          # the limit waits for the first pass: one sample, no more
    if not settings.use_adaptive:
        first, end = sample_range or (0, settings.samples)
        return waves(n_pixels, end, wave_size, thin, first_sample=first, single_first=single_first), None
    planner = adaptive.Planner(film, settings.samples, settings.adaptive_threshold, settings.adaptive_min_samples,
                               settings.adaptive_radius, wave_size)
    return planner.waves(waves(n_pixels, planner.n0, wave_size, thin, single_first=single_first)), planner


@contextlib.contextmanager
def _idle_trimmed(backend):
    """Trim the compiled backend's idle workspaces (kernels/path.trim_idle) when the render's pool has finished,
    however it ends (a raised NonFiniteSample too)."""
    try:
        yield
    finally:
        if backend == "COMPILED":
            kernels.load()[0].trim_idle()


def _ends_in_time(n_pending, threads, wave_seconds, deadline):
    """Whether a wave submitted now behind ``n_pending`` others, on ``threads`` workers, ends by ``deadline`` if
    each takes ``wave_seconds`` (0: none has ended yet, so no estimate: it starts if the deadline has not passed).
    Pessimistic: the waves running now are taken to have just begun."""
    if wave_seconds <= 0.0:
        return time.perf_counter() < deadline
    rounds = n_pending // max(1, threads) + 1
    return time.perf_counter() + rounds * wave_seconds <= deadline


def _fraction(stats, settings, planner):
    if planner is not None:
        return planner.fraction
    return stats.paths / max(stats.pixels * settings.samples, 1)


def _fill_sample_stats(stats, film, planner):
    stats.samples_done = film.samples_min
    stats.samples_mean = float(film.count.mean()) if len(film.count) else 0.0
    stats.samples_max = int(film.count.max()) if len(film.count) else 0
    if planner is not None:
        stats.adaptive_rounds, stats.adaptive_active = planner.rounds, planner.active
        stats.adaptive_capped = planner.capped
        stats.adaptive_converged = planner.converged
