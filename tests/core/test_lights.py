"""Blender's light types against closed forms: irradiance by Monte Carlo from sample_li (within 4 sigma), chi-square
of the sampled directions against pdf_li (with negative controls), pdf/intersect consistency, extremes."""
import numpy as np
import pytest

import light_closed_forms as cf
from chi2 import chi2_cells, chi2_quantile
from engine_core.lights import analytic, light_set
from engine_core.lights.light_set import AREA, DISK, ELLIPSE, POINT, RECTANGLE, SPOT, SQUARE, SUN, make_light
from engine_core.sampling import rng

Z = np.array([0.0, 0.0, 1.0])


def _u(n, seed=0, dim=0):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return rng.uniform2(keys, dim).astype(np.float64)


def _matrix(position, rotation=np.eye(3), scale=(1.0, 1.0, 1.0)):
    m = np.eye(4)
    m[:3, :3] = np.asarray(rotation) @ np.diag(scale)
    m[:3, 3] = position
    return m


def _rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _grid(n_side=3, half=0.6, z=0.0):
    x = np.linspace(-half, half, n_side)
    X, Y = np.meshgrid(x, x, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], -1)


def _normals(n, tilt=0.4, seed=3):
    """Receiver normals tilted up to ``tilt`` rad from +z (the light is above every test point)."""
    r = np.random.default_rng(seed)
    v = np.column_stack([r.uniform(-tilt, tilt, (n, 2)), np.ones(n)])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def mc_irradiance(lights, p, n, samples=100_000, seed=0, light_idx=0):
    """Per point: (mean, standard error) of Li cos / pdf over ``samples`` draws of sample_li."""
    m = len(p)
    P, Nn = np.repeat(p, samples, axis=0), np.repeat(n, samples, axis=0)
    s = analytic.sample_li(lights, np.full(m * samples, light_idx), P, _u(m * samples, seed))
    cos = np.maximum(np.einsum("ij,ij->i", s.wi, Nn), 0.0)
    f = np.where(s.pdf > 0, s.Li[:, 0] * cos / np.where(s.pdf > 0, s.pdf, 1.0), 0.0).reshape(m, samples)
    return f.mean(axis=1), f.std(axis=1, ddof=1) / np.sqrt(samples)


def assert_within_4_sigma(mean, stderr, expected, rtol_floor=1e-12):
    z = np.abs(mean - expected) / np.maximum(stderr, rtol_floor * np.abs(expected))
    assert np.all(z < 4.0), (z.max(), mean, expected)


# --- Unit conversions -------------------------------------------------------------------------------------------

def test_le_from_power_matches_cycles_units():
    P = np.array([100.0, 50.0, 10.0])
    assert np.allclose(light_set.le_from_power(POINT, P), P / (4 * np.pi))
    assert np.allclose(light_set.le_from_power(SPOT, P, radius=0.1), P / (4 * np.pi ** 2 * 0.01))
    assert np.allclose(light_set.le_from_power(SUN, P), P)
    half = np.radians(5.0)
    assert np.allclose(light_set.le_from_power(SUN, P, sun_angle=2 * half), P / (np.pi * np.sin(half) ** 2))
    assert np.allclose(light_set.le_from_power(AREA, P, area=0.25), P / (np.pi * 0.25))
    assert np.allclose(light_set.le_from_power(AREA, P, area=0.25, normalize=False), P / np.pi)
    assert np.allclose(light_set.le_from_power(POINT, P, normalize=False), P / np.pi)
    assert np.all(light_set.le_from_power(AREA, P, area=0.0) == 0)


def test_power_estimate_recovers_blender_watts():
    P = 80.0
    for kind, kw in ((POINT, {}), (POINT, {"radius": 0.2}), (AREA, {"shape": RECTANGLE, "size": 0.5, "size_y": 2})):
        area = 0.5 * 2 if kind == AREA else 1.0
        Le = light_set.le_from_power(kind, [P] * 3, radius=kw.get("radius", 0.0), area=area)
        assert make_light(kind, Le, **kw).power[0] == pytest.approx(P)


def test_light_selection_ignores_zero_and_nan_power():
    """The light table's selection (lights/selection.py build): probability proportional to power, none for a
    light of zero or NaN power, and an empty table for no lights."""
    from engine_core.lights import mesh_emitters, selection, world
    lights = light_set.LightSet.concatenate([make_light(POINT, 1.0), make_light(POINT, 0.0),
                                             make_light(AREA, 1.0, size=0.0), make_light(POINT, 3.0)])
    lights.power[1] = np.nan
    no_emitters = mesh_emitters.EmitterTable(np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 3)))
    black = world.build_world(np.zeros(3))
    pmf = selection.build(no_emitters, lights, black, scene_radius=1.0).p_lights
    assert pmf.sum() == pytest.approx(1.0) and pmf[1] == pmf[2] == 0.0
    assert pmf[3] == pytest.approx(3 * pmf[0])
    assert selection.build(no_emitters, light_set.LightSet.empty(), black, scene_radius=1.0).empty


# --- Delta lights: exact ----------------------------------------------------------------------------------------

def test_point_light_irradiance_exact():
    lights = make_light(POINT, [2.0, 1.0, 0.5], _matrix([0.1, 0.2, 1.5]))
    p, n = _grid(5, 1.0), _normals(25)
    s = analytic.sample_li(lights, np.zeros(len(p), int), p, _u(len(p)))
    E = s.Li * np.einsum("ij,ij->i", s.wi, n)[:, None]
    assert np.all(s.is_delta) and np.all(s.pdf == 1.0)
    assert np.allclose(E[:, 0], cf.point(2.0, [0.1, 0.2, 1.5], p, n), rtol=1e-12)
    assert np.allclose(E[:, 2], 0.25 * E[:, 0], rtol=1e-12)
    assert np.allclose(s.dist, np.linalg.norm(p - [0.1, 0.2, 1.5], axis=1))


@pytest.mark.parametrize("blend", [0.0, 0.3, 1.0])
def test_spot_light_inside_ramp_outside(blend):
    size = np.radians(60.0)
    R = _rotation([1, 0, 0], 0.3)                       # axis tilted off -z
    lights = make_light(SPOT, 3.0, _matrix([0, 0, 1.0], R), spot_size=size, spot_blend=blend)
    axis = -R[:, 2]
    # points on a line through the cone: inside, across the blend ramp, outside
    x = np.linspace(-1.5, 1.5, 301)
    p = np.stack([np.zeros_like(x), x, np.zeros_like(x)], -1) + [0.2, 0, 0]
    n = np.tile(Z, (len(x), 1))
    s = analytic.sample_li(lights, np.zeros(len(p), int), p, _u(len(p)))
    E = s.Li[:, 0] * np.maximum(s.wi[:, 2], 0.0)
    expected = cf.spot(3.0, [0, 0, 1.0], axis, size, blend, p, n)
    assert np.allclose(E, expected, rtol=1e-12, atol=1e-15)
    mask = expected / np.maximum(cf.point(3.0, [0, 0, 1.0], p, n), 1e-300)
    assert mask.max() > 0.9 and (mask == 0).any()
    if blend > 0:
        assert ((mask > 0.01) & (mask < 0.99)).sum() > 5             # the ramp is sampled


def test_spot_cone_follows_object_scale():
    """A spot scaled (2, 1, 1) has an elliptic cone, twice as wide in tan along local x (Cycles' itfm)."""
    size = np.radians(40.0)
    lights = make_light(SPOT, 1.0, _matrix([0, 0, 1.0], scale=(2.0, 1.0, 1.0)), spot_size=size, spot_blend=0.0)
    tan_half = np.tan(size / 2)
    p = np.array([[2 * tan_half * 0.99, 0, 0], [2 * tan_half * 1.01, 0, 0], [0, tan_half * 0.99, 0],
                  [0, tan_half * 1.01, 0]])
    s = analytic.sample_li(lights, np.zeros(4, int), p, _u(4))
    assert np.array_equal(s.Li[:, 0] > 0, [True, False, True, False])


def test_sun_delta_irradiance_exact():
    R = _rotation([1, 1, 0], 0.5)
    lights = make_light(SUN, 4.0, _matrix([9, 9, 9], R))
    p, n = _grid(3), _normals(9)
    s = analytic.sample_li(lights, np.zeros(9, int), p, _u(9))
    assert np.all(s.is_delta) and np.all(np.isinf(s.dist))
    assert np.allclose(s.Li[:, 0] * np.einsum("ij,ij->i", s.wi, n), cf.sun(4.0, R[:, 2], n), rtol=1e-12)


# --- Lights with a surface: Monte Carlo within 4 sigma ------------------------------------------------------------

def test_sphere_light_irradiance():
    L, c, r = 5.0, np.array([0.0, 0.1, 0.8]), 0.25
    lights = make_light(POINT, L, _matrix(c), radius=r, soft_falloff=False)
    p, n = _grid(3, 0.5), _normals(9, tilt=0.2)
    assert_within_4_sigma(*mc_irradiance(lights, p, n), cf.sphere(L, c, r, p, n))


def test_soft_falloff_disk_irradiance_and_negative_control():
    L, c, r = 5.0, np.array([0.0, 0.1, 0.5]), 0.2
    lights = make_light(SPOT, L, _matrix(c), radius=r, soft_falloff=True, spot_size=np.pi, spot_blend=0.0)
    p, n = _grid(3, 0.3), _normals(9, tilt=0.2)
    mean, err = mc_irradiance(lights, p, n)
    assert_within_4_sigma(mean, err, cf.facing_disk(L, c, r, p, n))
    # negative control: the sphere model's irradiance is ~(d^2 + r^2) / d^2 higher here
    z = np.abs(mean - cf.sphere(L, c, r, p, n)) / err
    assert np.all(z > 4.0)


def test_sun_with_angle_irradiance():
    half = np.radians(8.0)
    for tilt in (0.0, 0.7, 1.2):
        R = _rotation([0, 1, 0], tilt)
        lights = make_light(SUN, 3.0 / (np.pi * np.sin(half) ** 2), _matrix([0, 0, 0], R), sun_angle=2 * half)
        p, n = _grid(2), np.tile(Z, (4, 1))
        assert_within_4_sigma(*mc_irradiance(lights, p, n, 20_000), cf.sun(3.0, R[:, 2], n))


def test_area_rectangle_irradiance_lambert_polygon():
    L, c = 2.0, np.array([0.1, -0.1, 0.7])
    R = _rotation([0.3, 1, 0.2], 0.35)
    lights = make_light(AREA, L, _matrix(c, R, scale=(1.5, 0.5, 1.0)), shape=RECTANGLE, size=0.4, size_y=0.8)
    verts = cf.rectangle_vertices(c, R[:, 0], R[:, 1], 0.6, 0.4)
    p, n = _grid(3, 0.5), _normals(9, tilt=0.2)
    assert_within_4_sigma(*mc_irradiance(lights, p, n), cf.polygon(L, verts, p, n))


def test_area_disk_on_axis_and_off_axis():
    L, h, radius = 3.0, 0.6, 0.3
    lights = make_light(AREA, L, _matrix([0, 0, h]), shape=DISK, size=2 * radius)
    rho = np.array([0.0, 0.2, 0.5, 0.9])
    p = np.stack([rho, np.zeros(4), np.zeros(4)], -1)
    mean, err = mc_irradiance(lights, p, np.tile(Z, (4, 1)), 200_000)
    assert mean[0] == pytest.approx(L * np.pi * radius ** 2 / (h ** 2 + radius ** 2), abs=4 * err[0])
    assert_within_4_sigma(mean, err, cf.parallel_disk(L, radius, h, rho))


def test_area_ellipse_irradiance():
    L, c = 1.5, np.array([0.0, 0.0, 0.5])
    R = _rotation([0, 0, 1], 0.6) @ _rotation([1, 0, 0], 0.3)
    lights = make_light(AREA, L, _matrix(c, R), shape=ELLIPSE, size=0.8, size_y=0.3)
    phi = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    verts = c + np.outer(0.4 * np.cos(phi), R[:, 0]) + np.outer(0.15 * np.sin(phi), R[:, 1])
    # the inscribed 2048-gon has (1 - 1.6e-6) of the ellipse's area: far below the Monte Carlo error
    p, n = _grid(2, 0.4), _normals(4, tilt=0.2)
    assert_within_4_sigma(*mc_irradiance(lights, p, n), cf.polygon(L, verts, p, n))


@pytest.mark.parametrize("shape", [SQUARE, DISK])
def test_area_spread_irradiance(shape):
    L, c, spread = 2.0, np.array([0.0, 0.0, 0.5]), np.radians(50.0)
    lights = make_light(AREA, L, _matrix(c), shape=shape, size=0.8, spread=spread)
    p, n = np.array([[0.0, 0.0, 0.0], [0.2, 0.1, 0.0], [0.45, 0.0, 0.0]]), np.tile(Z, (3, 1))
    expected = cf.area_quadrature(L, c, [1, 0, 0], [0, 1, 0], [0, 0, -1], 0.8, 0.8, p, n, spread=spread,
                                  ellipse=shape == DISK, order=400)
    assert_within_4_sigma(*mc_irradiance(lights, p, n, 200_000), expected)


def test_area_spread_zero_is_a_beam():
    L = 2.0
    lights = make_light(AREA, L, _matrix([0, 0, 1.0]), shape=SQUARE, size=0.5, spread=0.0)
    p = np.array([[0.0, 0, 0], [0.2, -0.2, 0], [0.3, 0, 0]])
    n = np.array([[0, 0, 1.0], [0, 0.6, 0.8], [0, 0, 1.0]])
    s = analytic.sample_li(lights, np.zeros(3, int), p, _u(3))
    E = s.Li[:, 0] * np.einsum("ij,ij->i", s.wi, n)
    assert np.all(s.is_delta) and np.allclose(E, [np.pi * L, np.pi * L * 0.8, 0.0])
    assert np.all(analytic.intersect(lights, p, np.tile(Z, (3, 1)))[1] == -1)


def test_area_light_is_one_sided():
    lights = make_light(AREA, 1.0, _matrix([0, 0, 1.0]), shape=SQUARE, size=1.0)
    above = np.array([[0.0, 0.0, 2.0], [0.1, 0.2, 1.5]])
    s = analytic.sample_li(lights, np.zeros(2, int), above, _u(2))
    assert np.all(s.pdf == 0) and np.all(s.Li == 0)
    t, idx, _ = analytic.intersect(lights, above, np.tile(-Z, (2, 1)))
    assert np.all(idx == -1)
    assert np.all(analytic.intersect(lights, np.zeros((1, 3)), Z[None])[1] == 0)


# --- Sampling densities -------------------------------------------------------------------------------------------

# Direction bins on the whole sphere straddle the light's edge, where its pdf jumps to 0; no cell quadrature is
# accurate there (measured: chi-square 600 on 248 dof for a correct sampler). So the cells are laid on the light's
# own support instead, with edges on its boundary: (1 - cos theta) / (1 - cos theta_max) and phi about the axis
# for spheres and disks, the light's (u, v) for rectangles, (rho^2, phi) for ellipses. The expected count of a
# cell is N x the integral of pdf_li over it (in solid angle), by a midpoint rule on a smooth integrand.

def _cone_chart(p, center, one_minus_cos_max):
    """Map (a, phi) in [0, 1) x [0, 2 pi) <-> directions in the cone about p -> center; dw = omc da dphi."""
    axis = (center - p) / np.linalg.norm(center - p)
    s, t = np.linalg.svd(axis[None])[2][1:]             # two unit vectors orthogonal to axis

    def to_dir(a, phi):
        omc = a * one_minus_cos_max
        cos_t = 1 - omc
        sin_t = np.sqrt(np.maximum(omc * (2 - omc), 0))
        return (np.outer(sin_t * np.cos(phi), s) + np.outer(sin_t * np.sin(phi), t) + np.outer(cos_t, axis))

    def from_dir(w):
        a = (1 - w @ axis) / one_minus_cos_max
        return a, np.mod(np.arctan2(w @ t, w @ s), 2 * np.pi)
    return to_dir, from_dir, one_minus_cos_max


def _light_chart(lights, p, shape):
    """Map cell coordinates in [0, 1)^2 <-> points on an area light; returns (to_point, from_dir, area density)."""
    c, f = lights.position[0], lights.frame[0]
    lu, lv = lights.size_u[0], lights.size_v[0]
    n = -f[:, 2]

    def to_point(a, b):
        if shape == ELLIPSE:                            # a = rho^2, b = phi / 2 pi
            rho, phi = np.sqrt(a), 2 * np.pi * b
            x, y = 0.5 * lu * rho * np.cos(phi), 0.5 * lv * rho * np.sin(phi)
        else:
            x, y = (a - 0.5) * lu, (b - 0.5) * lv
        return c + np.outer(x, f[:, 0]) + np.outer(y, f[:, 1])

    def from_dir(w):
        t = ((c - p) @ n) / (w @ n)
        y = p + w * t[:, None] - c
        x, yv = y @ f[:, 0], y @ f[:, 1]
        if shape == ELLIPSE:
            return (2 * x / lu) ** 2 + (2 * yv / lv) ** 2, np.mod(np.arctan2(yv / lv, x / lu), 2 * np.pi) / (2 * np.pi)
        return x / lu + 0.5, yv / lv + 0.5

    jac = lu * lv * (np.pi / 4 if shape == ELLIPSE else 1.0)   # dA = jac da db (ellipse: (A / 2 pi) dphi d rho^2)
    return to_point, from_dir, jac


def chi2_light(lights, p, wi, chart, n_a=40, n_b=40, n_quad=6):
    """Chi-square of sampled directions wi (N, 3) from p against pdf_li of light 0, on a chart's (n_a x n_b) cells."""
    kind, to_x, from_dir, jac = chart
    a, b = from_dir(wi)
    if kind == "cone":
        b = b / (2 * np.pi)
    inside = (a >= -1e-9) & (a <= 1 + 1e-9)                     # rounding at the rim stays in the chart
    ia = np.clip((a * n_a).astype(int), 0, n_a - 1)
    ib = np.clip((b * n_b).astype(int), 0, n_b - 1)
    observed = np.zeros((n_a, n_b))
    np.add.at(observed, (ia[inside], ib[inside]), 1)
    q = (np.arange(n_quad) + 0.5) / n_quad
    A = ((np.arange(n_a)[:, None] + q[None]) / n_a).ravel()
    B = ((np.arange(n_b)[:, None] + q[None]) / n_b).ravel()
    AA, BB = np.meshgrid(A, B, indexing="ij")                   # (n_a n_quad, n_b n_quad)
    if kind == "cone":
        w = to_x(AA.ravel(), 2 * np.pi * BB.ravel())
        density = analytic.pdf_li(lights, np.zeros(len(w), int), np.tile(p, (len(w), 1)), w) * jac * 2 * np.pi
    else:
        y = to_x(AA.ravel(), BB.ravel())
        v = y - p
        t2 = np.sum(v * v, axis=1)
        w = v / np.sqrt(t2)[:, None]
        cos_l = -(w @ -lights.frame[0][:, 2])
        density = analytic.pdf_li(lights, np.zeros(len(w), int), np.tile(p, (len(w), 1)), w) * cos_l / t2 * jac
    cell = density.reshape(n_a, n_quad, n_b, n_quad).mean(axis=(1, 3)) / (n_a * n_b)
    stat, dof = chi2_cells(observed, len(wi) * cell)
    return (stat if inside.all() else np.inf), dof


def _sample_dirs(lights, p, n=1_000_000, seed=7):
    return analytic.sample_li(lights, np.zeros(n, int), np.tile(p, (n, 1)), _u(n, seed)).wi


def _sphere_chart(lights, p, soft):
    c, r = lights.position[0], lights.radius[0]
    d2 = np.sum((c - p) ** 2)
    sin2 = r * r / (d2 + r * r) if soft else r * r / d2     # the facing disk subtends atan(r / d)
    to_dir, from_dir, omc = _cone_chart(p, c, 1 - np.sqrt(1 - sin2))
    return "cone", to_dir, from_dir, omc


@pytest.mark.parametrize("soft", [False, True])
def test_sphere_and_disk_sampling_chi_square(soft):
    p = np.zeros(3)
    lights = make_light(POINT, 1.0, _matrix([0.1, 0.0, 0.6]), radius=0.45, soft_falloff=soft)
    stat, dof = chi2_light(lights, p, _sample_dirs(lights, p), _sphere_chart(lights, p, soft))
    assert stat < chi2_quantile(dof), (stat, dof)


def test_sphere_sampling_chi_square_negative_control():
    """Directions drawn for a sphere 2 % smaller (the cone shrinks by ~3 %) must be rejected."""
    p = np.zeros(3)
    lights = make_light(POINT, 1.0, _matrix([0.1, 0.0, 0.6]), radius=0.45, soft_falloff=False)
    wrong = make_light(POINT, 1.0, _matrix([0.1, 0.0, 0.6]), radius=0.441, soft_falloff=False)
    stat, dof = chi2_light(lights, p, _sample_dirs(wrong, p), _sphere_chart(lights, p, False))
    assert stat > chi2_quantile(dof)


def _area_for_chi2(shape):
    return make_light(AREA, 1.0, _matrix([0, 0, 0.35], _rotation([1, 0, 0], 0.3)), shape=shape, size=1.2,
                      size_y=0.7)


@pytest.mark.parametrize("shape", [RECTANGLE, ELLIPSE])
def test_area_sampling_chi_square(shape):
    p = np.array([0.1, -0.2, 0.0])
    lights = _area_for_chi2(shape)
    stat, dof = chi2_light(lights, p, _sample_dirs(lights, p), ("area",) + _light_chart(lights, p, shape))
    assert stat < chi2_quantile(dof), (stat, dof)


def test_area_sampling_chi_square_negative_control():
    """Uniform-area points on the rectangle are not uniform in solid angle: the test must reject them."""
    p = np.array([0.1, -0.2, 0.0])
    lights = _area_for_chi2(RECTANGLE)
    u = _u(1_000_000, 7)
    f = lights.frame[0]
    y = lights.position[0] + np.outer((u[:, 0] - 0.5) * 1.2, f[:, 0]) + np.outer((u[:, 1] - 0.5) * 0.7, f[:, 1])
    wi = (y - p) / np.linalg.norm(y - p, axis=1, keepdims=True)
    stat, dof = chi2_light(lights, p, wi, ("area",) + _light_chart(lights, p, RECTANGLE))
    assert stat > chi2_quantile(dof)


def _all_kinds():
    R = _rotation([1, 0.5, 0], 0.4)
    return light_set.LightSet.concatenate([
        make_light(POINT, 1.0, _matrix([0, 0, 1.0]), radius=0.3, soft_falloff=False),
        make_light(POINT, 1.0, _matrix([0.2, 0, 1.0]), radius=0.3, soft_falloff=True),
        make_light(SPOT, 1.0, _matrix([0, 0.3, 1.0], R), radius=0.2, soft_falloff=False, spot_size=1.0),
        make_light(SUN, 1.0, _matrix([0, 0, 0], R), sun_angle=0.3),
        make_light(AREA, 1.0, _matrix([0, 0, 0.8], R), shape=RECTANGLE, size=0.7, size_y=0.4),
        make_light(AREA, 1.0, _matrix([0.1, 0, 0.9]), shape=DISK, size=0.6, spread=np.radians(120)),
        make_light(AREA, 1.0, _matrix([0.1, 0, 0.9], scale=(2, 1, 1)), shape=ELLIPSE, size=0.3, size_y=0.6),
    ])


def test_pdf_li_equals_sample_pdf():
    lights = _all_kinds()
    n = 20_000
    idx = np.arange(n) % len(lights)
    p = np.random.default_rng(1).uniform([-0.5, -0.5, -0.2], [0.5, 0.5, 0.1], (n, 3))
    s = analytic.sample_li(lights, idx, p, _u(n, 2))
    ok = s.pdf > 0
    assert ok.mean() > 0.9
    assert np.allclose(analytic.pdf_li(lights, idx[ok], p[ok], s.wi[ok]), s.pdf[ok], rtol=1e-9)


def test_pdf_li_integrates_to_one():
    """E[pdf_li / p_uniform] over uniform sphere directions = 1 (4 sigma) for every light with a surface."""
    lights = _all_kinds()
    n = 400_000
    u = _u(n, 5)
    z = 1 - 2 * u[:, 0]
    r = np.sqrt(1 - z * z)
    w = np.stack([r * np.cos(2 * np.pi * u[:, 1]), r * np.sin(2 * np.pi * u[:, 1]), z], -1)
    p = np.tile([0.05, 0.0, 0.0], (n, 1))
    for k in range(len(lights)):
        x = analytic.pdf_li(lights, np.full(n, k), p, w) * 4 * np.pi
        assert abs(x.mean() - 1) < 4 * x.std() / np.sqrt(n), (k, x.mean())


def test_intersect_finds_the_sampled_point():
    lights = _all_kinds()
    n = 20_000
    idx = np.arange(n) % len(lights)
    p = np.random.default_rng(2).uniform([-0.5, -0.5, -0.2], [0.5, 0.5, 0.1], (n, 3))
    s = analytic.sample_li(lights, idx, p, _u(n, 3))
    ok = (s.pdf > 0) & ~s.is_delta & (lights.kind[idx] != SUN)
    one = np.flatnonzero(ok)
    # each ray against its own light only: it must hit it at the sampled distance, seeing Le == Li
    for k in np.unique(idx[one]):
        rows = one[idx[one] == k]
        mask = np.arange(len(lights)) == k
        t, hit, Le = analytic.intersect(lights, p[rows], s.wi[rows], mask=mask)
        assert np.all(hit == k), k
        assert np.allclose(t, s.dist[rows], rtol=1e-9)
        assert np.allclose(Le, s.Li[rows], rtol=1e-9)
    # against all lights: the closest one, never beyond the sampled point of this one
    t, hit, _ = analytic.intersect(lights, p[one], s.wi[one])
    assert np.all(t <= s.dist[one] * (1 + 1e-9)) and np.all(hit >= 0)
    # t_max in front of the light: no hit
    t, hit, _ = analytic.intersect(lights, p[one], s.wi[one], t_max=0.5 * s.dist[one], mask=lights.kind != SUN)
    assert np.all(t <= 0.5 * s.dist[one]) | np.all(hit == -1)


def test_escaped_radiance_sees_only_suns_with_an_angle():
    R = _rotation([0, 1, 0], 0.5)
    lights = light_set.LightSet.concatenate([make_light(SUN, 7.0, _matrix([0, 0, 0], R), sun_angle=0.2),
                                             make_light(SUN, 9.0, _matrix([0, 0, 0])),
                                             make_light(POINT, 1.0, _matrix([0, 0, 1.0]), radius=0.3)])
    axis = R[:, 2]
    off = _rotation([0, 1, 0], 0.099) @ axis        # the sun's half-angle is 0.1
    far = _rotation([0, 1, 0], 0.101) @ axis
    sun_idx, Le = analytic.escaped_radiance(lights, np.array([axis, off, far, Z]))
    assert list(sun_idx) == [0]
    assert np.allclose(Le[:, 0, 0], [7.0, 7.0, 0.0, 0.0])


def test_intersect_many_lights_in_chunks():
    r = np.random.default_rng(4)
    lights = light_set.LightSet.concatenate(
        [make_light(POINT, 1.0, _matrix(r.uniform(-4, 4, 3)), radius=0.3, soft_falloff=bool(k % 2))
         for k in range(500)] + [make_light(AREA, 1.0, _matrix(r.uniform(-4, 4, 3)), size=0.6) for k in range(500)])
    o = r.uniform(-4, 4, (2000, 3))
    d = r.normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t, idx, Le = analytic.intersect(lights, o, d)
    t2, idx2, _ = analytic.intersect(lights, o, d, max_pairs=4096)     # 2 lights per chunk
    assert np.array_equal(idx, idx2) and np.allclose(t[idx >= 0], t2[idx >= 0])
    assert 0.2 < np.mean(idx >= 0) < 0.9 and np.all(np.isfinite(Le))


# --- Extremes -----------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("shape", [SQUARE, DISK])
def test_tiny_area_light(shape):
    """Area 1e-8 m^2 (disk: pi/4 of it) with radiance 1e8: E = L A cos^2 / d^2 to the Monte Carlo error."""
    L, side = 1e8, 1e-4
    lights = make_light(AREA, L, _matrix([0, 0, 1.0]), shape=shape, size=side)
    p, n = np.array([[0.0, 0.0, 0.0], [0.5, 0.3, 0.0]]), np.tile(Z, (2, 1))
    mean, err = mc_irradiance(lights, p, n, 20_000)
    area = side * side * (np.pi / 4 if shape == DISK else 1.0)
    d2 = np.sum((p - [0, 0, 1.0]) ** 2, axis=1)
    expected = L * area * (1.0 / d2) ** 2          # cos theta_p cos theta_l / d^2 = 1 / d^4 here
    assert np.all(np.isfinite(mean))
    assert np.allclose(mean, expected, rtol=1e-6)


def test_tiny_sphere_light():
    L, r = 1e8, 1e-4
    lights = make_light(POINT, L, _matrix([0, 0, 1.0]), radius=r, soft_falloff=False)
    p, n = np.array([[0.0, 0.0, 0.0], [0.5, 0.3, 0.0]]), np.tile(Z, (2, 1))
    mean, err = mc_irradiance(lights, p, n, 20_000)
    assert np.allclose(mean, cf.sphere(L, [0, 0, 1.0], r, p, n), rtol=1e-6)


def test_zero_size_and_zero_power_never_nan():
    lights = light_set.LightSet.concatenate([
        make_light(AREA, 1.0, _matrix([0, 0, 1.0]), size=0.0),
        make_light(AREA, 1.0, _matrix([0, 0, 1.0], scale=(0, 1, 1)), shape=ELLIPSE, size=1.0),
        make_light(POINT, 0.0, _matrix([0, 0, 1.0])),
        make_light(POINT, 1.0, _matrix([0, 0, 0.0])),                              # at a shading point
        make_light(POINT, 1.0, _matrix([0, 0, 0.0]), radius=0.1, soft_falloff=False),
        make_light(POINT, 1.0, _matrix([0, 0, 0.0]), radius=0.1, soft_falloff=True),
        make_light(SPOT, 1.0, _matrix([0, 0, 1.0]), spot_size=1e-6, spot_blend=0.0),
        make_light(SUN, 0.0, _matrix([0, 0, 0]), sun_angle=0.0),
        make_light(AREA, 1.0, _matrix([0, 0, 0.0]), size=1.0),                     # shading point in its plane
        make_light(AREA, np.nan, _matrix([0, 0, 1.0]), size=1.0),
    ])
    k = len(lights)
    p = np.tile([[0.0, 0, 0], [0, 0, 1.0], [0.3, 0.2, 0.5]], (k, 1))
    idx = np.repeat(np.arange(k), 3)
    s = analytic.sample_li(lights, idx, p, _u(len(p)))
    for a in (s.wi, s.Li, s.pdf):
        assert np.all(np.isfinite(a))
    assert np.all(s.Li[idx <= 2] == 0) and np.all(s.Li[idx == 9] == 0)
    w = np.tile(Z, (len(p), 1))
    assert np.all(np.isfinite(analytic.pdf_li(lights, idx, p, w)))
    t, hit, Le = analytic.intersect(lights, p, w)
    assert np.all(np.isfinite(Le)) and not np.any(np.isnan(t))
    assert len(light_set.LightSet.empty()) == 0
    t, hit, Le = analytic.intersect(light_set.LightSet.empty(), p, w)
    assert np.all(hit == -1)
