"""Placed copies of meshes: prototypes in object space and one world matrix per copy, and their flattening.

A scene of many copies of a few meshes (geometry-nodes instancing, scattered forests) need not be written out
triangle by triangle: Scene.placements keeps each prototype once, in object space, with an (N, 3, 4) float32
world_from_object matrix per copy. The compiled backend traces such a scene as Embree instances (one BVH per
prototype under one over the copies: accel.Accel with placements), so memory and build time grow with the
copies, not with their triangles. Everything that needs the triangles in world space (the NumPy core, shader
programs, emitters) gets them from ``place``: each prototype transformed for a batch of its copies at once, the
arithmetic of the add-on's exporter, which calls it for every scene it flattens.
"""
from dataclasses import dataclass

import numpy as np

CHUNK_TRIANGLES = 1 << 18        # triangles placed per NumPy batch: temporaries stay under glibc's 32 MB mmap
                                 #   threshold, so they are reused instead of faulted in afresh every batch


@dataclass
class Prototype:
    """One mesh in object space (meters, the object's own frame), as every copy of it shares it."""
    positions: np.ndarray      # (V, 3) float32 object-space vertex positions
    triangles: np.ndarray      # (T, 3) int32 vertex indices
    material_idx: np.ndarray   # (T,) int64 rows of Materials
    normals: np.ndarray = None  # (T, 3, 3) float32 object-space unit corner normals, None when every face is flat
    uvs: np.ndarray = None     # (T, 3, 2) float32 active UV map per corner, or None
    object_index: float = 0.0  # Blender's object pass index of its copies (Object Index pass)
    corners: dict = None       # name -> (T, 3, k) float32 corner data shader programs read (tangents: object space)
    texspace: tuple = None     # (location (3,), size (3,)) float64 texture space (Generated coordinates), or None

    def check(self, k=0):
        """Raise ValueError where the arrays disagree (Embree would read out of bounds); non-finite normals -> 0."""
        self.triangles = np.asarray(self.triangles, np.int32).reshape(-1, 3)
        self.material_idx = np.asarray(self.material_idx, np.int64).reshape(-1)
        n_tri, n_vert = len(self.triangles), len(self.positions)
        if n_tri and (self.triangles.min() < 0 or self.triangles.max() >= n_vert):
            raise ValueError(f"prototype {k}: vertex index out of range")
        if len(self.material_idx) != n_tri:
            raise ValueError(f"prototype {k}: {len(self.material_idx)} material rows for {n_tri} triangles")
        for name, shape in (("normals", (3, 3)), ("uvs", (3, 2))):
            value = getattr(self, name)
            if value is not None and np.shape(value) != (n_tri,) + shape:
                raise ValueError(f"prototype {k}: {name} of shape {np.shape(value)} for {n_tri} triangles")
        if self.normals is not None and not np.isfinite(self.normals).all():
            self.normals = np.where(np.isfinite(self.normals), self.normals, 0.0).astype(np.float32)


@dataclass
class Placements:
    """Copies of prototypes: copy i is prototypes[proto[i]] moved by world[i] (world = M p + t, rows of M | t)."""
    prototypes: list           # of Prototype
    proto: np.ndarray          # (N,) int32 prototype per copy
    world: np.ndarray          # (N, 3, 4) float32 world_from_object per copy

    def __post_init__(self):
        self.proto = np.asarray(self.proto, np.int32).reshape(-1)
        self.world = np.asarray(self.world, np.float32).reshape(-1, 3, 4)
        if len(self.world) != len(self.proto):
            raise ValueError(f"{len(self.world)} matrices for {len(self.proto)} placements")
        if len(self.proto) and (self.proto.min() < 0 or self.proto.max() >= len(self.prototypes)):
            raise ValueError("placement of a prototype out of range")
        for k, p in enumerate(self.prototypes):
            p.check(k)

    @property
    def n_triangles(self):
        """Triangles the copies would make in world space (what flattening them would write)."""
        sizes = np.array([len(p.triangles) for p in self.prototypes], np.int64)
        return int(sizes[self.proto].sum()) if len(self.proto) else 0

    def materials(self):
        """(K,) int64 the material rows the prototypes that have copies use."""
        used = np.unique(self.proto)
        rows = [np.unique(self.prototypes[p].material_idx) for p in used]
        return np.unique(np.concatenate(rows)) if rows else np.zeros(0, np.int64)

    def subset(self, keep):
        """The placements of the prototypes where keep (P,) bool, the prototype list unchanged; None if none."""
        rows = np.flatnonzero(np.asarray(keep, bool)[self.proto])
        return Placements(self.prototypes, self.proto[rows], self.world[rows]) if len(rows) else None


def place(prototypes, proto, world, tick=None, chunk=CHUNK_TRIANGLES):
    """The placements (proto (N,), world (N, 3, 4) float32) written out in world space, in their order, as a dict of
    positions (V, 3) float64, triangles (T, 3) int64, material_idx (T,) int64, normals (T, 3, 3) float32 or None,
    object_index (T,) float64, uvs (T, 3, 2) float32 or None and attributes (name -> (T, 3, k) float32, or None);
    None if there are none. Each prototype is transformed for a batch of its copies at once (broadcast over
    (k, V, 3)). ``tick(message)`` is called before each batch (the exporter's progress and test_break)."""
    if len(proto) == 0:
        return None
    n_vert = np.array([len(m.positions) for m in prototypes], np.int64)[proto]
    n_tri = np.array([len(m.triangles) for m in prototypes], np.int64)[proto]
    v_off, t_off = np.cumsum(n_vert) - n_vert, np.cumsum(n_tri) - n_tri
    used = np.unique(proto)
    smooth = any(prototypes[p].normals is not None for p in used)
    textured = any(prototypes[p].uvs is not None for p in used)
    V, T = int(n_vert.sum()), int(n_tri.sum())
    out = dict(positions=np.empty((V, 3)), triangles=np.empty((T, 3), np.int64), material_idx=np.empty(T, np.int64),
               normals=np.empty((T, 3, 3), np.float32) if smooth else None, object_index=np.empty(T),
               uvs=np.empty((T, 3, 2), np.float32) if textured else None, attributes=None)
    widths = {}
    for p in used:
        for name, values in (prototypes[p].corners or {}).items():
            widths[name] = max(widths.get(name, 0), values.shape[2])
    if widths:
        out["attributes"] = {name: np.zeros((T, 3, k), np.float32) for name, k in widths.items()}
    order = np.argsort(proto, kind="stable")
    bounds = np.searchsorted(proto[order], used, side="right")
    done, total = 0, len(proto)
    for p, lo, hi in zip(used, np.r_[0, bounds[:-1]], bounds):
        mesh = prototypes[p]
        step = max(1, chunk // max(len(mesh.triangles), 1))
        for c0 in range(lo, hi, step):
            if tick is not None:
                tick(lambda: f"Exporting: placing {total:,} instances, {100 * done // total} %")
            idx = order[c0:min(c0 + step, hi)]
            _place_batch(mesh, world[idx].astype(np.float64), v_off[idx], t_off[idx], out)
            done += len(idx)
    return out


def _place_batch(mesh, m, v_off, t_off, out):
    """Write k copies of one prototype (world matrices m (k, 3, 4) float64, first vertex and triangle rows v_off,
    t_off (k,)) into ``out``: per copy the same arithmetic as one 2-D product each, so the same bits.
    Consecutive copies (the usual case) are written in place, without temporaries."""
    k, nv, nt = len(m), len(mesh.positions), len(mesh.triangles)
    linear = m[:, :, :3]
    co = mesh.positions.astype(np.float64)
    if k == 1 or (np.all(np.diff(v_off) == nv) and np.all(np.diff(t_off) == nt)):
        v_rows, t_rows = slice(v_off[0], v_off[0] + k * nv), slice(t_off[0], t_off[0] + k * nt)
        pos = out["positions"][v_rows].reshape(k, nv, 3)
        np.matmul(co, linear.transpose(0, 2, 1), out=pos)
        pos += m[:, None, :, 3]
        np.add(mesh.triangles, v_off[:, None, None], out=out["triangles"][t_rows].reshape(k, nt, 3))
    else:                               # copies of several prototypes interleaved: scatter
        v_rows = (v_off[:, None] + np.arange(nv)).ravel()
        t_rows = (t_off[:, None] + np.arange(nt)).ravel()
        pos = np.matmul(co, linear.transpose(0, 2, 1)) + m[:, None, :, 3]                # (k, V, 3)
        out["positions"][v_rows] = pos.reshape(-1, 3)
        out["triangles"][t_rows] = (mesh.triangles + v_off[:, None, None]).reshape(-1, 3)
    out["material_idx"][t_rows] = np.tile(mesh.material_idx, k)
    out["object_index"][t_rows] = mesh.object_index
    if out["normals"] is not None:      # flat meshes beside smooth ones: their corners take the face normal
        out["normals"][t_rows] = (face_normals(pos, mesh.triangles) if mesh.normals is None
                                  else transform_normals(mesh.normals, linear)).reshape(-1, 3, 3)
    if out["uvs"] is not None:
        out["uvs"][t_rows] = 0.0 if mesh.uvs is None else np.broadcast_to(mesh.uvs, (k, nt, 3, 2)).reshape(-1, 3, 2)
    for name, values in (mesh.corners or {}).items():
        w = values.shape[2]
        if name.startswith("tangent:"):         # object-space directions: by the linear part, the sign by its det
            values = _transform_tangents(values, linear)
        out["attributes"][name][t_rows, :, :w] = np.broadcast_to(values, (k, nt, 3, w)).reshape(-1, 3, w)


def _transform_tangents(values, linear):
    """Object-space corner tangents (T, 3, 4: unit direction, bitangent sign) to world space for each ``linear``
    (k, 3, 3): (k, T, 3, 4), the direction mapped and renormalised, the sign times sign(det) (a mirroring
    instance: the world-space cross product n x t turns with the handedness, the object-space one did not)."""
    t = np.einsum("kij,tcj->ktci", linear, values[..., :3].astype(np.float64))
    length = np.sqrt(np.einsum("ktci,ktci->ktc", t, t))[..., None]
    t = np.where(length > 0.0, t / np.where(length > 0.0, length, 1.0), 0.0)
    det = np.sign(np.linalg.det(linear))[:, None, None, None]
    sign = np.broadcast_to(values[None, ..., 3:], t.shape[:3] + (1,)) * np.where(det == 0.0, 1.0, det)
    return np.concatenate([t, sign], axis=-1).astype(np.float32)


def transform_normals(normals, linear):
    """Object-space unit normals (T, 3, 3) to world space by the inverse transpose of each ``linear`` (k, 3, 3)
    float64: (k, T, 3, 3) float32 of unit length. A rotation with uniform scale keeps their lengths equal, so one
    scalar renormalises them; a singular matrix (a zero scale: the geometry is flat anyway) leaves them as they are
    (also below about 1e-100, where the determinant underflows)."""
    inverse = np.broadcast_to(np.eye(3), linear.shape).copy()
    invertible = np.linalg.det(linear) != 0.0
    if invertible.any():
        inverse[invertible] = np.linalg.inv(linear[invertible])
    normal_matrix = inverse.transpose(0, 2, 1)
    n = np.matmul(normals.reshape(-1, 3), inverse.astype(np.float32))                              # (k, 3T, 3)
    gram = np.matmul(normal_matrix, normal_matrix.transpose(0, 2, 1))
    scale2 = gram[:, 0, 0]
    uniform = (scale2 > 0.0) & np.isclose(gram, scale2[:, None, None] * np.eye(3), rtol=1e-6, atol=0.0).all((1, 2))
    if uniform.any():
        n[uniform] /= np.sqrt(scale2[uniform]).astype(np.float32)[:, None, None]
    if not uniform.all():
        rest = n[~uniform]
        length = np.sqrt(np.einsum("kij,kij->ki", rest, rest))[..., None]
        rest /= np.where(length > 0.0, length, 1.0)
        n[~uniform] = rest
    return n.reshape(len(linear), -1, 3, 3)


def face_normals(positions, tri):
    """(k, T, 3, 3) float32: each triangle's unit geometric normal at its three corners (flat shading), for the
    world positions (k, V, 3) of k copies of one mesh."""
    v = positions[:, tri].reshape(-1, 3, 3)
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = (n / np.where(length > 0.0, length, 1.0)).astype(np.float32)
    return np.repeat(n[:, None, :], 3, axis=1).reshape(len(positions), -1, 3, 3)
