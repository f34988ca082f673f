"""Meshes from the evaluated depsgraph: every object instance (modifiers, particles, collection instances),
triangulated by Blender's loop_triangles and read with foreach_get into NumPy (no Python loop per vertex or face).
"""
from dataclasses import dataclass

import numpy as np

GEOMETRY_TYPES = {'MESH', 'CURVE', 'SURFACE', 'FONT', 'META'}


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


@dataclass
class _ObjectMesh:
    co: np.ndarray             # (V, 3) float32 object space
    tri: np.ndarray            # (T, 3) int32
    slot: np.ndarray           # (T,) int32 material slot
    slot_rows: np.ndarray      # (S,) int64 MaterialTable row per slot
    normals: np.ndarray        # (T, 3, 3) float32 object-space corner normals, None for a flat-shaded mesh
    uvs: np.ndarray            # (T, 3, 2) float32 active UV map per corner, None without a UV map


def _read_mesh(b_obj, table):
    """Triangulated copy of an evaluated object's geometry, or None if it has no faces."""
    b_mesh = b_obj.to_mesh()
    if b_mesh is None:
        return None
    try:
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
        slots = [s.material for s in b_obj.material_slots] or [None]
        slot_rows = np.array([table.row(m) for m in slots], np.int64)
        return _ObjectMesh(co.reshape(-1, 3), tri.reshape(-1, 3), slot, slot_rows, normals, uvs)
    finally:
        b_obj.to_mesh_clear()


def _prototype_key(b_obj):
    """Which instances may share one read of their geometry: (original object, evaluated data block) as pointers.

    Neither half is enough alone. Every geometry-nodes instance reports its host as ``original`` (and one temporary
    ``inst.object`` can serve several meshes), so a cube and a cone made by one modifier differ only in
    ``data``, whose names are no help either (every generated mesh is called "Mesh"). Two objects sharing one mesh
    differ only in ``original``, and their object-linked material slots can differ. The pointers stay valid and
    distinct for the whole iteration: the depsgraph owns every evaluated data block it yields."""
    return b_obj.original.as_pointer(), b_obj.data.as_pointer()


def export_meshes(b_depsgraph, table, report, test_break=None):
    """All visible geometry of the depsgraph in world space (float64). Instances of one mesh share one read
    (report.n_objects counts reads, report.n_instances the placed copies)."""
    cache = {}          # instances share one read per _prototype_key
    positions, triangles, material_idx, normals, object_index, uvs = [], [], [], [], [], []
    n_vertices = 0
    for inst in b_depsgraph.object_instances:
        b_obj = inst.object
        if b_obj.type not in GEOMETRY_TYPES:
            continue
        if not inst.is_instance and not inst.show_self:
            continue
        if test_break is not None and test_break():
            break
        key = _prototype_key(b_obj)
        if inst.is_instance and key in cache:
            data = cache[key]
        else:
            data = _read_mesh(b_obj, table)
            if inst.is_instance:
                cache[key] = data
            report.n_objects += 1
        if data is None:
            continue
        report.n_instances += 1
        m = np.array(inst.matrix_world, np.float64)
        positions.append(data.co.astype(np.float64) @ m[:3, :3].T + m[:3, 3])
        normals.append(None if data.normals is None else _transform_normals(data.normals, m[:3, :3]))
        object_index.append(np.full(len(data.tri), float(b_obj.pass_index)))
        uvs.append(data.uvs)
        triangles.append(data.tri.astype(np.int64) + n_vertices)
        material_idx.append(data.slot_rows[np.clip(data.slot, 0, len(data.slot_rows) - 1)])
        n_vertices += len(data.co)
    if not positions:
        return MeshArrays(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64), np.zeros((0, 3, 3)))
    positions, per_instance = np.concatenate(positions), triangles     # per_instance: each instance's rows
    corner_normals = None
    if any(n is not None for n in normals):     # flat meshes beside smooth ones: their corners take the face normal
        corner_normals = np.concatenate([_face_normals(positions, tri) if n is None else n
                                         for n, tri in zip(normals, per_instance)])
    corner_uvs = None
    if any(uv is not None for uv in uvs):
        corner_uvs = np.concatenate([np.zeros((len(tri), 3, 2), np.float32) if uv is None else uv
                                     for uv, tri in zip(uvs, per_instance)])
    geometry = MeshArrays(positions, np.concatenate(per_instance), np.concatenate(material_idx), corner_normals,
                          np.concatenate(object_index), corner_uvs)
    report.n_triangles = len(geometry.triangles)
    return geometry


def _transform_normals(normals, linear):
    """Object-space unit normals (T, 3, 3) to world space by the inverse transpose of ``linear``; unit length,
    float32. A rotation with uniform scale keeps their lengths equal, so one scalar renormalises them."""
    try:
        normal_matrix = np.linalg.inv(linear).T
    except np.linalg.LinAlgError:              # a zero scale: the geometry is flat anyway
        normal_matrix = np.eye(3)
    n = normals.reshape(-1, 3) @ normal_matrix.T.astype(np.float32)
    gram = normal_matrix @ normal_matrix.T
    scale2 = gram[0, 0]
    if scale2 > 0.0 and np.allclose(gram, scale2 * np.eye(3), rtol=1e-6, atol=0.0):
        n /= np.float32(np.sqrt(scale2))
    else:
        length = np.sqrt(np.einsum("ij,ij->i", n, n))[:, None]
        n /= np.where(length > 0.0, length, 1.0)
    return n.reshape(-1, 3, 3)


def _face_normals(positions, tri):
    """(T, 3, 3) float32: each triangle's unit geometric normal at its three corners (flat shading)."""
    v = np.take(positions, tri, axis=0)
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = (n / np.where(length > 0.0, length, 1.0)).astype(np.float32)
    return np.repeat(n[:, None, :], 3, axis=1)
