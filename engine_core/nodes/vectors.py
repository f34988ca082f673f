"""Normal and view-dependent kernels: Fresnel, Layer Weight, Normal Map, Bump (Cycles' svm_node_fresnel,
svm_node_layer_weight, svm_node_normal_map, svm_node_set_bump).

Every normal here is world space and unit; ``ctx.normal`` is the shading normal on the ray's side (context.py),
which the maps perturb and fall back to (a zero-length result, a mesh without tangents). The output ``normal`` of a
program replaces the shading normal before the BSDF frame is built (integrators/shading.py), which also bends it
for glossy lobes as Cycles' closures do (ensure_valid_specular_reflection), so no kernel here does.

Bump as Cycles differences it: the height at P, P + w dP T and P + w dP B, where dP is the ray cone's width at the
hit (Cycles' compact ray differential: the camera's per-pixel spread times the path's length, integrators/path.py),
w the node's Filter Width (1 on Blender 4.2, which has none: the whole footprint) and (T, B) the orthonormal basis of
the triangle's plane that Cycles' differential_from_compact takes (its classic make_orthonormals of Ng: T along
(1, 1, 1) x Ng; measured: Duff et al.'s basis, which Cycles uses elsewhere, differs on heights that are not
symmetric in the two axes, tests/addon/test_nodes_normals.py). The height's own sub-program runs three
times, on the hit and on two views of it shifted within the triangle's plane (ShiftedContext: position and
barycentric weights move together, so positions, UV maps, attributes, Generated and Object coordinates follow).
A height that varies within the step (bands finer than a pixel) is differenced as Cycles does, not at the point;
where rays carry no cones (core tests calling radiance without them) the step is EPS: the gradient at the point.
"""
import numpy as np

from ..vec import take
from .context import HitContext
from .expr import kernel

EPS = 1e-4          # m: the bump's step without ray cones, scaled up with |P| beyond 1 km (float64 positions)


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def _safe_normalize(v):
    """v / |v|, and 0 where |v| is 0 or not finite."""
    length = np.sqrt(_dot(v, v))
    good = np.isfinite(length) & (length > 0.0)
    return np.where(good[:, None], v / np.where(good, length, 1.0)[:, None], 0.0)


def _vectors(value, n):
    return np.broadcast_to(np.asarray(value, np.float64), (n, 3))


def _floats(value, n):
    return np.broadcast_to(np.asarray(value, np.float64), (n,))


def fresnel_dielectric_cos(cos_i, eta):
    """Unpolarised Fresnel reflectance of a dielectric interface of relative IOR eta at |cos_i| (1 under total
    internal reflection): (N,) float64."""
    c = np.abs(cos_i)
    g2 = eta * eta - 1.0 + c * c
    tir = g2 <= 0.0
    g = np.sqrt(np.where(tir, 1.0, g2))
    A = (g - c) / (g + c)
    B = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
    return np.where(tir, 1.0, 0.5 * A * A * (1.0 + B * B))


@kernel("fresnel", reads_hit=True)
def fresnel(ctx, ior, normal):
    """Fresnel node: the dielectric reflectance for wo about ``normal`` with eta = max(IOR, 1e-5), inverted on a
    back face (the ray leaves the medium). (N,) in [0, 1]."""
    eta = np.maximum(_floats(ior, ctx.n), 1e-5)
    eta = np.where(ctx.backfacing > 0.0, 1.0 / eta, eta)
    return fresnel_dielectric_cos(_dot(ctx.incoming, _vectors(normal, ctx.n)), eta)


@kernel("layer_weight", reads_hit=True)
def layer_weight(ctx, blend, normal, output):
    """Layer Weight node. 'Fresnel': the dielectric reflectance with eta = 1 / max(1 - Blend, 1e-5) (inverted on
    a back face). 'Facing': 1 - |wo.N|^p with p = 2 Blend below 1/2, 1 / (2 (1 - Blend)) above (Blend clamped to
    [0, 1 - 1e-5]; p = 1 at exactly 1/2). (N,) in [0, 1]."""
    blend = _floats(blend, ctx.n)
    cos = _dot(ctx.incoming, _vectors(normal, ctx.n))
    if output == "Fresnel":
        eta = np.maximum(1.0 - blend, 1e-5)
        eta = np.where(ctx.backfacing > 0.0, eta, 1.0 / eta)
        return fresnel_dielectric_cos(cos, eta)
    b = np.clip(blend, 0.0, 1.0 - 1e-5)
    power = np.where(b < 0.5, 2.0 * b, 0.5 / (1.0 - b))
    f = np.abs(cos)
    return 1.0 - np.where(blend == 0.5, f, f ** power)


def _finish(ctx, N, strength):
    """A map's normal N (N, 3) on the ray's side blended toward the shading normal by Strength (Cycles:
    normalize(ns + (N - ns) max(strength, 0)) unless strength is exactly 1); zero-length results keep ns."""
    ns = ctx.normal
    s = _floats(strength, ctx.n)
    mixed = _safe_normalize(ns + (N - ns) * np.maximum(s, 0.0)[:, None])
    N = np.where((s == 1.0)[:, None], N, mixed)
    zero = ~(_dot(N, N) > 0.0)
    return np.where(zero[:, None], ns, N)


def tangent_frame(ctx, name):
    """The interpolated (unnormalised) MikkTSpace tangent (N, 3), world space, and bitangent sign (N,) of the UV
    map ``name`` ("tangent:<map>", mesh export), and where the mesh has them (N,) bool."""
    t4 = ctx.corner_attribute(name, 4)
    tangent, sign = t4[:, :3], t4[:, 3]
    return tangent, sign, _dot(tangent, tangent) > 0.0


@kernel("normal_map.tangent", reads_hit=True)
def normal_map_tangent(ctx, color, strength, name):
    """Normal Map node, tangent space: c = 2 color - 1 in the frame (T, sign n x T, n) of the interpolated tangent T
    and the surface's own normal n (the smooth normal, or the facet's on a flat face; not yet flipped to the ray's
    side), normalised, then flipped on a back face and blended by Strength. Meshes without tangents (no such UV
    map, n-gons) keep the shading normal. (N, 3) unit, world space.

    The frame is built in world space from world-space tangents and normals (Cycles builds it in object space and
    transforms the result): the same under rotation, uniform scale and mirroring (the sign carries det), not
    under non-uniform scale. n is the normalised smooth normal (Cycles' is unnormalised: a relative difference of
    the order of 1 - |n| ~ 1e-3 on a 64-segment sphere)."""
    c = 2.0 * (_vectors(color, ctx.n) - 0.5)
    back = ctx.backfacing > 0.0
    n = np.where(back[:, None], -ctx.normal, ctx.normal)               # the mesh's own side
    tangent, sign, has = tangent_frame(ctx, name)
    B = sign[:, None] * np.cross(n, tangent)
    N = _safe_normalize(c[:, 0:1] * tangent + c[:, 1:2] * B + c[:, 2:3] * n)
    N = np.where(back[:, None], -N, N)
    N = np.where(has[:, None], N, ctx.normal)
    return _finish(ctx, N, strength)


@kernel("normal_map.space", reads_hit=True)
def normal_map_space(ctx, color, strength, space):
    """Normal Map node, object and world space: c = 2 color - 1 (Blender Object/World: y and z negated) as a normal
    of object space (mapped by the normal transform) or world space, normalised, flipped on a back face and
    blended by Strength. (N, 3) unit, world space."""
    c = 2.0 * (_vectors(color, ctx.n) - 0.5)
    if space in {'BLENDER_OBJECT', 'BLENDER_WORLD'}:
        c = c * np.array([1.0, -1.0, -1.0])
    if space in {'OBJECT', 'BLENDER_OBJECT'}:
        linear = ctx.instance_field("object_from_world")[:, :, :3]    # world_from_object^-1: its transpose maps normals
        c = np.einsum("nji,nj->ni", linear, c)
    N = _safe_normalize(c)
    N = np.where((ctx.backfacing > 0.0)[:, None], -N, N)
    return _finish(ctx, N, strength)


class ShiftedContext(HitContext):
    """The hits of ``base`` moved by dP (N, 3) within their triangles' planes: position P + dP and barycentric
    weights moved by the (b1, b2) that solve dP = db1 e1 + db2 e2 (least squares; e1, e2 the triangle's edges), so
    every interpolated attribute moves with the position (linear extrapolation past an edge). Normals, the ray
    and the instance stay those of the hit, as in Cycles' bump evaluation."""

    def __init__(self, base, dP):
        super().__init__(base.scene, base.si, base.rows)
        self.base, self.dP = base, dP

    @property
    def position(self):
        return self.cached("P", lambda: self.base.position + self.dP)

    @property
    def normal(self):
        return self.base.normal

    @property
    def barycentrics(self):
        def make():
            e1, e2 = _edges(self.base)
            a, b, c = _dot(e1, e1), _dot(e1, e2), _dot(e2, e2)
            r1, r2 = _dot(e1, self.dP), _dot(e2, self.dP)
            det = a * c - b * b
            ok = det > 0.0
            det = np.where(ok, det, 1.0)
            d1 = np.where(ok, (c * r1 - b * r2) / det, 0.0)[:, None]
            d2 = np.where(ok, (a * r2 - b * r1) / det, 0.0)[:, None]
            b0, b1, b2 = self.base.barycentrics
            return b0 - d1 - d2, b1 + d1, b2 + d2
        return self.cached("bary", make)


def _edges(ctx):
    """The hits' triangle edges v1 - v0, v2 - v0 (N, 3) float64 (the accelerator's vertices of the scene triangle)."""
    def make():
        accel = ctx.scene.accel
        embree = np.clip(np.searchsorted(accel.tri_idx, ctx.prim), 0, max(len(accel.tri_idx) - 1, 0))
        v = take(accel.vertices, embree).astype(np.float64)
        return v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    return ctx.cached("edges", make)


def _plane_basis(ng):
    """The orthonormal (T, B) of the plane of unit ng (N, 3) in which Cycles lays a compact ray differential
    (differential_from_compact): T = normalize((1, 1, 1) x ng), or normalize((-1, 1, 1) x ng) where ng's three
    components are equal, and B = ng x T."""
    x, y, z = ng[:, 0], ng[:, 1], ng[:, 2]
    equal = (x == y) & (x == z)
    T = np.stack([z - y, np.where(equal, x + z, x - z), np.where(equal, -y - x, y - x)], axis=1)
    T = T / np.sqrt(_dot(T, T))[:, None]
    return T, np.cross(ng, T)


@kernel("bump", reads_hit=True)
def bump(ctx, strength, distance, normal, filter_width, height, invert):
    """Bump node: the normal of the surface displaced by Distance * height along ``normal`` (Cycles'
    svm_node_set_bump with dPdx = s T, dPdy = s B in the triangle's plane, s = Filter Width * footprint, or EPS
    without ray cones; a zero step leaves N, as Cycles' zero determinant does): with Rx = dPdy x N, Ry = N x dPdx,
    det = dPdx . Rx and the surface gradient g = (h_x - h) Rx + (h_y - h) Ry, N' = normalize(|det| N - d sign(det) g)
    (d = -Distance when inverted), then normalize(s N' + (1 - s) N) for s = max(Strength, 0); a degenerate N' keeps
    N. ``height`` is the compiled Program of the Height input, run at the hit and at the two shifted views.
    (N, 3) unit, world space."""
    n = ctx.n
    N = _vectors(normal, n)
    T, B = _plane_basis(ctx.true_normal)
    if ctx.footprint is None:
        step = EPS * np.maximum(1.0, 1e-3 * np.max(np.abs(ctx.position), axis=1))
    else:
        step = np.maximum(_floats(filter_width, n), 0.0) * ctx.footprint
    dPdx, dPdy = step[:, None] * T, step[:, None] * B
    h = [height.run(c)["h"] for c in (ctx, ShiftedContext(ctx, dPdx), ShiftedContext(ctx, dPdy))]
    Rx, Ry = np.cross(dPdy, N), np.cross(N, dPdx)
    det = _dot(dPdx, Rx)
    grad = (h[1] - h[0])[:, None] * Rx + (h[2] - h[0])[:, None] * Ry
    d = _floats(distance, n) * (-1.0 if invert else 1.0)
    out = _safe_normalize(np.abs(det)[:, None] * N - (d * np.sign(det))[:, None] * grad)
    s = np.maximum(_floats(strength, n), 0.0)[:, None]
    blended = _safe_normalize(s * out + (1.0 - s) * N)
    good = (_dot(out, out) > 0.0) & (_dot(blended, blended) > 0.0)
    return np.where(good[:, None], blended, N)
