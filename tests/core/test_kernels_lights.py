"""The compiled light table (engine_core/kernels/lights*.py) against the NumPy one (lights/selection.py) on the same
inputs and uniform numbers, row by row, for every light kind and for textured emitters' cells; and a chi-square of
the compiled sampling against its own pdf (an area light, a rotated world image, a textured emitter's cells) with
negative controls."""
import numpy as np
import pytest

pytest.importorskip("numba")

from chi2 import chi2_cells, chi2_directions, chi2_quantile                 # noqa: E402
from engine_core.accel import Accel                                         # noqa: E402
from engine_core.kernels import lights as KL                                # noqa: E402
from engine_core.kernels import vec3                                        # noqa: E402
from engine_core.kernels.jit import loop                                  # noqa: E402
from engine_core.lights import mesh_emitters, selection                     # noqa: E402
from engine_core.lights import world as world_light                         # noqa: E402
from engine_core.lights.light_set import (AREA, POINT, RECTANGLE, SPOT, SUN, LightSet, blender_light,  # noqa: E402
                                          make_light)

RTOL = 1e-9          # relative, for pdf, Li, dist (see _close for the few ill-conditioned rows)
ATOL_WI = 1e-9       # unit directions


# --- row loops (one compiled signature each) ---------------------------------------------------------------------

@loop
def _sample_rows(la, p, u, wi, dist, target, Li, pdf, delta, source, emitter, bary):
    for i in range(p.shape[0]):
        w, t, y, L, q, dl, s, e = KL.sample(la, vec3.row(p, i), u[i, 0], u[i, 1], u[i, 2])
        vec3.store(wi, i, w)
        vec3.store(target, i, y)
        vec3.store(Li, i, L)
        dist[i], pdf[i], delta[i], source[i] = t, q, dl, s
        emitter[i], bary[i, 0], bary[i, 1] = e


@loop
def _escaped_rows(la, d, Le, pdf, sun_Le, sun_pdf):
    for i in range(d.shape[0]):
        L, q = KL.world_escaped(la, vec3.row(d, i))
        vec3.store(Le, i, L)
        pdf[i] = q
        for k in range(KL.n_suns(la)):
            L, q = KL.sun_escaped(la, k, vec3.row(d, i))
            for c in range(3):
                sun_Le[i, k, c] = L[c]
            sun_pdf[i, k] = q


@loop
def _crossed_rows(la, o, d, t_surface, camera, first, Le, sum_Le, n_hit):
    for i in range(o.shape[0]):
        k, L = KL.first_crossed(la, vec3.row(o, i), vec3.row(d, i), t_surface[i], camera)
        first[i] = k
        vec3.store(Le, i, L)
        total = (0.0, 0.0, 0.0)
        for j in range(KL.n_hittable(la)):
            hit, L = KL.light_crossed(la, j, vec3.row(o, i), vec3.row(d, i), t_surface[i], camera)
            if hit:
                n_hit[i] += 1
                total = vec3.add(total, L)
        vec3.store(sum_Le, i, total)


@loop
def _crossed_pdf_rows(la, k, o, d, out):
    for i in range(o.shape[0]):
        out[i] = KL.light_crossed_pdf(la, k[i], vec3.row(o, i), vec3.row(d, i))


@loop
def _emitter_pdf_rows(la, prim, dist2, n_y, wi, b1, b2, out):
    for i in range(prim.shape[0]):
        out[i] = KL.emitter_pdf(la, prim[i], dist2[i], vec3.row(n_y, i), vec3.row(wi, i), b1[i], b2[i])


@loop
def _casts_rows(la, source, out):
    for i in range(source.shape[0]):
        out[i] = KL.casts_shadow(la, source[i])


def compiled_sample(la, p, u):
    n = len(p)
    out = (np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n), np.zeros(n, bool),
           np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros((n, 2)))
    _sample_rows(la, np.ascontiguousarray(p, np.float64), np.ascontiguousarray(u, np.float64), *out)
    return dict(zip(("wi", "dist", "target", "Li", "pdf", "is_delta", "source", "emitter", "bary"), out))


def compiled_emitter_pdf(la, prim, dist2, n_y, wi, b1=None, b2=None):
    out = np.zeros(len(prim))
    zero = np.zeros(len(prim), np.float32)
    _emitter_pdf_rows(la, np.ascontiguousarray(prim, np.int64), np.ascontiguousarray(dist2, np.float64),
                      np.ascontiguousarray(n_y, np.float64), np.ascontiguousarray(wi, np.float64),
                      zero if b1 is None else np.ascontiguousarray(b1, np.float32),
                      zero if b2 is None else np.ascontiguousarray(b2, np.float32), out)
    return out


def compiled_pdf(la, k, o, d):
    out = np.zeros(len(d))
    _crossed_pdf_rows(la, np.broadcast_to(np.int64(k), len(d)).copy(), np.ascontiguousarray(o, np.float64),
                      np.ascontiguousarray(d, np.float64), out)
    return out


# --- scenes --------------------------------------------------------------------------------------------------------

def _rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _matrix(position, rotation=np.eye(3), scale=(1.0, 1.0, 1.0)):
    m = np.eye(4)
    m[:3, :3] = np.asarray(rotation) @ np.diag(scale)
    m[:3, 3] = position
    return m


def _lights():
    """Every kind: delta point, sphere, soft disk, spots (elliptic, hard, sphere), suns, area shapes and spreads."""
    down = _rotation([1, 0.3, 0], 0.4)
    rows = [
        make_light(POINT, [5.0, 4.0, 3.0], _matrix([0, 0, 2])),
        make_light(POINT, [2.0, 2.0, 1.0], _matrix([1, 0, 1.5]), radius=0.3, soft_falloff=False),
        make_light(POINT, 3.0, _matrix([-1, 0.5, 1.2]), radius=0.2, soft_falloff=True),
        make_light(SPOT, 4.0, _matrix([0.5, -1, 2], down, (1.0, 2.0, 1.0)), radius=0.1, spot_size=1.0,
                   spot_blend=0.3),
        make_light(SPOT, 6.0, _matrix([-0.5, -0.5, 2.5], _rotation([0, 1, 0], 0.2)), spot_size=0.8, spot_blend=0.0),
        make_light(SUN, [1.0, 0.9, 0.8], _matrix([0, 0, 0], _rotation([1, 1, 0], 0.5))),
        blender_light("SUN", [3.0, 3.0, 3.0], _matrix([0, 0, 0], _rotation([0, 1, 0], -0.6)),
                      sun_angle=np.radians(10.0)),
        blender_light("AREA", [40.0, 40.0, 40.0], _matrix([0, 0, 3], down), shape="SQUARE", size=1.0),
        blender_light("AREA", [30.0, 20.0, 10.0], _matrix([1.5, 1, 2], _rotation([0, 1, 0], 0.5)),
                      shape="RECTANGLE", size=2.0, size_y=0.5, spread=np.radians(60)),
        blender_light("AREA", [20.0, 20.0, 20.0], _matrix([-1.5, 1, 2.2]), shape="DISK", size=0.8),
        blender_light("AREA", [25.0, 25.0, 25.0], _matrix([-1, -1.5, 2], _rotation([1, 0, 0], -0.3),
                                                           (1.0, 1.5, 1.0)), shape="ELLIPSE", size=1.5,
                      size_y=0.4, spread=np.radians(120)),
        blender_light("AREA", [10.0, 10.0, 10.0], _matrix([2, -2, 1.8]), shape="RECTANGLE", size=1.0, size_y=0.6,
                      spread=0.0),
        make_light(SPOT, 2.0, _matrix([0, 2, 1.5], _rotation([1, 0, 0], -0.7)), radius=0.25, soft_falloff=False,
                   spot_size=1.4, spot_blend=0.6),
    ]
    lights = LightSet.concatenate(rows)
    lights.visible_camera[1] = False
    lights.use_mis[9] = False
    lights.cast_shadow[2] = False
    return lights


def _image(h=8, w=16, seed=3):
    g = np.random.default_rng(seed)
    img = g.gamma(0.7, size=(h, w, 3))
    img[2:4, 5:8] *= 40.0                          # a bright patch
    img[h - 1:, :] = 0.0                           # a black band at the bottom pole
    return img


MAP = _rotation([0.3, -0.5, 1.0], 0.9) @ np.diag([1.0, 1.3, 0.8])   # a rotation with a scale: the Jacobian


def _emitters():
    g = np.random.default_rng(5)
    tri = g.normal(size=(12, 3, 3)) * 0.7 + np.array([0.0, 0.0, -0.5])
    positions = tri.reshape(-1, 3)
    accel = Accel(positions, np.arange(len(positions)).reshape(-1, 3), origin=np.zeros(3))
    emission = np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 2.0], [6.0, 0.5, 0.2]])
    material_idx = np.array([1, 0, 2, 1, 0, 0, 2, 1, 0, 2, 0, 1])
    return accel, mesh_emitters.build(accel, material_idx, emission)


@pytest.fixture(scope="module")
def scenes():
    return build_scenes()


def build_scenes():
    """(name, accel, LightTable, LightArrays) for worlds image+map, constant, image alone and black."""
    accel, em = _emitters()
    no_em = mesh_emitters.EmitterTable(np.zeros(0, np.int64), np.zeros(0), np.zeros(len(accel.tri_idx)),
                                       np.zeros((len(accel.tri_idx), 3)))
    worlds = {"image+map": world_light.build_world([0, 0, 0], _image(), map_from_world=MAP),
              "constant": world_light.build_world([0.5, 0.6, 0.7]),
              "image": world_light.build_world([0, 0, 0], _image(6, 12, seed=4)),
              "black": world_light.build_world([0, 0, 0])}
    out = []
    for name, world in worlds.items():
        lights = LightSet.empty() if name == "image" else _lights()
        table = selection.build(no_em if name == "black" else em, lights, world, scene_radius=3.0)
        out.append((name, accel, table, KL.pack_lights(table, accel)))
    return out


def _points(lights, g):
    """Shading points: a box around the lights, points on each area light's plane, behind and in front of spots,
    inside spheres, at light centres, far away."""
    pts = [g.uniform(-3, 3, (600, 3)), g.normal(size=(100, 3)) * 1e4]
    for k in range(len(lights)):
        c, f = lights.position[k], lights.frame[k]
        if lights.kind[k] == AREA:
            a, b = g.uniform(-1, 1, (2, 40))
            on = c + np.outer(a * lights.size_u[k], f[:, 0]) + np.outer(b * lights.size_v[k], f[:, 1])
            if np.array_equal(f, np.eye(3)):         # exactly on the plane (height 0 in any rounding)
                pts.append(np.column_stack([on[:, :2], np.full(len(on), c[2])]))
            # just off it, either side (a rotated plane's own points have a height of rounding noise's sign)
            pts.append(on + np.outer(g.choice([-1e-6, 1e-6], len(on)), f[:, 2]))
        if lights.kind[k] in (POINT, SPOT):
            pts.append(c + np.outer(g.uniform(0.1, 2, 30), f[:, 2]))        # behind a spot (light goes along -z)
            pts.append(c - np.outer(g.uniform(0.1, 2, 30), f[:, 2]))        # in front
            r = lights.radius[k]
            pts.append(c + g.normal(size=(20, 3)) * 0.4 * r)                # inside the sphere (or disk) radius
            pts.append(c[None])
    return np.concatenate(pts)


def _u_per_entry(table, n_points, g):
    """(n_points * (K + 2), 3) uniforms: every point draws once from each entry of the table's CDF."""
    cdf = table.cdf
    lo = np.concatenate([[0.0], cdf[:-1]])
    live = np.flatnonzero(cdf - lo > 0)
    n = n_points * len(live)
    entry = np.tile(live, n_points)
    u_select = lo[entry] + (cdf[entry] - lo[entry]) * g.uniform(0, 1, n)
    return np.column_stack([u_select, g.uniform(0, 1, (n, 2))]), np.repeat(np.arange(n_points), len(live))


def _close(a, b, rtol, name, atol=0.0):
    """Assert |a - b| <= atol + rtol |b| elementwise (inf and NaN must agree exactly); returns the worst ratio."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    fin = np.isfinite(a) & np.isfinite(b)
    assert np.all(same | fin), (name, a[~(same | fin)][:5], b[~(same | fin)][:5])
    with np.errstate(invalid="ignore"):
        err = np.where(same, 0.0, np.abs(a - b) / (atol + rtol * np.abs(b) + 1e-300))
    worst = float(err.max()) if err.size else 0.0
    assert worst <= 1.0, (name, worst, np.unravel_index(np.argmax(err), err.shape))
    return worst


def _pdf_rtol(table, source, pdf):
    """RTOL, and for area lights sampled by solid angle (pdf = 1 / S) far away, where S is a sum of four angles
    near +-pi/2 that cancels to S << 1 sr in either implementation, an absolute error of 64 ulps of 1 sr in S:
    relative 64 eps / S = 64 eps pdf / p_light."""
    rtol = np.full(len(pdf), RTOL)
    if len(table.lights):
        area = (source >= 0) & (table.lights.kind[np.maximum(source, 0)] == AREA)
        p_light = table.p_lights[np.maximum(source, 0)]
        rtol = np.where(area, RTOL + 64 * np.finfo(float).eps * pdf / np.where(area, p_light, 1.0), rtol)
    return rtol


# --- agreement with NumPy --------------------------------------------------------------------------------------------

def test_sample_matches_numpy(scenes):
    g = np.random.default_rng(11)
    for name, accel, table, la in scenes:
        p0 = _points(table.lights, g)
        u, row = _u_per_entry(table, len(p0), g)
        p = p0[row]
        ref = table.sample(accel, p, u[:, 0], u[:, 1:])
        got = compiled_sample(la, p, u)
        assert np.array_equal(got["source"], ref.source), name
        assert np.array_equal(got["is_delta"], ref.is_delta), name
        assert np.array_equal(got["pdf"] > 0, ref.pdf > 0), name
        _close(got["wi"], ref.wi, 0.0, name + " wi", atol=ATOL_WI)
        _close(got["pdf"], ref.pdf, _pdf_rtol(table, ref.source, ref.pdf), name + " pdf")
        _close(got["Li"], ref.Li, RTOL, name + " Li", atol=1e-300)
        _close(got["dist"], ref.dist, RTOL, name + " dist", atol=1e-12)
        _close(got["target"], ref.target, 2.0 ** -23, name + " target")      # float32-rounded: one ulp
        assert np.all(got["emitter"] == -1), name                           # no textured emitter here
        for source in np.unique(ref.source):                                # every source was drawn, some lit
            assert (ref.pdf[ref.source == source] > 0).any() or source == KL.GROUP_WORLD, (name, source)


def test_escaped_matches_numpy(scenes):
    g = np.random.default_rng(12)
    for name, accel, table, la in scenes:
        d = g.normal(size=(3000, 3))
        suns = np.flatnonzero((table.lights.kind == SUN) & (table.lights.sun_half_angle > 0)) \
            if len(table.lights) else []
        for s in suns:                                  # directions inside and just around each sun's cone
            axis = table.lights.frame[s][:, 2]
            d = np.concatenate([d, axis + g.normal(size=(500, 3)) * table.lights.sun_half_angle[s]])
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        n, S = len(d), int(KL.n_suns(la))
        Le, pdf, sun_Le, sun_pdf = np.zeros((n, 3)), np.zeros(n), np.zeros((n, S, 3)), np.zeros((n, S))
        _escaped_rows(la, d, Le, pdf, sun_Le, sun_pdf)
        seen = table.escaped(d)
        if seen.world is None:
            assert not Le.any() and not pdf.any(), name
        else:
            _close(Le, seen.world, RTOL, name + " world Le", atol=1e-300)
            _close(pdf, seen.world_pdf(), RTOL, name + " world pdf")
        assert S == len(seen.suns), name
        for j, (index, L) in enumerate(seen.suns):
            assert KL.sun_light(la, j) == index
            assert np.array_equal(sun_Le[:, j], L), name
            _close(sun_pdf[:, j], seen.sun_pdf(index), RTOL, name + " sun pdf")
            assert (sun_pdf[:, j] > 0).sum() > 100


def _rays_at_lights(lights, hittable, g):
    """Rays aimed at each hittable light (through its extent, some from behind) plus random rays."""
    o, d = [g.uniform(-3, 3, (1500, 3))], [g.normal(size=(1500, 3))]
    for k in hittable:
        c, f = lights.position[k], lights.frame[k]
        ext = max(lights.size_u[k], lights.size_v[k]) if lights.kind[k] == AREA else lights.radius[k]
        origin = g.uniform(-3, 3, (400, 3))
        aim = c + g.normal(size=(400, 3)) * 0.6 * ext
        if lights.kind[k] == AREA:
            aim = c + np.outer(g.uniform(-0.6, 0.6, 400) * lights.size_u[k], f[:, 0]) \
                + np.outer(g.uniform(-0.6, 0.6, 400) * lights.size_v[k], f[:, 1])
        o.append(origin)
        d.append(aim - origin)
    o, d = np.concatenate(o), np.concatenate(d)
    return o, d / np.linalg.norm(d, axis=1, keepdims=True)


def test_crossed_matches_numpy(scenes):
    g = np.random.default_rng(13)
    for name, accel, table, la in scenes:
        H = int(KL.n_hittable(la))
        hittable = [int(KL.hittable_light(la, k)) for k in range(H)]
        assert sorted(hittable) == list(np.flatnonzero(selection.analytic.hittable(table.lights))), name
        assert (H > 0) == table.hittable
        if H == 0:
            continue
        o, d = _rays_at_lights(table.lights, hittable, g)
        n = len(o)
        t_surface = np.where(g.uniform(0, 1, n) < 0.6, np.inf, g.uniform(0.5, 6, n))
        for camera in (False, True):
            first, Le, sum_Le, n_hit = np.zeros(n, np.int64), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, np.int64)
            _crossed_rows(la, o, d, t_surface, camera, first, Le, sum_Le, n_hit)
            ref = table.crossed(o, d, t_surface, camera)
            rows = np.flatnonzero(first >= 0)
            assert np.array_equal(rows, ref.rows), (name, camera)
            assert np.array_equal(np.array(hittable)[first[rows]], ref.light), (name, camera)
            _close(Le[rows], ref.Le, RTOL, name + " crossed Le", atol=1e-300)
            assert np.array_equal(n_hit, (first >= 0).astype(int)) and np.array_equal(sum_Le, Le)
            assert len(np.unique(ref.light)) == len({k for k in hittable
                                                     if (table.lights.visible_camera if camera
                                                         else table.lights.use_mis)[k]}), (name, camera)
            pdf = np.zeros(len(rows))
            _crossed_pdf_rows(la, first[rows], o[rows], d[rows], pdf)
            _close(pdf, table.crossed_pdf(ref.light, o[rows], d[rows]), RTOL, name + " crossed pdf")
        for k, index in enumerate(hittable):             # every light's pdf, hit or not, from the same origins
            got = compiled_pdf(la, k, o, d)
            _close(got, table.crossed_pdf(np.full(n, index), o, d), RTOL, f"{name} pdf of light {index}")
            assert (got > 0).sum() > 100, (name, index)


def test_emitter_pdf_and_casts_shadow_match_numpy(scenes):
    g = np.random.default_rng(14)
    for name, accel, table, la in scenes:
        n_prim = len(accel.tri_idx)
        prim = g.integers(0, n_prim, 4000)
        v = accel.vertices[prim].astype(np.float64)
        b = g.uniform(0, 1, (4000, 2))
        b = np.where(b.sum(axis=1, keepdims=True) > 1, 1 - b, b)
        y = v[:, 0] * (1 - b[:, :1] - b[:, 1:]) + v[:, 1] * b[:, :1] + v[:, 2] * b[:, 1:]
        x = g.uniform(-3, 3, (4000, 3))
        to_y = y - x
        dist2 = np.einsum("ij,ij->i", to_y, to_y)
        wi = to_y / np.sqrt(dist2)[:, None]
        n_y = accel.normals[prim] * np.where(np.einsum("ij,ij->i", accel.normals[prim], -wi) < 0, -1.0, 1.0)[:, None]
        out = compiled_emitter_pdf(la, prim, dist2, n_y, wi)
        ref = table.emitter_pdf(prim, dist2, n_y, wi)
        _close(out, ref, RTOL, name + " emitter pdf")
        assert (out > 0).any() == table.has_emitters, name
        source = np.arange(-2, len(table.lights), dtype=np.int64)
        casts = np.zeros(len(source), bool)
        _casts_rows(la, source, casts)
        assert np.array_equal(casts, table.casts_shadow(source)), name


# --- textured emitters (mesh_emitters.TexturedCells) ----------------------------------------------------------------

def _textured(constant_light=True, lights=None, world=None):
    """(accel, LightTable, LightArrays) of test_textured_emitters' checker square over a floor (plus a small constant
    emitter): a mesh-only table unless lights or a world are given."""
    from test_textured_emitters import _checker_program, _scene
    scene = _scene(_checker_program(), constant_light=constant_light)
    accel = Accel(scene.positions, scene.triangles, origin=np.zeros(3))
    em = mesh_emitters.build(accel, scene.material_idx, scene.materials.emission, scene)
    accel.finish()
    assert em.textured is not None
    table = selection.build(em, lights if lights is not None else LightSet.empty(),
                            world if world is not None else world_light.build_world([0, 0, 0]), scene_radius=3.0)
    return accel, table, KL.pack_lights(table, accel)


def test_textured_cells_sampled_as_numpy_row_by_row():
    """Mesh group alone (u_select is the group's own uniform): the compiled point on each textured emitter is
    mesh_emitters.sample's (the same primitive and float32 barycentrics), its pdf the same, the flag set exactly on
    textured primitives, Li = 1 there and the constant Le elsewhere."""
    accel, table, la = _textured()
    g = np.random.default_rng(31)
    n = 20000
    u = g.uniform(0, 1, (n, 3))
    u[:50, 1:] = [[0.0, 0.0]] * 25 + [[1 - 1e-16, 1 - 1e-16]] * 25          # the unit square's corners
    p = g.uniform([-2, -2, 0], [2, 2, 1.4], (n, 3))
    got = compiled_sample(la, p, u)
    prim, y, n_y, pdf_area, b1, b2 = mesh_emitters.sample(table.emitters, accel, u[:, 0], u[:, 1:],
                                                          barycentrics=True)
    textured = table.emitters.textured.row_of_prim[prim] >= 0
    assert 0.2 < textured.mean() < 1.0
    assert np.array_equal(got["emitter"], np.where(textured, prim, -1))
    assert np.array_equal(got["bary"][textured].astype(np.float32), np.column_stack([b1, b2])[textured])
    ref = table.sample(accel, p, u[:, 0], u[:, 1:])
    _close(got["pdf"], ref.pdf, RTOL, "pdf")
    _close(got["wi"], ref.wi, 0.0, "wi", atol=ATOL_WI)
    _close(got["target"], ref.target, 2.0 ** -23, "target")
    assert np.array_equal(got["Li"][textured], np.ones((textured.sum(), 3)))
    assert np.array_equal(got["Li"][~textured], ref.Li[~textured])
    # the deferred Li (kernels/path.py): the program at the compiled point, seen from -wi, is the NumPy sample's Li
    tex = np.flatnonzero(textured)
    bb = got["bary"][tex].astype(np.float32)
    Li = table.emitter_radiance(prim[tex], bb[:, 0], bb[:, 1], -got["wi"][tex])
    assert np.array_equal(Li, ref.Li[tex])


def test_textured_sample_matches_numpy_in_full_table():
    """With every Blender light kind and an image world in the table: source, pdf and points as the NumPy table."""
    accel, table, la = _textured(lights=_lights(), world=world_light.build_world([0, 0, 0], _image()))
    g = np.random.default_rng(32)
    p0 = g.uniform(-2, 2, (300, 3))
    u, row = _u_per_entry(table, len(p0), g)
    p = p0[row]
    ref = table.sample(accel, p, u[:, 0], u[:, 1:])
    got = compiled_sample(la, p, u)
    assert np.array_equal(got["source"], ref.source)
    _close(got["pdf"], ref.pdf, _pdf_rtol(table, ref.source, ref.pdf), "pdf")
    tex = np.flatnonzero(got["emitter"] >= 0)
    assert len(tex) > 100 and np.all(ref.source[tex] == KL.GROUP_MESH)
    bb = got["bary"][tex].astype(np.float32)
    Li = got["Li"].copy()
    Li[tex] = table.emitter_radiance(got["emitter"][tex], bb[:, 0], bb[:, 1], -got["wi"][tex])
    _close(Li, ref.Li, RTOL, "Li", atol=1e-300)


def test_textured_emitter_pdf_matches_pdf_area_at():
    """The BSDF strategy's pdf on every primitive (floor, textured square, constant emitter) at float32
    barycentrics, the corners and edges included: the NumPy table's (mesh_emitters.pdf_area_at's cell)."""
    accel, table, la = _textured()
    g = np.random.default_rng(33)
    n = 20000
    prim = g.integers(0, len(accel.tri_idx), n)
    b = g.uniform(0, 1, (n, 2))
    b = np.where(b.sum(axis=1, keepdims=True) > 1, 1 - b, b)
    b[:30] = [[1.0, 0.0]] * 10 + [[0.0, 1.0]] * 10 + [[0.0, 0.0]] * 10
    b[30:60, 1] = 1.0 - b[30:60, 0]
    b = b.astype(np.float32)
    v = accel.vertices[prim].astype(np.float64)
    bf = b.astype(np.float64)
    y = v[:, 0] * (1 - bf[:, :1] - bf[:, 1:]) + v[:, 1] * bf[:, :1] + v[:, 2] * bf[:, 1:]
    to_y = y - g.uniform(-2, 2, (n, 3))
    dist2 = np.einsum("ij,ij->i", to_y, to_y)
    wi = to_y / np.sqrt(dist2)[:, None]
    n_y = accel.normals[prim].astype(np.float64)
    got = compiled_emitter_pdf(la, prim, dist2, n_y, wi, b[:, 0], b[:, 1])
    ref = table.emitter_pdf(prim, dist2, n_y, wi, b[:, 0], b[:, 1])
    _close(got, ref, RTOL, "emitter pdf")
    textured = table.emitters.textured.row_of_prim[prim] >= 0
    plain = table.emitter_pdf(prim, dist2, n_y, wi)                    # without the cell factor: differs
    assert np.mean(np.isclose(got[textured], plain[textured], rtol=1e-6)) < 0.1


def test_textured_cells_chi_square_and_negative_control():
    """1e6 compiled samples of the checker square: the (triangle, cell) histogram against the compiled pdf's own
    cell probabilities (emitter_pdf at each cell's centre x its area A_j / G^2, which sum to 1), and the position
    inside each cell uniform; negative control: the same histogram against uniform cells per triangle fails."""
    accel, table, la = _textured(constant_light=False)
    cells, g = table.emitters.textured, table.emitters.textured.grid
    n = 1_000_000
    s = compiled_sample(la, np.tile([0.3, -0.2, 0.0], (n, 1)), np.random.default_rng(34).uniform(0, 1, (n, 3)))
    assert np.all(s["emitter"] >= 0) and np.all(s["pdf"] > 0)
    row = cells.row_of_prim[s["emitter"]]
    u0, u1 = mesh_emitters.unwarp(s["bary"][:, 0], s["bary"][:, 1])
    i, k = np.minimum((u0 * g).astype(int), g - 1), np.minimum((u1 * g).astype(int), g - 1)
    observed = np.bincount(row * g * g + i * g + k, minlength=len(cells.pmf) * g * g)
    prims = table.emitters.prim
    ci, ck = (x.ravel() for x in np.meshgrid(np.arange(g), np.arange(g), indexing="ij"))
    b1, b2 = (x.astype(np.float32) for x in mesh_emitters.warp((ci + 0.5) / g, (ck + 0.5) / g))
    prim = np.repeat(prims, g * g)
    n_y = accel.normals[prim].astype(np.float64)
    pdf_area = compiled_emitter_pdf(la, prim, np.ones(len(prim)), n_y, n_y, np.tile(b1, len(prims)),
                                    np.tile(b2, len(prims)))                # r = 1, cos = 1: p_mesh pdf_area
    v = accel.vertices[prims].astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    p_cell = pdf_area * np.repeat(area, g * g) / (g * g)
    order = np.argsort(cells.row_of_prim[prims])                           # the histogram's rows
    p_cell = p_cell.reshape(len(prims), g * g)[order].ravel()
    assert abs(p_cell.sum() - 1.0) < 1e-9, p_cell.sum()
    stat, dof = chi2_cells(observed, n * p_cell)
    assert stat < chi2_quantile(dof), (stat, dof)
    flat = np.repeat(p_cell.reshape(-1, g * g).sum(axis=1) / (g * g), g * g)   # negative control
    bad, bad_dof = chi2_cells(observed, n * flat)
    assert bad > chi2_quantile(bad_dof), (bad, bad_dof)
    q = 4                                                                  # inside a cell: uniform in (u0, u1)
    fi = np.minimum(((u0 * g - i) * q).astype(int), q - 1)
    fk = np.minimum(((u1 * g - k) * q).astype(int), q - 1)
    stat, dof = chi2_cells(np.bincount(fi * q + fk, minlength=q * q), np.full(q * q, n / (q * q)))
    assert stat < chi2_quantile(dof), (stat, dof)


# --- chi-square of the compiled sampling against its own pdf -----------------------------------------------------

def _single(lights=None, world=None):
    accel, _ = _emitters()
    n = len(accel.tri_idx)
    em = mesh_emitters.EmitterTable(np.zeros(0, np.int64), np.zeros(0), np.zeros(n), np.zeros((n, 3)))
    table = selection.build(em, lights if lights is not None else LightSet.empty(),
                            world if world is not None else world_light.build_world([0, 0, 0]), scene_radius=1.0)
    return table, KL.pack_lights(table, accel)


def _area_chart_chi2(la, light, p, wi, density_of, n_a=24, n_b=16, n_quad=4):
    """Chi-square of directions wi toward rectangle ``light`` binned by where they cross it (a, b in [0, 1]^2),
    against density_of(w, cos_l, t2) per unit (a, b)."""
    c, f = light.position[0], light.frame[0]
    n, lu, lv = -f[:, 2], light.size_u[0], light.size_v[0]
    t = ((c - p) @ n) / (wi @ n)
    rel = p + wi * t[:, None] - c
    a, b = rel @ f[:, 0] / lu + 0.5, rel @ f[:, 1] / lv + 0.5
    if not (np.all((a >= -1e-9) & (a <= 1 + 1e-9) & (b >= -1e-9) & (b <= 1 + 1e-9))):
        return np.inf, 1
    observed = np.zeros((n_a, n_b))
    np.add.at(observed, (np.clip((a * n_a).astype(int), 0, n_a - 1), np.clip((b * n_b).astype(int), 0, n_b - 1)), 1)
    q = (np.arange(n_quad) + 0.5) / n_quad
    A, B = np.meshgrid(((np.arange(n_a)[:, None] + q) / n_a).ravel(), ((np.arange(n_b)[:, None] + q) / n_b).ravel(),
                       indexing="ij")
    y = c + np.outer((A.ravel() - 0.5) * lu, f[:, 0]) + np.outer((B.ravel() - 0.5) * lv, f[:, 1])
    v = y - p
    t2 = np.einsum("ij,ij->i", v, v)
    w = v / np.sqrt(t2)[:, None]
    density = density_of(w, -(w @ n), t2) * lu * lv
    cell = density.reshape(n_a, n_quad, n_b, n_quad).mean(axis=(1, 3)) / (n_a * n_b)
    return chi2_cells(observed, len(wi) * cell)


def test_area_light_sampling_chi_square_and_negative_control():
    light = make_light(AREA, 1.0, _matrix([0, 0, 0.35], _rotation([1, 0, 0], 0.3)), shape=RECTANGLE, size=1.2,
                       size_y=0.7)
    table, la = _single(lights=light)
    p = np.array([0.1, -0.2, 0.0])
    n = 1_000_000
    s = compiled_sample(la, np.tile(p, (n, 1)), np.random.default_rng(21).uniform(0, 1, (n, 3)))
    assert np.all(s["pdf"] > 0) and np.all(s["source"] == 0)
    own = lambda w, cos_l, t2: compiled_pdf(la, 0, np.tile(p, (len(w), 1)), w) * cos_l / t2   # noqa: E731
    stat, dof = _area_chart_chi2(la, light, p, s["wi"], own)
    assert stat < chi2_quantile(dof), (stat, dof)
    # negative control: the same directions against uniform-area points (1 / A per unit area) are rejected
    stat, dof = _area_chart_chi2(la, light, p, s["wi"], lambda w, cos_l, t2: np.full(len(w), 1.0 / (1.2 * 0.7)))
    assert stat > chi2_quantile(dof), (stat, dof)


def test_world_image_sampling_chi_square_and_negative_control():
    """Samples of a rotated image world, taken back into the image's frame (where the pdf is piecewise constant
    on pixels aligned with the chi-square's cells), against the compiled pdf of the direction they came from."""
    R = _rotation([0.2, 1.0, 0.4], 1.1)
    table, la = _single(world=world_light.build_world([0, 0, 0], _image(), map_from_world=R))
    n = 1_000_000
    s = compiled_sample(la, np.zeros((n, 3)), np.random.default_rng(22).uniform(0, 1, (n, 3)))
    assert np.all(s["source"] == KL.GROUP_WORLD) and np.all(s["pdf"] > 0)

    def pdf_of(la_, map_to_world):
        def fn(m):
            d = m @ map_to_world.T
            Le, pdf, sl, sp = np.zeros((len(d), 3)), np.zeros(len(d)), np.zeros((len(d), 0, 3)), np.zeros((len(d), 0))
            _escaped_rows(la_, np.ascontiguousarray(d), Le, pdf, sl, sp)
            return pdf
        return fn

    m = s["wi"] @ R.T
    stat, dof = chi2_directions(m, pdf_of(la, R.T), n_theta=24, n_phi=48)
    assert stat < chi2_quantile(dof), (stat, dof)
    # negative control: the same samples against the unrotated world's pdf are rejected
    stat, dof = chi2_directions(m, pdf_of(la, np.eye(3)), n_theta=24, n_phi=48)
    assert stat > chi2_quantile(dof), (stat, dof)
