"""Meshes from the evaluated depsgraph: every object instance (modifiers, particles, collection instances),
triangulated by Blender's loop_triangles and read with foreach_get into NumPy (no Python loop per vertex or face).

Export runs in two steps. Recording lists the placements (prototype, world matrix) in the depsgraph's order and
reads each prototype's mesh once: geometry-nodes instances come in bulk from the GeometrySet attributes
(instances.py, Blender 4.3+), everything else from one light loop over
``depsgraph.object_instances``. Placing then transforms each prototype's arrays for all of its instances at once,
in chunks of about CHUNK_TRIANGLES triangles, into arrays allocated once (the core's placement.place). Both routes
give the same arrays, bit for bit (a test): the bulk route multiplies the nested matrices in float32 in Blender's
own order. Meshes placed many times are not written out but handed to the core as Placements (_copies): one
object-space copy each and a matrix per instance, which the compiled backend traces as Embree instances.
"""
import time
from array import array
from dataclasses import dataclass

import numpy as np

from ...engine_core import Placements, Prototype, place
from . import attributes
from .instances import GEOMETRY_TYPES, record_bulk
CHECK_EVERY = 4096               # depsgraph instances between two test_break() calls (and progress checks)
READS_PER_CHECK = 64             # mesh reads (to_mesh and foreach_get, ~0.1 ms each and more) between two calls
CHUNK_TRIANGLES = 1 << 18        # triangles placed per NumPy batch (placement.CHUNK_TRIANGLES)
PROGRESS_SECONDS = 0.5           # at most two progress messages a second
BULK = True                      # geometry-nodes instances through GeometrySet attributes where Blender has them
INSTANCE_MIN_TRIANGLES = 1 << 18  # meshes placed more than once stay placed (Scene.placements) when their copies
                                  #   make this many triangles; below it, writing them out costs little


@dataclass
class MeshArrays:
    positions: np.ndarray      # (V, 3) float64 world space
    triangles: np.ndarray      # (T, 3) int64
    material_idx: np.ndarray   # (T,) int64 rows of the MaterialTable
    normals: np.ndarray        # (T, 3, 3) float32 world-space corner normals (Blender's, with flat/smooth/sharp);
                               #   None when every face is flat (the core then shades with the geometric normal)
    object_index: np.ndarray = None  # (T,) float64 the object's pass_index
    uvs: np.ndarray = None           # (T, 3, 2) float32 active UV map per corner (0 without one), None if
                                     #   no mesh has a UV map
    attributes: dict = None          # name -> (T, 3, k) float32 corner data the shader programs read (zeros on
                                     #   meshes without it): "uv:<map>", "color:<name>", "attr:<name>"
    instances: object = None         # core Instances, when a shader program reads object space or Object Info
    placements: object = None        # core Placements: repeated meshes kept in object space (_copies)


def _read_mesh(b_obj, table):
    """Triangulated copy of an evaluated object's geometry, or None if it has no faces."""
    b_mesh = b_obj.to_mesh()
    if b_mesh is None:
        return None
    try:
        return _mesh_arrays(b_mesh, [s.material for s in b_obj.material_slots], b_obj.pass_index, table)
    finally:
        b_obj.to_mesh_clear()


def _mesh_arrays(b_mesh, slot_materials, pass_index, table):
    """The core Prototype (object space) of a Mesh with these slot materials, or None if it has no faces."""
    b_mesh.calc_loop_triangles()
    nv, nt = len(b_mesh.vertices), len(b_mesh.loop_triangles)
    if nt == 0:
        return None
    co = np.empty(nv * 3, np.float32)
    b_mesh.vertices.foreach_get("co", co)
    tri = np.empty(nt * 3, np.int32)
    b_mesh.loop_triangles.foreach_get("vertices", tri)
    slot = np.empty(nt, np.int32)
    b_mesh.loop_triangles.foreach_get("material_index", slot)
    domain, uv_layer = b_mesh.normals_domain, b_mesh.uv_layers.active
    if domain == 'CORNER' or uv_layer is not None:           # per-corner data: which loop each corner is
        loops = np.empty(nt * 3, np.int32)
        b_mesh.loop_triangles.foreach_get("loops", loops)
    normals = None                                           # 'FACE': every face flat, none needed
    if domain == 'POINT':                                    # smooth everywhere: one normal per vertex
        vn = np.empty(nv * 3, np.float32)
        b_mesh.vertex_normals.foreach_get("vector", vn)
        normals = np.take(vn.reshape(-1, 3), tri, axis=0).reshape(-1, 3, 3)
    elif domain == 'CORNER':                                 # mixed flat/smooth, sharp edges, custom normals
        corner = np.empty(len(b_mesh.loops) * 3, np.float32)
        b_mesh.corner_normals.foreach_get("vector", corner)  # flat faces give their face normal
        normals = np.take(corner.reshape(-1, 3), loops, axis=0).reshape(-1, 3, 3)
    uvs = None
    if uv_layer is not None:
        uv = np.empty(len(b_mesh.loops) * 2, np.float32)
        uv_layer.uv.foreach_get("vector", uv)
        uvs = np.take(uv.reshape(-1, 2), loops, axis=0).reshape(-1, 3, 2)
    slot_rows = np.array([table.row(m) for m in slot_materials or [None]], np.int64)
    needs = table.needs(slot_rows)
    corners = attributes.read(b_mesh, needs, tri, loops if domain == 'CORNER' or uv_layer is not None else None,
                              warn=getattr(table.report, "warn", None))
    texspace = attributes.texspace(b_mesh, co.reshape(-1, 3)) if "instances" in needs else None
    material_idx = slot_rows[np.clip(slot, 0, len(slot_rows) - 1)]
    return Prototype(co.reshape(-1, 3), tri.reshape(-1, 3), material_idx, normals, uvs, float(pass_index), corners,
                     texspace)


def _prototype_key(b_obj):
    """Which instances may share one read of their geometry: (original object, evaluated data block) as pointers.

    Neither half is enough alone. Every geometry-nodes instance reports its host as ``original`` (and one temporary
    ``inst.object`` can serve several meshes), so a cube and a cone made by one modifier differ only in
    ``data``, whose names are no help either (every generated mesh is called "Mesh"). Two objects sharing one mesh
    differ only in ``original``, and their object-linked material slots can differ. The pointers stay valid and
    distinct for the whole iteration: the depsgraph owns every evaluated data block it yields."""
    return b_obj.original.as_pointer(), b_obj.data.as_pointer()


class _Prototypes:
    """The meshes read so far (one read per _prototype_key for instances, one per object otherwise); ids index
    ``meshes``, -1 for geometry without faces. ``tick`` is polled every READS_PER_CHECK reads."""

    def __init__(self, table, report, tick):
        self.table, self.report, self.tick = table, report, tick
        self.meshes, self._ids = [], {}

    def _add(self, data):
        self.report.n_objects += 1
        if self.report.n_objects % READS_PER_CHECK == 0:
            self.tick(lambda: f"Exporting: {self.report.n_objects:,} meshes read")
        if data is None:
            return -1
        self.meshes.append(data)
        return len(self.meshes) - 1

    def of_object(self, b_obj, shared):
        if not shared:
            return self._add(_read_mesh(b_obj, self.table))
        key = _prototype_key(b_obj)
        if key not in self._ids:
            self._ids[key] = self._add(_read_mesh(b_obj, self.table))
        return self._ids[key]

    def of_mesh(self, b_host, b_mesh):
        """A mesh of the host's geometry-nodes instances: the loop's temporary object has the host as original,
        the mesh as data and the mesh's materials as slots (hosts with object-linked slots take the loop)."""
        key = b_host.original.as_pointer(), b_mesh.as_pointer()
        if key not in self._ids:
            self._ids[key] = self._add(_mesh_arrays(b_mesh, list(b_mesh.materials), b_host.pass_index, self.table))
        return self._ids[key]


class _Cancelled(Exception):
    pass


class _Ticker:
    """test_break() and the optional progress(message) every CHECK_EVERY instances (progress at most every
    PROGRESS_SECONDS); raises _Cancelled when test_break() says so."""

    def __init__(self, test_break, progress):
        self.test_break, self.progress = test_break, progress
        self.last = time.perf_counter()

    def __call__(self, message):
        if self.test_break is not None and self.test_break():
            raise _Cancelled
        if self.progress is not None and time.perf_counter() - self.last >= PROGRESS_SECONDS:
            self.last = time.perf_counter()
            self.progress(message())


def export_meshes(b_depsgraph, table, report, test_break=None, progress=None):
    """All visible geometry of the depsgraph in world space (float64), in the depsgraph's instance order.
    Instances of one mesh share one read (report.n_objects counts reads, report.n_instances the placed copies).

    test_break() is polled every CHECK_EVERY instances and between batches; when it returns True the export stops
    with report.cancelled set and no geometry. progress(message) gets a status line such as "Exporting: placing
    1,000,000 instances, 40 %" about every PROGRESS_SECONDS."""
    tick = _Ticker(test_break, progress)
    protos = _Prototypes(table, report, tick)
    try:
        placed = record_bulk(b_depsgraph, protos) if BULK else None
        if placed is not None and "instances" in table.needs():     # Object Info needs each instance's own data
            placed = None
        if placed is None:
            placed = _record_loop(b_depsgraph, protos, tick)
        copies = None if table.needs() else _copies(protos.meshes, *placed[:2])
        if copies is None:
            geometry = _place(protos.meshes, *placed[:2], tick)
        else:
            written, copies = copies
            geometry = _place(protos.meshes, placed[0][written], placed[1][written], tick) or _empty()
            geometry.placements = copies
        if geometry is not None and "instances" in table.needs():
            geometry.instances = _instances(protos.meshes, *placed)
    except _Cancelled:
        report.cancelled = True
        geometry = None
    if geometry is None:
        return _empty()
    report.n_instances = len(placed[0])
    report.n_triangles = len(geometry.triangles) + (0 if geometry.placements is None else
                                                    geometry.placements.n_triangles)
    return geometry


def _empty():
    return MeshArrays(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64), np.zeros((0, 3, 3)))


def _copies(meshes, proto, world):
    """(written (N,) bool, core Placements) when the scene has enough repeated meshes to keep them placed: the
    meshes placed more than once whose copies would make at least INSTANCE_MIN_TRIANGLES triangles, in object
    space with a matrix per copy (the core traces them as Embree instances where it can, and writes them out
    where it cannot: engine_core/placement.py); the rest is written out here. None: write out everything."""
    if len(proto) == 0:
        return None
    counts = np.bincount(proto, minlength=len(meshes))
    repeated = counts >= 2
    n_tri = np.array([len(m.triangles) for m in meshes], np.int64)
    if not repeated.any() or int((counts * n_tri)[repeated].sum()) < INSTANCE_MIN_TRIANGLES:
        return None
    kept = np.flatnonzero(repeated)
    renumber = np.full(len(meshes), -1, np.int64)
    renumber[kept] = np.arange(len(kept))
    written = ~repeated[proto]
    return written, Placements([meshes[p] for p in kept], renumber[proto[~written]], world[~written])


def _record_loop(b_depsgraph, protos, tick):
    """(proto (N,) int32, world (N, 3, 4) float32) from depsgraph.object_instances; per instance only a key
    lookup and the matrix's three rows (a mathutils Matrix must not outlive its iteration step: copy it)."""
    ids, rows, random, color = array('i'), array('f'), array('d'), array('f')
    for n, inst in enumerate(b_depsgraph.object_instances):
        if n % CHECK_EVERY == 0:
            tick(lambda: f"Exporting: {n:,} object instances")
        b_obj = inst.object
        if b_obj.type not in GEOMETRY_TYPES:
            continue
        shared = inst.is_instance
        if not shared and not inst.show_self:
            continue
        pid = protos.of_object(b_obj, shared)
        if pid < 0:
            continue
        m = inst.matrix_world
        ids.append(pid)
        rows.extend(m[0])
        rows.extend(m[1])
        rows.extend(m[2])
        random.append(inst.random_id if shared else name_random_id(b_obj.name))
        color.extend(b_obj.color)
    return (np.frombuffer(ids, np.int32), np.frombuffer(rows, np.float32).reshape(-1, 3, 4),
            np.frombuffer(random, np.float64), np.frombuffer(color, np.float32).reshape(-1, 4))


def name_random_id(name):
    """Cycles' random_id of an object that is not an instance: hash_uint2(hash_string(name), 0), hash_string being
    i = 37 i + c over the name's bytes read as C chars (signed: a UTF-8 byte above 127 wraps), uint32 arithmetic.
    (bpy's DepsgraphObjectInstance.random_id is 0 for such objects.)"""
    from ...engine_core import hash_uint
    h = 0
    for byte in name.encode("utf-8"):
        h = (h * 37 + (byte if byte < 128 else byte + 0xFFFFFF00)) & 0xFFFFFFFF
    return int(hash_uint(h, 0)[0])


def _instances(meshes, proto, world, random_id, color):
    """core Instances of the placements (for Object Info and object-space texture coordinates): one row per
    placement, in the triangles' order. Random is Blender's per-instance random_id read as the unsigned 32-bit
    integer Cycles takes (bpy gives it signed) and scaled to [0, 1]."""
    from ...engine_core import Instances
    n_tri = np.array([len(m.triangles) for m in meshes], np.int64)[proto]
    m = np.zeros((len(proto), 4, 4))
    m[:, :3] = world
    m[:, 3, 3] = 1.0
    det = np.linalg.det(m[:, :3, :3])
    m[det == 0.0, :3, :3] += np.eye(3) * 1e-12            # a zero scale: object space is degenerate anyway
    inverse = np.linalg.inv(m)[:, :3]
    spaces = [m_.texspace or attributes.texspace(None, m_.positions) for m_ in meshes]
    loc = np.array([t[0] for t in spaces])[proto]
    size = np.array([t[1] for t in spaces])[proto]
    return Instances(of_triangle=np.repeat(np.arange(len(proto)), n_tri), object_from_world=inverse,
                     texspace_location=loc, texspace_size=size, location=world[:, :, 3].astype(np.float64),
                     color=color[:, :3].astype(np.float64), alpha=color[:, 3].astype(np.float64),
                     random=np.mod(np.asarray(random_id, np.float64), 4294967296.0) / 4294967295.0,
                     pass_index=np.array([m_.object_index for m_ in meshes], np.float64)[proto])


def _place(meshes, proto, world, tick):
    """MeshArrays of the placements (proto (N,), world (N, 3, 4) float32) in their order, or None if there are
    none: the core's placement.place, in batches of CHUNK_TRIANGLES triangles."""
    arrays = place(meshes, proto, world, tick, chunk=CHUNK_TRIANGLES)
    return None if arrays is None else MeshArrays(**arrays)
