"""The compiled backend's wave loop: Embree queries between the compiled stages (stages.py), with path regeneration.

A wave here is a run of camera paths (rows of the Accumulator, as the NumPy core's) larger than the paths traced
at once: ``capacity`` slots hold live paths of any depth, and each bounce refills the slots that paths left with
the next rows' camera rays (path regeneration, as wavefront renderers do), so the queries stay large until the
wave's last paths. A path's radiance depends only on its keys, never on the slot it ran in or on what shared its
bounce, so the image is the NumPy core's estimator, bit for bit the same whatever the capacity or thread count.

Per bounce, one compiled call where it can: ``stages.bounce`` traces each live path's ray with Embree's single-ray
query (kernels/embree.py), shades the hit, traces its shadow rays and spawns its next ray, the GIL released
throughout. Scenes with shader programs, transparent shadows or textured emitters (which run NumPy code between
the queries), or an embreex whose scene handle cannot be read, take the array route instead: intersect (embreex)
-> shader programs at the textured hits (programs.py) -> shade (compiled) -> the textured emitters' Li at their
light points (NumPy, multiplied into the pending contributions) -> occluded or the transmittance through
transparent layers -> shadows (compiled). Then the free slots are refilled with the next rows' camera rays. A
stop request (time limit, cancel) ends the refills; the paths in flight finish, and ``started`` tells the caller
which rows were traced.
"""
import threading
from collections import namedtuple
from contextlib import contextmanager

import numpy as np

from ..bsdfs import principled
from ..camera import camera_rays, camera_sample, ray_cones
from ..integrators import ray_state
from ..integrators.path import check_estimator
from ..integrators.shadows import transmittance
from ..integrators.passes import AOV_CHANNELS, Accumulator
from ..vec import finite_rows
from . import bsdf, embree, lights, programs, stages, sums
from . import camera as kcamera
from . import sampler as ksampler

WARM = False          # set once warm() has compiled (or loaded) every kernel in this process
FUSED = True          # trace inside the compiled bounce where embree.py can (False: every bounce through embreex)

Config = namedtuple("Config", "n_light strategy_light clamp_direct clamp_indirect transparent has_emitters hittable "
                              "max_bounces whitted use_nee stratified_dims lobe_choice rr_depth origin eye forward")
Geometry = namedtuple("Geometry", "vertices normals corner_normals smooth tri_idx material_idx emission emissive "
                                  "object_index pass_index uvs placed copy_proto copy_xf proto_base proto_vertices "
                                  "proto_normals proto_corner_normals proto_smooth proto_material proto_object_index "
                                  "proto_uvs")
Paths = namedtuple("Paths", "row depth o d t_max beta pdf_prev delta_prev final mis_t eta_scale "
                            "pixel_key index path_key width spread ray_flags ray_bounce ray_diffuse ray_glossy "
                            "ray_transmission ray_transparent")
Shadows = namedtuple("Shadows", "vertex casts o d t_max contrib emitter_prim emitter_at")
Outputs = namedtuple("Outputs", "L terms alpha environment emission_aov first first_cols first_hit")
Packed = namedtuple("Packed", "geometry materials lights")


def unsupported(prepared, settings):
    """What a scene or render asks for that the compiled stages do not model, as one line, or None."""
    return programs.unsupported(prepared) or None


def pack(prepared):
    """The arrays the compiled stages read (numba-friendly: contiguous, fixed dtypes), once per prepared scene."""
    accel = prepared.accel
    smooth = prepared.corner_normals is not None
    corner = np.ascontiguousarray(prepared.corner_normals if smooth else np.zeros((1, 3, 3)), np.float64)
    emission = np.ascontiguousarray(prepared.emission, np.float64)
    geo = Geometry(vertices=np.ascontiguousarray(accel.vertices, np.float32),
                   normals=np.ascontiguousarray(accel.normals, np.float64), corner_normals=corner, smooth=smooth,
                   tri_idx=np.ascontiguousarray(accel.tri_idx, np.int64),
                   material_idx=np.ascontiguousarray(prepared.material_idx, np.int64), emission=emission,
                   emissive=np.ascontiguousarray(prepared.materials.emissive),
                   object_index=np.zeros(0) if prepared.object_index is None else
                   np.ascontiguousarray(prepared.object_index, np.float64),
                   pass_index=np.ascontiguousarray(prepared.materials.pass_index, np.float64),
                   uvs=np.zeros((1, 3, 2)) if prepared.uvs is None else np.ascontiguousarray(prepared.uvs, np.float64),
                   **_placed(accel.instanced))
    mt = bsdf.pack_materials(prepared.materials, prepared.active_lobes, prepared.lambertian)
    return Packed(geo, mt, lights.pack_lights(prepared.lights, accel))


def _placed(placed):
    """The Geometry fields of the placed copies (accel's Instanced), or one-row stand-ins of the same types."""
    if placed is None:
        return dict(placed=False, copy_proto=np.zeros(1, np.int64), copy_xf=np.zeros((1, 3, 4), np.float32),
                    proto_base=np.zeros(2, np.int64), proto_vertices=np.zeros((1, 3, 3), np.float32),
                    proto_normals=np.zeros((1, 3)), proto_corner_normals=np.zeros((1, 3, 3)), proto_smooth=False,
                    proto_material=np.zeros(1, np.int64), proto_object_index=np.zeros(1),
                    proto_uvs=np.zeros((1, 3, 2)))
    smooth = placed.corner_normals is not None
    return dict(placed=True, copy_proto=placed.proto, copy_xf=placed.xf, proto_base=placed.base,
                proto_vertices=np.ascontiguousarray(placed.vertices, np.float32),
                proto_normals=np.ascontiguousarray(placed.normals, np.float64),
                proto_corner_normals=placed.corner_normals if smooth else np.zeros((1, 3, 3)), proto_smooth=smooth,
                proto_material=placed.material, proto_object_index=placed.object_index,
                proto_uvs=np.zeros((1, 3, 2)) if placed.uvs is None else placed.uvs)


def can_instance(scene, prune=True):
    """Whether a scene's placed copies can stay Embree instances here: the bounce traces its own rays (kernels/
    embree.py) for this scene, i.e. trace() takes the fused route: no shader program on any material row and no
    transparent lobe (those take the array route through embreex, whose run() cannot see instances), and Embree's
    C API is reachable (accel builds the instances through it)."""
    from ..accel import _embree
    if not (embree.AVAILABLE and _embree() is not None):
        return False
    return fused(scene.materials, principled.active_lobes(scene.materials, scene.used_materials(), prune))


def fused(materials, active_lobes):
    """Whether trace() runs the whole bounce in one compiled call (stages.bounce, its own Embree queries): no shader
    program on any material row (textured emitters have one too) and no transparent lobe, whose shadows take the
    NumPy core's transmittance; otherwise the array route through embreex."""
    return FUSED and not materials.textured.any() and principled.TRANSPARENT not in active_lobes


def config(prepared, settings, sampler, request):
    check_estimator(settings.estimator)
    table = prepared.lights
    use_nee = settings.use_nee and not (settings.debug.prune and table.empty)
    return Config(n_light=max(1, settings.light_samples) if settings.use_nee else 0,
                  strategy_light=settings.debug.strategy == "LIGHT",
                  clamp_direct=float(settings.clamp_direct), clamp_indirect=float(settings.clamp_indirect),
                  transparent=bool(settings.transparent), has_emitters=bool(table.has_emitters),
                  hittable=bool(table.hittable),
                  max_bounces=0 if settings.estimator == "DIRECT" else int(settings.max_bounces),
                  whitted=settings.estimator == "WHITTED", use_nee=bool(use_nee),
                  stratified_dims=int(sampler.stratified_dims),
                  lobe_choice=prepared.active_lobes != (principled.DIFFUSE,), rr_depth=int(settings.rr_depth),
                  origin=_tuple3(prepared.accel.origin), eye=_tuple3(request.eye), forward=_tuple3(request.forward))


def _tuple3(v):
    return tuple(float(x) for x in np.asarray(v, np.float64).reshape(3))


def _paths(n):
    return Paths(row=np.zeros(n, np.int64), depth=np.zeros(n, np.int64), o=np.zeros((n, 3), np.float32),
                 d=np.zeros((n, 3), np.float32), t_max=np.zeros(n, np.float32), beta=np.zeros((n, 3)),
                 pdf_prev=np.zeros(n), delta_prev=np.zeros(n, bool), final=np.zeros(n, bool), mis_t=np.zeros(n),
                 eta_scale=np.zeros(n), pixel_key=np.zeros(n, np.uint32), index=np.zeros(n, np.uint32),
                 path_key=np.zeros(n, np.uint32), width=np.zeros(n), spread=np.zeros(n),
                 **{f"ray_{name}": np.zeros(n, np.int32) for name in programs.RAY_FIELDS})


class _Workspace:
    """One worker's wave memory: the slot records (``_buffers``, reused for the same capacity), the Accumulator
    (``_accumulator``, for the same passes and as many rows or fewer), the rows' pixel and sample indices
    (``wave_rows``, as many rows or fewer)."""
    buffers = accumulator = rows = None


_THREAD = threading.local()      # .workspace: the one this thread's wave holds (``workspace``)
_IDLE = []                       # workspaces no wave holds, kept for the next waves and renders
_IDLE_LOCK = threading.Lock()
KEEP_IDLE = 2                    # idle workspaces a finished render leaves behind (``trim_idle``; tens of MB each)


@contextmanager
def workspace():
    """Hold a workspace for one wave in this thread (render.trace_wave holds it until it has the wave's sums): an
    idle one, or a new one. Wave-sized arrays allocated fresh come back from the system as new pages, each zeroed
    by the kernel when first written: about 4 % of a Cornell box render when every wave allocated its own, and a
    render's threads are new (workers.Pool), so without the idle ones each render would allocate again."""
    with _IDLE_LOCK:
        held = _IDLE.pop() if _IDLE else _Workspace()
    previous = getattr(_THREAD, "workspace", None)
    _THREAD.workspace = held
    try:
        yield held
    finally:
        _THREAD.workspace = previous
        with _IDLE_LOCK:
            _IDLE.append(held)


def trim_idle(keep=None):
    """Drop idle workspaces beyond ``keep`` (KEEP_IDLE): a render keeps one per worker while it runs, then calls
    this, so that a many-threaded render does not hold its workers' memory until the next one."""
    keep = KEEP_IDLE if keep is None else keep
    with _IDLE_LOCK:
        del _IDLE[keep:]


def _held():
    """The workspace this thread holds, or (outside ``workspace``) one for this call alone."""
    held = getattr(_THREAD, "workspace", None)
    return held if held is not None else _Workspace()


def _buffers(capacity, n_shadow):
    """(cur, nxt, shadow, rec, samples): the slot records of the held workspace (``samples``: the bounce's numbers,
    stages._draw), reused by the next waves of the same sizes. Reuse cannot change an image: a slot's fields are
    written (camera rows, scatter, shadow rays) before anything reads them, and the fields only some programs read
    (cones, ray state) are written for every slot whenever a program reads them."""
    key = (capacity, n_shadow)
    ws = _held()
    if ws.buffers is None or ws.buffers[0] != key:
        ws.buffers = (key, _paths(capacity), _paths(capacity), _shadows(n_shadow), np.zeros(bsdf.REC_SIZE),
                      np.zeros((ksampler.N_BOUNCE_SAMPLES, capacity)))
    return ws.buffers[1:]


def _shadows(n):
    """The shadow rays of a bounce: the vertex each belongs to, whether it is traced (casts), the ray, its pending
    contribution f |cos| Li w / pdf (n, 3), and for a light point on a textured emitter (whose Li is not in it yet)
    emitter_prim (n,) its accelerator primitive (-1: none) and emitter_at (n, 5) its b1, b2 and wi."""
    return Shadows(vertex=np.zeros(n, np.int64), casts=np.zeros(n, bool), o=np.zeros((n, 3), np.float32),
                   d=np.zeros((n, 3), np.float32), t_max=np.zeros(n, np.float32), contrib=np.zeros((n, 3)),
                   emitter_prim=np.full(n, -1, np.int64), emitter_at=np.zeros((n, 5)))


def _accumulator(n, request):
    """(acc, out): an Accumulator for a wave of n paths and its arrays as the stages write them (``_outputs``), in
    the held workspace's memory (refilled with the starting values, not allocated). Nothing outlives the wave:
    render.trace_wave keeps only new per-pixel sums of them."""
    key = (request.bounces, tuple(request.aovs))
    ws = _held()
    if ws.accumulator is None or ws.accumulator[0] != key or len(ws.accumulator[1].L) < n:
        whole = Accumulator(n, request)
        ws.accumulator = (key, whole, np.zeros((n, _first_width(whole))))
    acc = ws.accumulator[1].first_rows(n, request)
    return acc, _outputs(acc, n, ws.accumulator[2][:n])


def wave_rows(wave):
    """(pixel (N,) int64, sample (N,) uint64) of the wave's rows (render.trace_wave's layout), in the held
    workspace's arrays (kernels/sums.py)."""
    n = int(wave.count.sum())
    ws = _held()
    if ws.rows is None or len(ws.rows[0]) < n:
        ws.rows = (np.empty(n, np.int64), np.empty(n, np.uint64))
    pixel, sample = ws.rows[0][:n], ws.rows[1][:n]
    sums.wave_rows(np.asarray(wave.pixels, np.int64), np.asarray(wave.first, np.int64),
                   np.asarray(wave.count, np.int64), pixel, sample)
    return pixel, sample


def run_sums(x, run, square=False):
    """(N, C) float64 C-ordered -> (N / run, C): each consecutive run of ``run`` rows (a power of two) summed as
    render._pairwise sums it, of x or of x * x (``square``), in one compiled pass (kernels/sums.py)."""
    if run < 1 or run & (run - 1) or len(x) % run:
        raise ValueError(f"run_sums: a run of {run} rows is not a power of two dividing {len(x)}")
    out = np.empty((len(x) // run, x.shape[1]))
    sums.tree_sums(x, int(run), bool(square), out, np.empty(64))
    return out


def _first_width(acc):
    return sum(AOV_CHANNELS[name] for name in stages.FIRST_HIT if name in acc.aov)


def _outputs(acc, n, first=None):
    """The Accumulator's arrays as the stages write them; the first-hit passes as column views of one matrix
    (``first``, (n, their channels), or a new one)."""
    empty = np.zeros((0, 3))
    terms = acc.terms if acc.terms is not None else np.zeros((n, 0, 3))
    names = [name for name in stages.FIRST_HIT if name in acc.aov]
    cols, width = np.full(len(stages.FIRST_HIT), -1, np.int64), 0
    for name in names:
        cols[stages.FIRST_HIT.index(name)] = width
        width += AOV_CHANNELS[name]
    first = np.zeros((n, width)) if first is None else first
    for name in names:
        c = cols[stages.FIRST_HIT.index(name)]
        first[:, c:c + AOV_CHANNELS[name]] = acc.aov[name]      # initial values (Depth: the background's)
        acc.aov[name] = first[:, c:c + AOV_CHANNELS[name]]
    return Outputs(L=acc.L, terms=terms, alpha=acc.alpha, environment=acc.aov.get("Environment", empty),
                   emission_aov=acc.aov.get("Emission", empty), first=first, first_cols=cols,
                   first_hit=bool(names) or "Emission" in acc.aov)


class _CameraRows:
    """The wave's camera paths, handed out in row order: keys, film (and lens) samples, rays; compiled for a pinhole
    or orthographic camera (kernels/camera.py), NumPy's camera.py for depth of field and panoramas."""

    def __init__(self, camera, seed, pixel, sample, sampler, origin, L, cones=False, light_path=False):
        self.camera, self.seed, self.pixel, self.sample, self.sampler = camera, seed, pixel, sample, sampler
        self.origin, self.L, self.cones, self.light_path = origin, L, cones, light_path
        self.compiled = kcamera.camera_tuple(camera, origin)
        self.next = 0
        self.inside = np.ones(len(pixel), bool)

    def fill(self, slots, start, count):
        """Write camera paths for the next ``count`` rows into slots[start:]; returns the slots written: a
        non-finite camera ray poisons its sample at once (the NaN firewall) and never reaches Embree."""
        a, b = self.next, self.next + count
        if self.compiled is not None:
            self.next = b
            count = kcamera.fill(self.compiled, self.seed & 0xFFFFFFFF, self.sampler.batches,
                                 self.sampler.stratified_dims, self.pixel, self.sample, a, b, slots, start, self.L)
            self._extras(slots, start, count)
            return count
        rows = slice(a, b)
        keys = self.sampler.keys(self.seed, self.pixel[rows], self.sample[rows])
        u_camera = camera_sample(self.sampler, keys, self.camera)
        o, d, t_max, inside = camera_rays(self.camera, self.pixel[rows], u_camera, self.origin)
        if inside is not None:
            self.inside[rows] = inside
        self.next = b
        row = np.arange(a, b)
        ok = finite_rows(o, d)
        if ok is not None:
            self.L[row[~ok]] = np.nan
            row, keys, o, d = row[ok], keys.take(ok), o[ok], d[ok]
            t_max = None if t_max is None or np.ndim(t_max) == 0 else t_max[ok]
            count = len(row)
        s = slice(start, start + count)
        slots.row[s] = row
        slots.depth[s] = 0
        slots.o[s], slots.d[s] = o, d
        slots.t_max[s] = 3.0e38 if t_max is None else np.minimum(t_max, 3.0e38)
        slots.beta[s] = 1.0
        slots.pdf_prev[s] = 0.0
        slots.delta_prev[s] = True
        slots.final[s] = False
        slots.mis_t[s] = 0.0
        slots.eta_scale[s] = 1.0
        slots.pixel_key[s], slots.index[s], slots.path_key[s] = keys.pixel_key, keys.index, keys.path_key
        self._extras(slots, start, count)
        return count

    def _extras(self, slots, start, count):
        """What only some programs read, for the camera paths just written to slots[start:]: their ray cones
        (camera.ray_cones: width, spread) and their ray state (ray_state.camera: the Light Path node)."""
        s = slice(start, start + count)
        if self.cones:
            row = slots.row[s]
            pixel = self.pixel[row]
            keys = self.sampler.keys(self.seed, pixel, self.sample[row])
            slots.width[s], slots.spread[s] = ray_cones(self.camera, pixel, camera_sample(self.sampler, keys,
                                                                                          self.camera))
        if self.light_path:
            for name, value in ray_state.camera(count).items():
                getattr(slots, f"ray_{name}")[s] = value


def trace(prepared, camera, settings, pixel, sample, sampler, request, stop=None):
    """The paths of camera rays for ``pixel`` (N,) and sample indices ``sample`` (N,) uint64: (Accumulator, started
    (N,) bool, inside (N,) bool); the same outputs as integrators.path.radiance for the rows started, the keys
    those of ``sampler``. ``stop()`` True ends the refills (the paths in flight finish)."""
    n = len(pixel)
    acc, out = _accumulator(n, request)
    packed = prepared.kernels
    cfg = config(prepared, settings, sampler, request)
    capacity = max(1, min(n, int(settings.wave_size)))
    cur, nxt, shadow, rec, samples = _buffers(capacity, capacity * max(1, cfg.n_light))
    rows = _CameraRows(camera, settings.seed, pixel, sample, sampler, prepared.accel.origin, acc.L,
                       cones=prepared.uses_footprint, light_path=prepared.uses_light_path)
    live = rows.fill(cur, 0, capacity)
    accel = prepared.accel
    textured = bool(prepared.textured.any())
    no_values = programs.none()
    layered = principled.TRANSPARENT in prepared.active_lobes
    emitters = packed.lights.mesh.grid > 0            # textured emitters, whose Li NumPy evaluates between stages
    # scenes without shader programs or transparent lobes trace their own rays inside the compiled bounce
    handle = embree.scene_handle(accel) if fused(prepared.materials, prepared.active_lobes) else None
    if accel.instanced is not None and handle is None and (len(accel.instanced.proto) or len(accel.tri_idx)):
        raise RuntimeError("placed copies need the compiled bounce's own rays (render.prepare: instanced=False)")
    if handle is not None:
        accel.finish()
        f32, u32, address = embree.scratch()
    traced = [0, 0, 0]                                    # closest-hit rays, shadow rays, bounces (fused only)
    while live > 0 or (rows.next < n and not (stop is not None and stop())):
        if live == 0:                                     # every slot's camera ray was non-finite: refill
            live = rows.fill(cur, 0, min(capacity, n - rows.next))
            continue
        if handle is not None:
            n_next, n_hit, n_shadow = stages.bounce(cfg, packed.geometry, packed.materials, packed.lights, cur,
                                                    live, no_values, handle, f32, u32, address, out, nxt, rec,
                                                    samples)
            traced[0] += n_hit
            traced[1] += n_shadow
            traced[2] += 1
        else:
            n_next = _bounce_through_embreex(prepared, packed, cfg, cur, live, nxt, shadow, rec, samples, out,
                                             textured, layered, no_values, emitters)
        cur, nxt = nxt, cur
        live = n_next
        free = min(capacity - live, n - rows.next)
        if free > 0 and not (stop is not None and stop()):
            live += rows.fill(cur, live, free)
    if handle is not None:
        accel.count_traced(traced[0], traced[1], traced[2])
    started = np.zeros(n, bool)
    started[:rows.next] = True
    return acc, started, rows.inside


_NO_OCCLUSION, _NO_TRANSMIT = np.zeros(0, bool), np.zeros((0, 3))


def _bounce_through_embreex(prepared, packed, cfg, cur, live, nxt, shadow, rec, samples, out, textured, layered,
                            no_values, emitters=False):
    """One bounce with the rays handed to embreex in arrays: the closest hits, the shader programs at the textured
    ones (programs.py), the compiled ``shade``, the textured emitters' Li at their light points (``emitters``: the
    scene has textured emitters), the shadow rays (through transparent layers by the NumPy core's
    transmittance), the compiled ``shadows``. Returns the paths alive."""
    accel = prepared.accel
    hits = accel.intersect(cur.o[:live], cur.d[:live], cur.t_max[:live])
    if textured:
        footprint = (cur.width[:live] + cur.spread[:live] * hits.t.astype(np.float64)
                     if prepared.uses_footprint else None)
        hv = programs.hit_values(prepared, packed.materials.params, cur, live, hits, footprint,
                                 prepared.uses_light_path)
    else:
        hv = no_values
    n_next, n_shadow = stages.shade(cfg, packed.geometry, packed.materials, packed.lights, cur, live,
                                    hits.prim, hits.t, hits.u, hits.v, hv, out, nxt, shadow, rec, samples)
    if n_shadow:
        if emitters:
            _apply_emitter_radiance(prepared.lights, shadow, n_shadow)
        o, d, t_max = shadow.o[:n_shadow], shadow.d[:n_shadow], shadow.t_max[:n_shadow]
        if layered:                       # through transparent layers: the NumPy core's own transmittance
            stages.shadows(cfg, cur, shadow, n_shadow, _NO_OCCLUSION,
                           _transmittance(prepared, cur, shadow, o, d, t_max), out)
        else:
            stages.shadows(cfg, cur, shadow, n_shadow, accel.occluded(o, d, t_max), _NO_TRANSMIT, out)
    return n_next


def _apply_emitter_radiance(table, shadow, n):
    """Multiply the pending contributions of the shadow rays toward textured emitters by Li, the program's Le at
    the light point (LightTable.emitter_radiance: the NumPy core's own evaluation, each material's program run once
    over its points, seen from -wi). ``shade`` left f |cos| w / pdf there (Li = 1), so the product is the NumPy
    core's (f |cos| w / pdf) Li in the same order, bit for bit; V multiplies afterwards in ``shadows`` as there.
    Points where Li = 0 (which the NumPy core does not trace) contribute 0 here."""
    tex = np.flatnonzero(shadow.emitter_prim[:n] >= 0)
    if len(tex) == 0:
        return
    at = shadow.emitter_at[tex]
    b1, b2 = at[:, 0].astype(np.float32), at[:, 1].astype(np.float32)     # as mesh_emitters.sample returns them
    Li = table.emitter_radiance(shadow.emitter_prim[tex], b1, b2, -at[:, 2:5])
    shadow.contrib[tex] = shadow.contrib[tex] * Li


def _transmittance(prepared, cur, shadow, o, d, t_max):
    """V (n, 3) of the shadow rays through transparent layers (integrators/shadows.transmittance, per-hit alpha
    included; the layers' programs see the vertex's ray state as a shadow ray's); rays toward lights that cast no
    shadow are not traced (1)."""
    n = len(o)
    casts = shadow.casts[:n]
    T = np.ones((n, 3))
    test = np.flatnonzero(casts)
    if len(test):
        state = None
        if prepared.uses_light_path:
            state = ray_state.shadow(programs.ray_state_of(cur, shadow.vertex[test]))
        T[test] = transmittance(prepared, o[test], d[test], t_max[test], state)
    return T


def warm():
    """Compile (or load from the cache) every kernel, by rendering a tiny scene of each kind the stages branch on."""
    global WARM
    from .warmup import render_tiny
    render_tiny()
    WARM = True
