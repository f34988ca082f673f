"""The reflection pieces of the Principled BSDF per row: warps, frames, GGX (bsdfs/microfacet.py), Fresnel
(bsdfs/fresnel.py), the conductor-shaped reflection lobe (bsdfs/conductor.py) and the microfiber sheen
(bsdfs/sheen.py). Directions are local 3-tuples (z = the lobe's normal), unit, pointing away from the surface;
alpha is the GGX width (roughness²), clamped to ALPHA_DELTA in D and Smith as in the NumPy module.

    D(wm)       = alpha² / (pi (sin²θm + alpha² cos²θm)²)                                  [sr⁻¹, projected area]
    r(w)        = sqrt(w_z² + alpha² (w_x² + w_y²)),  G1 / |cos| = 2 / (|w_z| + r)
    G2 / (|cos θo| |cos θi|) = 2 / (r_o |wi_z| + r_i |wo_z|)          (height-correlated Smith)
    D_wo(wm)    = G1(wo) max(0, wo.wm) D(wm) / wo_z                    visible normals         [sr⁻¹ of wm]
    f_refl      = D G2 / (4 |cos θo| |cos θi|)                         reflection shape, F = 1 [sr⁻¹]
    p_refl(wi)  = D_wo(wm) / (4 wo.wm)                                                     [sr⁻¹ of wi]
    f_sheen cos θi = w A D_ltc(wi),  D_ltc = z a² / (pi ((a x + b z)² + (a y)² + z²)²)      [sr⁻¹]
"""
import math

from .jit import kernel
from .warps import concentric_disk
from .vec3 import scale, sub

ALPHA_DELTA = 1e-4     # microfacet.ALPHA_DELTA: below it a lobe is a delta
_TINY = 1e-300
INV_PI = 1.0 / math.pi


@kernel
def ndot(a, b):
    """a.b summed as (a_x b_x + a_z b_z) + a_y b_y: the order NumPy's einsum gives vec.dot's rows (measured on the
    x86-64 wheels), so that the two backends round dot products, and so frames and half vectors, alike."""
    return (a[0] * b[0] + a[2] * b[2]) + a[1] * b[1]


@kernel
def nnormalize(a):
    """a / |a| with |a| = sqrt(ndot(a, a)) (vec.normalize); the zero vector stays zero."""
    n = math.sqrt(ndot(a, a))
    if n > 0.0:
        return (a[0] / n, a[1] / n, a[2] / n)
    return a


@kernel
def cosine_hemisphere(u0, u1):
    """Malley's method: a direction about +z with pdf cos θ / pi per steradian."""
    dx, dy = concentric_disk(u0, u1)
    return (dx, dy, math.sqrt(max(0.0, 1.0 - dx * dx - dy * dy)))


@kernel
def orthonormal_basis(n):
    """Tangents (s, t) completing the unit n to a right-handed frame (Duff et al. 2017, warps.orthonormal_basis)."""
    sign = 1.0 if n[2] >= 0.0 else -1.0
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    return (1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]), (b, sign + n[1] * n[1] * a, -n[1])


@kernel
def about(n, w):
    """The local w (about +z) turned to be about the unit n: w_x s + w_y t + w_z n (principled._about)."""
    s, t = orthonormal_basis(n)
    return (w[0] * s[0] + w[1] * t[0] + w[2] * n[0], w[0] * s[1] + w[1] * t[1] + w[2] * n[1],
            w[0] * s[2] + w[1] * t[2] + w[2] * n[2])


@kernel
def into(n, w):
    """The inverse of ``about``: w in the frame about the unit n, n as z (principled._into)."""
    s, t = orthonormal_basis(n)
    return ndot(w, s), ndot(w, t), ndot(w, n)


@kernel
def _r(a, w):
    """r(w) = sqrt(w_z² + a² sin²θ)."""
    s2 = w[0] * w[0] + w[1] * w[1]
    return math.sqrt(w[2] * w[2] + a * a * s2)


@kernel
def ggx_d(alpha, wm):
    """GGX D(wm) per steradian, 0 for wm_z <= 0 (microfacet.ggx_d)."""
    a = max(alpha, ALPHA_DELTA)
    a2 = a * a
    z2 = wm[2] * wm[2]
    s2 = wm[0] * wm[0] + wm[1] * wm[1]
    den = max(s2 + a2 * z2, min(a2, 1.0))
    return a2 / (math.pi * den * den) if wm[2] > 0.0 else 0.0


@kernel
def smith_g1_div_cos(alpha, w):
    """G1(w) / |w_z| = 2 / (|w_z| + r(w))."""
    a = max(alpha, ALPHA_DELTA)
    return 2.0 / max(abs(w[2]) + _r(a, w), _TINY)


@kernel
def smith_g2_div_cos(alpha, wo, wi):
    """G2 / (|wo_z| |wi_z|) = 2 / (r_o |wi_z| + r_i |wo_z|)."""
    a = max(alpha, ALPHA_DELTA)
    den = _r(a, wo) * abs(wi[2]) + _r(a, wi) * abs(wo[2])
    return 2.0 / max(den, 1e-150)


@kernel
def g2_over_g1(alpha, wo, wi):
    """G2(wo, wi) / G1(wo) = |wi_z| (|wo_z| + r_o) / (r_o |wi_z| + r_i |wo_z|): a microfacet sample's weight."""
    a = max(alpha, ALPHA_DELTA)
    r_o, r_i = _r(a, wo), _r(a, wi)
    zo, zi = abs(wo[2]), abs(wi[2])
    return zi * (zo + r_o) / max(r_o * zi + r_i * zo, _TINY)


@kernel
def sample_vndf(alpha, wo, u0, u1):
    """A normal wm ~ D_wo (pdf D_wo(wm) per steradian of wm) by the spherical-cap method (Dupuy & Benyoub 2023):
    stretch wo by (alpha, alpha, 1), draw a point on the visible cap {c_z >= -wo_z}, add wo, unstretch. wo_z >= 0."""
    a = max(alpha, ALPHA_DELTA)
    sx, sy, sz = a * wo[0], a * wo[1], wo[2]
    inv = 1.0 / math.sqrt(sx * sx + sy * sy + sz * sz)
    sx, sy, sz = sx * inv, sy * inv, sz * inv
    phi = 2.0 * math.pi * u0
    z = (1.0 - u1) * (1.0 + sz) - sz
    sin_t = math.sqrt(max(0.0, 1.0 - z * z))
    wm = (a * (sin_t * math.cos(phi) + sx), a * (sin_t * math.sin(phi) + sy), z + sz)
    length = math.sqrt(ndot(wm, wm))
    if length <= _TINY:
        return (0.0, 0.0, 1.0)
    return (wm[0] / length, wm[1] / length, wm[2] / length)


@kernel
def fresnel_dielectric(cos_i, eta):
    """Unpolarised Fresnel reflectance F = (r_s² + r_p²) / 2 of a smooth interface, eta = n_inside / n_outside;
    cos_i < 0 is inside (relative index 1 / eta); total internal reflection gives 1 (fresnel.fresnel_dielectric)."""
    c_i = min(abs(cos_i), 1.0)
    etap = 1.0 / eta if cos_i < 0.0 else eta
    g2 = etap * etap - 1.0 + c_i * c_i
    if g2 <= 0.0:
        return 1.0
    c_t = math.sqrt(max(0.0, g2)) / etap
    r_s = (c_i - etap * c_t) / (c_i + etap * c_t)
    r_p = (etap * c_i - c_t) / (etap * c_i + c_t)
    return min(max(0.5 * (r_s * r_s + r_p * r_p), 0.0), 1.0)


@kernel
def f0_from_eta(eta):
    """((eta - 1) / (eta + 1))²: a dielectric's reflectance at normal incidence."""
    r = (eta - 1.0) / (eta + 1.0)
    return r * r


@kernel
def schlick(f0, f90, cos):
    """f0 + (f90 - f0)(1 - cos)^5 per channel, cos clipped (principled._schlick)."""
    c = min(max(1.0 - cos, 0.0), 1.0)
    c2 = c * c
    x = c2 * c2 * c                               # principled._schlick's products (pow() cost 5 % of a bounce)
    return (f0[0] + (f90[0] - f0[0]) * x, f0[1] + (f90[1] - f0[1]) * x, f0[2] + (f90[2] - f0[2]) * x)


@kernel
def reflect(w, m):
    """2 (w.m) m - w."""
    return sub(scale(m, 2.0 * ndot(w, m)), w)


@kernel
def refract(w, m, etap):
    """Snell: (wt = -w / etap + (cos_i / etap - cos_t) m, ok); ok False under total internal reflection."""
    cos_i = ndot(w, m)
    g2 = etap * etap - 1.0 + cos_i * cos_i
    cos_t = math.sqrt(max(0.0, g2)) / etap
    k = cos_i / etap - cos_t
    return (-w[0] / etap + k * m[0], -w[1] / etap + k * m[1], -w[2] / etap + k * m[2]), g2 > 0.0


@kernel
def half_vector(wo, wi):
    """normalize(wo + wi) (zero stays zero), as vec.normalize rounds it."""
    return nnormalize((wo[0] + wi[0], wo[1] + wi[1], wo[2] + wi[2]))


@kernel
def reflection_shape(alpha, wo, wi):
    """f_refl = D G2 / (4 |cos θo| |cos θi|) with F = 1, sr⁻¹; 0 off the upper hemisphere and for deltas."""
    if not (wo[2] > 0.0 and wi[2] > 0.0) or alpha < ALPHA_DELTA:
        return 0.0
    wm = half_vector(wo, wi)
    return 0.25 * ggx_d(alpha, wm) * smith_g2_div_cos(alpha, wo, wi)


@kernel
def reflection_pdf(alpha, wo, wi):
    """p_refl(wi) = D(wm) G1(wo) / (4 cos θo) per steradian of wi; 0 for lost directions and deltas."""
    if not (wo[2] > 0.0 and wi[2] > 0.0) or alpha < ALPHA_DELTA:
        return 0.0
    wm = half_vector(wo, wi)
    return 0.25 * ggx_d(alpha, wm) * smith_g1_div_cos(alpha, wo)


@kernel
def reflection_sample(alpha, wo, u0, u1):
    """Reflect wo about a visible normal (conductor.sample with F = 1): (wi, weight, pdf per sr, is_delta).
    Delta (alpha < ALPHA_DELTA): the mirror direction, weight 1 where wo_z > 0, pdf 0. Rough: weight G2 / G1,
    pdf p_refl; lost samples (wi_z <= 0) and wo_z <= 0 get weight 0, pdf 0."""
    if alpha < ALPHA_DELTA:
        return (-wo[0], -wo[1], wo[2]), 1.0 if wo[2] > 0.0 else 0.0, 0.0, True
    wm = sample_vndf(alpha, (wo[0], wo[1], abs(wo[2])), u0, u1)
    wi = nnormalize(reflect(wo, wm))
    if not (wo[2] > 0.0 and wi[2] > 0.0):
        return wi, 0.0, 0.0, False
    return wi, g2_over_g1(alpha, wo, wi), 0.25 * ggx_d(alpha, wm) * smith_g1_div_cos(alpha, wo), False


@kernel
def _sheen_azimuth(wo):
    """(cos φo, sin φo) of wo's azimuth; (1, 0) where wo is the normal."""
    rho = math.hypot(wo[0], wo[1])
    if rho > 1e-12:
        return wo[0] / rho, wo[1] / rho
    return 1.0, 0.0


@kernel
def _sheen_L2(a, b, wo, wi):
    """(z, L² = (a x + b z)² + (a y)² + z²) of wi in the lobe frame of wo (x axis: wo's azimuth)."""
    c, s = _sheen_azimuth(wo)
    x, y, z = c * wi[0] + s * wi[1], -s * wi[0] + c * wi[1], wi[2]
    ax = a * x + b * z
    ay = a * y
    return z, ax * ax + ay * ay + z * z


@kernel
def sheen_pdf(a, b, wo, wi):
    """D_ltc(wi) = z a² / (pi L⁴) per steradian; 0 unless wo_z > 0 and wi_z > 0 (sheen.pdf)."""
    if not (wo[2] > 0.0 and wi[2] > 0.0):
        return 0.0
    z, L2 = _sheen_L2(a, b, wo, wi)
    L2 = max(L2, 1e-300)
    return z * a * a / (math.pi * (L2 * L2)) if z > 0.0 else 0.0


@kernel
def sheen_shape(a, b, wo, wi):
    """D_ltc(wi) / cos θi = a² / (pi L⁴), sr⁻¹, times the lobe weight w A gives f_sheen (sheen.eval_f)."""
    if not (wo[2] > 0.0 and wi[2] > 0.0):
        return 0.0
    L2 = max(_sheen_L2(a, b, wo, wi)[1], 1e-300)
    return a * a / (math.pi * (L2 * L2))


@kernel
def sheen_sample(a, b, wo, u0, u1):
    """wi ~ D_ltc: a cosine direction mapped by M = [[1, 0, -b], [0, 1, 0], [0, 0, a]], turned to wo's azimuth."""
    dx, dy = concentric_disk(u0, u1)
    z0 = math.sqrt(max(1.0 - dx * dx - dy * dy, 0.0))
    v = (dx - b * z0, dy, a * z0)
    norm = max(math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), 1e-300)
    v = (v[0] / norm, v[1] / norm, v[2] / norm)
    c, s = _sheen_azimuth(wo)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
