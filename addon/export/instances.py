"""Geometry-nodes instances in bulk: the placements of a scene's instances read from the GeometrySet attributes
(``instance_transform``, ``.reference_index``, ``instance_references()``; Blender 4.3+) instead of one Python step
per instance of ``depsgraph.object_instances``. mesh.py falls back to that loop where this route returns None
(Blender 4.2, collection/vertex/face/particle instancing, hidden instancers, object-linked material slots).

``protos`` is mesh._Prototypes: ``of_object(b_obj, shared)`` and ``of_mesh(b_host, b_mesh)`` give prototype ids.
"""
import numpy as np

GEOMETRY_TYPES = {'MESH', 'CURVE', 'SURFACE', 'FONT', 'META'}


def record_bulk(b_depsgraph, protos):
    """mesh._record_loop's (proto (N,) int32, world (N, 3, 4) float32) without a Python step per instance, or None where Blender lacks GeometrySet (4.2) or
    the scene has instances the bulk route does not expand (_bulk_objects). Meshes are read in the order the loop
    first meets them, so the MaterialTable's rows come in the same order too."""
    objects = _bulk_objects(b_depsgraph)
    if objects is None:
        return None
    parts, start = [], 0
    for b_obj, b_geometry, own, instances in objects:    # depsgraph.objects: only objects that show themselves
        if own:
            parts.append((np.array([protos.of_object(b_obj, False)]), _world(b_obj)[None], np.array([start])))
            start += 1
        if instances:
            pid, world, _, slot, count = _expand(b_geometry, _world(b_obj)[None], b_obj, protos)
            parts.append((pid, world, start + slot))
            start += count
    if not parts:
        return np.zeros(0, np.int32), np.zeros((0, 3, 4), np.float32)
    pid = np.concatenate([p for p, _, _ in parts])
    order = np.argsort(np.concatenate([s for _, _, s in parts]))
    order = order[pid[order] >= 0]
    world = parts[0][1][:, :3] if len(parts) == 1 else np.concatenate([w[:, :3] for _, w, _ in parts])
    return pid[order].astype(np.int32), world[order]


def _bulk_objects(b_depsgraph):
    """[(evaluated object, its GeometrySet, whether to export its own mesh, whether it has instances)] in the
    depsgraph's order when every instance in the scene comes from geometry nodes and is a mesh or a plain object;
    None otherwise (and on Blender 4.2).

    depsgraph.objects leaves out the objects that do not show themselves, and with them their instances: an
    instancer with "Show Instancer" off, or an emitter with "Show Emitter" off, sends the scene to the loop."""
    objects = list(b_depsgraph.objects)
    if not objects or not hasattr(objects[0], "evaluated_geometry"):
        return None
    instancer_shown = "show_instancer_for_viewport" if b_depsgraph.mode == 'VIEWPORT' else "show_instancer_for_render"
    if any(b_id.id_type == 'OBJECT' and (_makes_duplis(b_id) or not getattr(b_id, instancer_shown))
           for b_id in b_depsgraph.ids):
        return None
    out = []
    for b_obj in objects:
        own = b_obj.type in GEOMETRY_TYPES        # a curves or point cloud host places instances, not itself
        b_geometry = _geometry(b_obj)             # None for cameras, lights, empties
        if b_geometry is None and own:
            return None
        instances = b_geometry is not None and b_geometry.instances_pointcloud() is not None
        if instances and (any(s.link == 'OBJECT' for s in b_obj.material_slots) or not _expandable(b_geometry)):
            return None          # object-linked slots override the instances' materials: the loop knows how
        if own or instances:
            out.append((b_obj, b_geometry, own, instances))
    return out


def _makes_duplis(b_obj):
    """Collection, vertex, face or particle instancing: only object_instances expands these."""
    return b_obj.is_instancer or len(b_obj.particle_systems) > 0 or b_obj.instance_type != 'NONE'


def _geometry(b_obj):
    try:
        return b_obj.evaluated_geometry()
    except (TypeError, RuntimeError):
        return None


def _expandable(b_geometry):
    """Whether _expand can place every instance of this GeometrySet: meshes, nested GeometrySets, and objects
    that have no instances of their own (not collections)."""
    points = b_geometry.instances_pointcloud()
    if points is None:
        return True
    if any(points.attributes.get(name) is None for name in ("instance_transform", ".reference_index")):
        return False
    for ref in b_geometry.instance_references():
        kind = type(ref).__name__
        if kind == 'Object':
            inner = _geometry(ref)                # an object's own instances would be nested duplis
            if _makes_duplis(ref) or (inner is None and ref.type in GEOMETRY_TYPES) or (
                    inner is not None and inner.instances_pointcloud() is not None):
                return False
        elif kind != 'GeometrySet' or not _expandable(ref):
            return False
    return True


def _expand(b_geometry, parents, b_host, protos):
    """The instances of a GeometrySet under each of ``parents`` (P, 4, 4) float32 world matrices, in the order of
    Blender's dupli list: instance after instance, each one's mesh before its own nested instances.

    Returns (proto (n,), world (n, 4, 4) float32, parent (n,) row of ``parents``, slot (n,) position in that
    parent's run, count = the run's length); prototype -1 marks an instance without faces."""
    points = b_geometry.instances_pointcloud()
    n = len(points.points)
    local = _attribute(points, "instance_transform", 16, np.float32).reshape(n, 4, 4).transpose(0, 2, 1)
    ref_idx = _attribute(points, ".reference_index", 1, np.int32)
    world = _blender_mul(parents, local)                            # (P, n, 4, 4)
    refs = b_geometry.instance_references()
    by_ref = np.argsort(ref_idx, kind="stable")                     # instances grouped by reference
    used, first, counts = np.unique(ref_idx, return_index=True, return_counts=True)
    ends = np.cumsum(counts)
    size = np.zeros(len(refs), np.int64)                            # placements one instance of each ref makes
    parts = []                                                      # (rows, proto, world, (P, rows) index, slot)
    for g in np.argsort(first):                                     # refs in the order the loop meets them
        r, rows = used[g], by_ref[ends[g] - counts[g]:ends[g]]
        ref = refs[r]
        sub_world = (world if len(rows) == n else world[:, rows]).reshape(-1, 4, 4)   # one reference: a view
        grid = np.arange(len(sub_world))
        if type(ref).__name__ == 'Object':
            if ref.type in GEOMETRY_TYPES:
                parts.append((rows, np.full(len(grid), protos.of_object(ref, True)), sub_world, grid, 0))
                size[r] = 1
            continue
        if ref.mesh is not None:
            parts.append((rows, np.full(len(grid), protos.of_mesh(b_host, ref.mesh)), sub_world, grid, 0))
            size[r] = 1
        if ref.instances_pointcloud() is not None:
            pid, w, parent, slot, count = _expand(ref, sub_world, b_host, protos)
            parts.append((rows, pid, w, parent, size[r] + slot))
            size[r] += count
    per_instance = size[ref_idx]
    base = np.cumsum(per_instance) - per_instance                   # (n,) each instance's first slot
    if not parts:
        return np.zeros(0, np.int64), np.zeros((0, 4, 4), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64), 0
    parent, slot = [], []
    for rows, _, _, flat, s in parts:
        p, j = np.divmod(flat, len(rows))
        parent.append(p)
        slot.append(base[rows[j]] + s)
    return (np.concatenate([q[1] for q in parts]), np.concatenate([q[2] for q in parts]), np.concatenate(parent),
            np.concatenate(slot), int(per_instance.sum()))


def _attribute(points, name, width, dtype):
    attribute = points.attributes[name]
    out = np.empty(len(attribute.data) * width, dtype)
    attribute.data.foreach_get("value", out)
    return out


def _world(b_obj):
    return np.array(b_obj.matrix_world, np.float32)


def _blender_mul(a, b):
    """Every a[p] @ b[i] for float32 matrices a (P, 4, 4), b (n, 4, 4): (P, n, 4, 4), summed as Blender's float4x4
    product does (SSE: (a0 b0 + a1 b1) + (a2 b2 + a3 b3)), so nested instance matrices equal the ones
    object_instances reports, bit for bit."""
    a, b = a[:, None], b[None]
    out = np.multiply(a[..., :, 0:1], b[..., 0:1, :])
    term = np.multiply(a[..., :, 1:2], b[..., 1:2, :])
    out += term
    np.multiply(a[..., :, 2:3], b[..., 2:3, :], out=term)
    term += a[..., :, 3:4] * b[..., 3:4, :]
    out += term
    return out
