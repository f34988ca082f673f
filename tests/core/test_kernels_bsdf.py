"""The compiled Principled BSDF (engine_core/kernels/bsdf.py) against the NumPy one (bsdfs/principled.py), row by row
on the same inputs and uniform numbers; its sampler against its own pdf (chi-square); its white furnace.

Tolerances: sampled wi and normals 1e-12 absolute; weight, pdf, f, eta_scale, colours 1e-11 relative; lobe,
is_delta, has_rough exactly. The compiled dot products sum in the order NumPy's einsum does (bsdf_microfacet.ndot),
so frames and half vectors round alike; what is left are ulps where NumPy's pow, hypot and matmul (the luminance)
round differently from libm and scalar code: measured worst 1.2e-15 (test_rows_agree prints it with -s). Without
that summation order, the ill-conditioned rows (alpha = 1e-4 at a grazing wo: D's peak is ~1e-7 wide in the
half vector) amplify one ulp of a local direction to 2e-8 relative in f and pdf.
"""
import numpy as np
import pytest

pytest.importorskip("numba")

from chi2 import chi2_directions, chi2_quantile                      # noqa: E402
from engine_core import Materials                                     # noqa: E402
from engine_core.bsdfs import principled                              # noqa: E402
from engine_core.integrators import shading                           # noqa: E402
from engine_core.kernels import bsdf                                  # noqa: E402
from engine_core.kernels.jit import loop                            # noqa: E402
from engine_core.kernels.vec3 import row, store                       # noqa: E402

from analytic_scenes import mixed_material                            # noqa: E402

ALL = tuple(range(7))
RTOL = 1e-11          # relative: weight, pdf, f, eta_scale, lobe colours (measured worst: 1.2e-15)
WI_TOL = 1e-12        # absolute: sampled wi, shading and side normals (unit vectors)


@loop
def _contract(mt, rec, i, u, wi_eval, wi_np, out3, out1, flags):
    """Every contract function at row i of a set-up record. out3 (N, 9, 3): wi, weight, f(wi_eval), f(wi_np), the
    three lobe colours, shading and side normals; out1 (N, 4): pdf, pdf(wi_eval), pdf(wi_np), eta_scale(wi_np);
    flags (N, 4): is_delta, lobe, has_rough."""
    wi, weight, pdf, delta, lobe = bsdf.sample(mt, rec, u[i, 0], u[i, 1], u[i, 2])
    f_e, pdf_e = bsdf.evaluate(mt, rec, row(wi_eval, i))
    f_s, pdf_s = bsdf.evaluate(mt, rec, row(wi_np, i))
    d, g, t = bsdf.lobe_colors(rec)
    for k, v in enumerate((wi, weight, f_e, f_s, d, g, t, bsdf.shading_normal(rec), bsdf.side_normal(rec))):
        out3[i, k, 0], out3[i, k, 1], out3[i, k, 2] = v[0], v[1], v[2]
    out1[i, 0], out1[i, 1], out1[i, 2] = pdf, pdf_e, pdf_s
    out1[i, 3] = bsdf.eta_scale(rec, row(wi_np, i))
    flags[i, 0], flags[i, 1], flags[i, 2] = int(delta), lobe, int(bsdf.has_rough(rec))


@loop
def _run_rows(mt, material, ns, ng, wo, front, smooth, u, wi_eval, wi_np, out3, out1, flags):
    """Every contract function over the rows of material rows ``material``."""
    rec = np.empty(bsdf.REC_SIZE)
    for i in range(len(material)):
        bsdf.setup(mt, material[i], row(ns, i), row(ng, i), row(wo, i), front[i], smooth, rec)
        _contract(mt, rec, i, u, wi_eval, wi_np, out3, out1, flags)


@loop
def _run_hit_rows(mt, params, mapped_ns, ns, nc, ng, wo, front, u, wi_eval, wi_np, out3, out1, flags):
    """Every contract function over per-hit parameter rows (a shader program's, kernels/programs.py) on a normal
    map's normals ``mapped_ns`` over the interpolated ``ns``, with the coat's own normals ``nc``."""
    rec = np.empty(bsdf.REC_SIZE)
    for i in range(len(params)):
        bsdf.setup_row(params, i, row(mapped_ns, i), row(ns, i), row(nc, i), row(ng, i), row(wo, i), front[i], True,
                       rec)
        _contract(mt, rec, i, u, wi_eval, wi_np, out3, out1, flags)


@loop
def _sample_batch(mt, m, ns, ng, wo, front, smooth, u, wi_out, weight_out, pdf_out):
    """One vertex sampled len(u) times."""
    rec = np.empty(bsdf.REC_SIZE)
    bsdf.setup(mt, m, ns, ng, wo, front, smooth, rec)
    for i in range(len(u)):
        wi, weight, pdf, _, _ = bsdf.sample(mt, rec, u[i, 0], u[i, 1], u[i, 2])
        store(wi_out, i, wi)
        store(weight_out, i, weight)
        pdf_out[i] = pdf


@loop
def _eval_batch(mt, m, ns, ng, wo, front, smooth, wi, pdf_out):
    """The pdf of one vertex at many directions."""
    rec = np.empty(bsdf.REC_SIZE)
    bsdf.setup(mt, m, ns, ng, wo, front, smooth, rec)
    for i in range(len(wi)):
        pdf_out[i] = bsdf.evaluate(mt, rec, row(wi, i))[1]


ALPHAS = np.array([0.0, 5e-5, 1e-4, 2e-3, 0.05, 0.3, 1.0])
ETAS = np.array([1.0, 1.0 + 1e-5, 1.0 + 2e-4, 1.5, 3.0, 0.67, 1.33])


def _random_materials(rng, n=28):
    """Random lobe mixtures (each lobe present with probability 1/2) with extreme roughnesses and IORs, plus
    fixed ones: black, Lambert, mirror, smooth glass, index-matched glass, transparent, a Sheen BSDF node."""
    def rgb(p=0.5):
        return rng.uniform(0, 1, (n, 3)) * (rng.uniform(size=(n, 1)) < p)

    kw = dict(albedo=rgb(0.7), emission=np.zeros((n, 3)), specular_tint=rgb(), metal_f0=rgb(), glass_tint=rgb(0.4),
              transparent=rgb(0.2), coat=rgb(0.4), sheen=rgb(0.4))
    kw["metal_f90"] = np.where(kw["metal_f0"] > 0, rng.uniform(0.5, 1, (n, 3)), 0.0)
    kw["coat_tint"] = kw["coat"] * rng.uniform(0.2, 1.0, (n, 3)) ** (rng.uniform(size=(n, 1)) < 0.5)
    for lobe in ("specular", "metal", "glass", "coat"):
        kw[f"{lobe}_alpha"] = rng.choice(ALPHAS, n)
        kw[f"{lobe}_multiscatter"] = rng.integers(0, 2, n).astype(float)
        if lobe != "metal":
            kw[f"{lobe}_eta"] = rng.choice(ETAS, n)
    kw["sheen_roughness"], kw["sheen_layer"] = rng.choice([0.0, 0.3, 1.0], n), rng.integers(0, 2, n).astype(float)
    fixed = [dict(), dict(albedo=[0.8, 0.7, 0.6]), dict(metal_f0=[1, 1, 1], metal_f90=[1, 1, 1], metal_alpha=0.0),
             dict(glass_tint=[1, 1, 1], glass_alpha=0.0, glass_eta=1.5),
             dict(glass_tint=[1, 1, 1], glass_alpha=0.3, glass_eta=1.0), dict(transparent=[0.5, 0.6, 0.7]),
             dict(albedo=[0.5, 0.5, 0.5], sheen=[0.6, 0.6, 0.6], sheen_layer=0.0, sheen_roughness=0.5)]
    for i, f in enumerate(fixed):
        for name in ("albedo", "specular_tint", "metal_f0", "metal_f90", "glass_tint", "transparent", "coat",
                     "coat_tint", "sheen"):
            kw[name][i] = f.get(name, 0.0)
        for name, value in f.items():
            if np.ndim(value) == 0:
                kw[name][i] = value
    return Materials(**kw)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _geometry(rng, n, smooth):
    """ng, ns (on ng's side) and wo (on ng's side) as geometry.surface_interaction gives them, with grazing views,
    normal incidence, views below the shading normal (smooth) and fronts of both sides."""
    ng = _unit(rng.normal(size=(n, 3)))
    ng[:8] = (0.0, 0.0, 1.0)
    wo = _unit(rng.normal(size=(n, 3)))
    wo *= np.where(np.sum(wo * ng, 1) < 0, -1.0, 1.0)[:, None]
    graze = rng.uniform(size=n) < 0.2                     # cos(wo, ng) = 1e-1 .. 1e-6
    tangent = _unit(np.cross(ng, _unit(rng.normal(size=(n, 3)))))
    cos = 10.0 ** -rng.uniform(1, 6, n)
    wo[graze] = _unit(cos[graze, None] * ng[graze] + np.sqrt(1 - cos[graze, None] ** 2) * tangent[graze])
    wo[::17] = ng[::17]                                   # normal incidence: the sheen's azimuth degenerates
    ns = ng.copy()
    if smooth:
        ns = _unit(ng + 0.5 * rng.normal(size=(n, 3)) * (rng.uniform(size=(n, 1)) < 0.8))
        ns *= np.where(np.sum(ns * ng, 1) < 0, -1.0, 1.0)[:, None]
    return ns, ng, wo, rng.uniform(size=n) < 0.6


class _Scene:
    def __init__(self, materials, active, smooth):
        self.materials, self.active_lobes = materials, active
        self.corner_normals = np.zeros((1, 3, 3)) if smooth else None
        self.lambertian = shading.lambertian_materials(materials)


class _Hits:
    def __init__(self, material, ns, ng, wo, front):
        self.material, self.ns, self.ng, self.wo, self.front, self.values = material, ns, ng, wo, front, None


def _case(active, smooth, seed, n=3000, textured=False):
    """The NumPy and the compiled BSDF's answers on the same rows. ``textured``: per-hit values (albedo, metal
    roughness, glass IOR, sheen) and a normal map (tilted normals on 80 % of the rows, the rest unmapped) under
    random Bump Map Corrections (0, 1, 2), as a shader program gives them."""
    rng = np.random.default_rng(seed)
    mats = _random_materials(rng)
    material = rng.integers(0, len(mats.albedo), n)
    ns, ng, wo, front = _geometry(rng, n, smooth)
    u = rng.uniform(size=(n, 3))
    u[:5] = 0.0
    wi_eval = _unit(rng.normal(size=(n, 3)))
    scene = _Scene(mats, active, smooth)
    hits = _Hits(material, ns, ng, wo, front)
    if textured:
        if active == (0,):          # a diffuse-only scene's materials are Lambertian (no split rows: its fast paths)
            scene.lambertian[:] = True
        mats.bump_correction = rng.integers(0, 3, len(mats.albedo)).astype(float)
        tilt = _unit(ns + 0.4 * rng.normal(size=(n, 3)) * (rng.uniform(size=(n, 1)) < 0.8))
        tilt *= np.where(np.sum(tilt * ng, 1) < 0, -1.0, 1.0)[:, None]
        coat_tilt = _unit(ns + 0.3 * rng.normal(size=(n, 3)) * (rng.uniform(size=(n, 1)) < 0.7))
        coat_tilt *= np.where(np.sum(coat_tilt * ng, 1) < 0, -1.0, 1.0)[:, None]
        hits.values = {"albedo": rng.uniform(0, 1, (n, 3)), "metal_alpha": rng.choice(ALPHAS, n),
                       "glass_eta": rng.choice(ETAS, n), "sheen": rng.uniform(0, 1, (n, 3)), "normal": tilt,
                       "coat_normal": coat_tilt}
    rec = shading.prepare_bsdf(scene, hits)
    wi, weight, pdf, delta = principled.sample(rec, None if active == (0,) else u[:, 0], u[:, 1:])
    want = dict(wi=wi, weight=weight, pdf=pdf, delta=delta, lobe=rec.sampled_lobe)
    want["f_e"], want["pdf_e"] = principled.evaluate(rec, wi_eval)
    want["f_s"], want["pdf_s"] = principled.evaluate(rec, wi)
    want["colors"] = principled.lobe_colors(rec)
    want.update(eta=principled.eta_scale(rec, wi), rough=rec.has_rough, n=rec.n, side=rec.side_normal)
    want["mapped"] = 0.0 if rec.smooth is None else float(np.mean(np.any(rec.smooth != 0.0, axis=1)))
    want["coat_split"] = 0.0 if rec.nc is None else float(np.mean(rec.nc[:, 2] != 1.0))

    mt = bsdf.pack_materials(mats, active, scene.lambertian)
    out3, out1, flags = np.zeros((n, 9, 3)), np.zeros((n, 4)), np.zeros((n, 4), np.int64)
    u_compiled = u.copy()
    if active == (0,):
        u_compiled[:, 0] = 0.0       # the integrator's u_lobe where NumPy is given None
    if textured:
        from engine_core.kernels.bsdf_record import COLUMNS
        params = np.ascontiguousarray(mt.params[material])
        for name, col, width in COLUMNS:
            if name in hits.values:
                params[:, col:col + width] = hits.values[name].reshape(n, width)
        _run_hit_rows(mt, params, hits.values["normal"], ns, hits.values["coat_normal"], ng, wo, front, u_compiled,
                      wi_eval, wi, out3, out1, flags)
    else:
        _run_rows(mt, material, ns, ng, wo, front, smooth, u_compiled, wi_eval, wi, out3, out1, flags)
    got = dict(wi=out3[:, 0], weight=out3[:, 1], f_e=out3[:, 2], f_s=out3[:, 3], colors=out3[:, 4:7].transpose(1, 0, 2),
               n=out3[:, 7], side=out3[:, 8], pdf=out1[:, 0], pdf_e=out1[:, 1], pdf_s=out1[:, 2], eta=out1[:, 3],
               delta=flags[:, 0].astype(bool), lobe=flags[:, 1], rough=flags[:, 2].astype(bool))
    return want, got, material


def _rel(a, b):
    """Worst relative difference |a - b| / max(|a|, |b|) (0 where both are 0)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    den = np.maximum(np.abs(a), np.abs(b))
    return float(np.max(np.where(den > 0, np.abs(a - b) / np.where(den > 0, den, 1.0), 0.0), initial=0.0))


ACTIVE_SETS = [ALL, (0,), (0, 1, 2, 3), (0, 1, 2, 3, 4, 5), (0, 5, 6)]


@pytest.mark.parametrize("smooth", [False, True], ids=["flat", "smooth"])
@pytest.mark.parametrize("active", ACTIVE_SETS, ids=["all", "diffuse", "dsmg", "no-sheen", "dcs"])
def test_rows_agree(active, smooth):
    """Every contract function matches principled.py row by row (random materials over every lobe kind)."""
    want, got, material = _case(active, smooth, seed=11 + len(active) + 7 * smooth)
    _agree(active, smooth, want, got)


@pytest.mark.parametrize("active", ACTIVE_SETS, ids=["all", "diffuse", "dsmg", "no-sheen", "dcs"])
def test_textured_rows_agree(active):
    """The same on per-hit values, normal-mapped rows (the bump shadowing term of the diffuse lobe) and coat
    normals (the coat lobe in its own frame)."""
    want, got, _ = _case(active, True, seed=5 + len(active), textured=True)
    assert want["mapped"] > 0.7           # the bump shadowing term is in play on most rows
    if 5 in active:
        assert want["coat_split"] > 0.6   # and the coat's own frame
    _agree(active, "mapped", want, got)


def _agree(active, smooth, want, got):
    np.testing.assert_array_equal(got["lobe"], want["lobe"])
    np.testing.assert_array_equal(got["delta"], want["delta"])
    np.testing.assert_array_equal(got["rough"], want["rough"])
    for name in ("wi", "n", "side"):
        assert np.abs(got[name] - want[name]).max() < WI_TOL, name
    worst = {name: _rel(got[name], want[name]) for name in ("weight", "pdf", "f_e", "pdf_e", "f_s", "pdf_s", "eta",
                                                              "colors")}
    print(f"worst relative mismatch {active} smooth={smooth}: {worst}")
    assert max(worst.values()) < RTOL, worst
    if active == ALL and smooth != "mapped":      # the rows cover what the test claims: every lobe chosen, deltas, lost samples, absorbers
        assert set(np.unique(want["lobe"])) == set(range(-1, 7))
        assert want["delta"].any() and (~want["delta"] & (want["pdf"] == 0) & (want["lobe"] >= 0)).any()


def _furnace_setup(mat, wo):
    mt = bsdf.pack_materials(mat, ALL, shading.lambertian_materials(mat))
    z = (0.0, 0.0, 1.0)
    return mt, (0, z, z, tuple(float(c) for c in _unit(np.asarray(wo, float))), True, False)


def _sample(mat, wo, n, seed):
    mt, args = _furnace_setup(mat, wo)
    u = np.random.default_rng(seed).uniform(size=(n, 3))
    wi, weight, pdf = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
    _sample_batch(mt, *args, u, wi, weight, pdf)
    return wi, weight, pdf


def _pdf_fn(mat, wo):
    mt, args = _furnace_setup(mat, wo)

    def pdf_fn(w):
        out = np.zeros(len(w))
        _eval_batch(mt, *args, np.ascontiguousarray(w, np.float64), out)
        return out
    return pdf_fn


CHI2_MATERIALS = {
    "mixed": mixed_material(),
    "coat-sheen": mixed_material(coat=[[0.8] * 3], coat_alpha=[0.05], sheen=[[0.5, 0.4, 0.3]], glass_tint=[[0] * 3],
                                 metal_multiscatter=[1.0], specular_multiscatter=[1.0]),
    "rough-glass": Materials(albedo=[[0, 0, 0]], emission=[[0, 0, 0]], glass_tint=[[1, 1, 1]], glass_alpha=[0.2],
                             glass_eta=[1.5], glass_multiscatter=[1.0]),
}


@pytest.mark.parametrize("name", list(CHI2_MATERIALS))
@pytest.mark.parametrize("wo", [(0.6, 0, 0.8), (0.99, 0, 0.141)])
def test_sample_chi_square_against_evaluate(name, wo):
    """The compiled sampler's directions follow the compiled evaluate's pdf (lost samples removed)."""
    mat = CHI2_MATERIALS[name]
    wi, _, pdf = _sample(mat, wo, 400_000, seed=3)
    stat, dof = chi2_directions(wi[pdf > 0], _pdf_fn(mat, wo), n_theta=24, n_phi=48, normalise=True)
    assert stat < chi2_quantile(dof), (stat, dof)


def test_chi_square_rejects_a_wrong_pdf():
    """Negative control: the mixed material's samples against the pdf of a wrong metal roughness."""
    wo = (0.6, 0, 0.8)
    wi, _, pdf = _sample(mixed_material(), wo, 400_000, seed=4)
    stat, dof = chi2_directions(wi[pdf > 0], _pdf_fn(mixed_material(metal_alpha=[0.15]), wo), n_theta=24, n_phi=48,
                                normalise=True)
    assert stat > chi2_quantile(dof)


@pytest.mark.parametrize("multiscatter", [0.0, 1.0])
def test_white_furnace_energy_at_most_one(multiscatter):
    """Mean weight over many samples <= 1 (+ 4 sigma) per channel at any angle for a white material of unit
    energy (Principled-like split: base 0.42, glass 0.28, metal 0.3, under a white coat)."""
    ms = [multiscatter]
    white = mixed_material(albedo=[[0.42] * 3], specular_tint=[[0.42] * 3], metal_f0=[[0.3] * 3],
                           metal_f90=[[0.3] * 3], glass_tint=[[0.28] * 3], coat=[[1.0] * 3], coat_alpha=[0.1],
                           specular_multiscatter=ms, metal_multiscatter=ms, glass_multiscatter=ms,
                           coat_multiscatter=ms)
    n = 200_000
    for cos in (1.0, 0.5, 0.1, 1e-3):
        _, weight, _ = _sample(white, (np.sqrt(1 - cos * cos), 0.0, cos), n, seed=5)
        mean, sigma = weight.mean(axis=0), weight.std(axis=0) / np.sqrt(n)
        assert np.all(mean <= 1.0 + 4 * sigma), (cos, mean)
        assert np.all(mean > 0.5), (cos, mean)


def test_packed_layout_round_trips():
    """pack_materials' columns hold each Materials field exactly, without overlap; the packed tables hold
    table_arrays' values at the offsets and shapes their header names (what the compiled lookups index)."""
    from engine_core.kernels import bsdf_record, bsdf_tables
    mats = _random_materials(np.random.default_rng(2))
    lam = shading.lambertian_materials(mats)
    params = bsdf.pack_materials(mats, (0, 2, 5), lam).params
    assert params.shape == (len(mats.albedo), bsdf_record.N_PARAMS) and params.flags["C_CONTIGUOUS"]
    used = np.zeros(bsdf_record.N_PARAMS, int)
    for name, col, width in bsdf_record.COLUMNS:
        np.testing.assert_array_equal(params[:, col:col + width].reshape(np.shape(getattr(mats, name))),
                                      getattr(mats, name))
        used[col:col + width] += 1
    np.testing.assert_array_equal(params[:, bsdf_record.M_LAMBERTIAN], lam)
    used[bsdf_record.M_LAMBERTIAN] += 1
    np.testing.assert_array_equal(params[:, bsdf_record.M_ACTIVE:bsdf_record.M_ACTIVE + 7],
                                  np.broadcast_to([1, 0, 1, 0, 0, 1, 0], (len(lam), 7)))
    used[bsdf_record.M_ACTIVE:bsdf_record.M_ACTIVE + 7] += 1
    np.testing.assert_array_equal(params[:, bsdf_record.M_BUMP_CORRECTION], mats.bump_correction)
    used[bsdf_record.M_BUMP_CORRECTION] += 1
    assert np.all(used == 1)
    tab, arrays = bsdf_tables.packed_tables(), bsdf_tables.table_arrays()
    for t, name in enumerate(bsdf_tables.TABLE_NAMES):
        offset, *shape = (int(v) for v in tab[4 * t:4 * t + 4])
        a = arrays[name]
        np.testing.assert_array_equal(tab[offset:offset + a.size].reshape(shape), a.reshape(shape))


def test_weightless_reflection_lobes_are_exactly_zero_weight():
    """_eval_local skips a reflection lobe only where its weight is exactly zero (every channel of the specular or
    coat tint, or of metal's F0 and F90): a metal with F0 = 0 but F90 > 0 still reflects at grazing angles, and a
    NaN weight must reach the sum (the NaN firewall sees it)."""
    from engine_core.kernels import bsdf_record as br
    rec = np.zeros(bsdf.REC_SIZE)
    assert bsdf._weightless(rec, br.METAL) and bsdf._weightless(rec, br.SPECULAR) and bsdf._weightless(rec, br.COAT)
    rec[br.METAL_F90 + 2] = 1.0
    assert not bsdf._weightless(rec, br.METAL)
    rec[br.SPEC + 1] = -0.0
    assert bsdf._weightless(rec, br.SPECULAR)
    rec[br.COAT_W] = np.nan
    assert not bsdf._weightless(rec, br.COAT)
    rec[br.SPEC] = 1e-300
    assert not bsdf._weightless(rec, br.SPECULAR)


@loop
def _lambertian_both_ways(mt, rows, ns, ng, wo, front, smooth, u, wi_eval, out_fast, out_general):
    """The contract outputs of each row through setup (a Lambertian row's own path) and through setup_row (the
    general layers), on the same geometry and numbers."""
    rec = np.empty(bsdf.REC_SIZE)
    for i in range(len(rows)):
        for k in range(2):
            if k == 0:
                bsdf.setup(mt, rows[i], row(ns, i), row(ng, i), row(wo, i), front[i], smooth, rec)
            else:
                bsdf.setup_row(mt.params, rows[i], row(ns, i), row(ns, i), (0.0, 0.0, 0.0), row(ng, i), row(wo, i),
                               front[i], smooth, rec)
            out = out_fast if k == 0 else out_general
            wi, weight, pdf, delta, lobe = bsdf.sample(mt, rec, u[i, 0], u[i, 1], u[i, 2])
            f, pdf_e = bsdf.evaluate(mt, rec, row(wi_eval, i))
            d, g, t = bsdf.lobe_colors(rec)
            vals = (wi[0], wi[1], wi[2], weight[0], weight[1], weight[2], pdf, np.float64(delta), np.float64(lobe),
                    f[0], f[1], f[2], pdf_e, d[0], d[1], d[2], g[0], g[1], g[2], t[0], t[1], t[2],
                    np.float64(bsdf.eta_scale(rec, wi)), np.float64(bsdf.has_rough(rec)))
            for c in range(len(vals)):
                out[i, c] = vals[c]


@pytest.mark.parametrize("smooth", [False, True], ids=["flat", "smooth"])
def test_lambertian_rows_skip_the_layers_bit_for_bit(smooth):
    """A Lambertian row's own setup (no layers) gives sample, evaluate, lobe_colors, eta_scale and has_rough the
    general path's bits in a scene with every lobe kind, on rows whose unused lobes have rough, multiscatter
    parameters (their energy scales are not 1 through the layers) and on a black row; a control row that is not
    Lambertian, forced through the same path, differs."""
    rng = np.random.default_rng(21)
    mats = _random_materials(rng)
    n_mat = len(mats.albedo)
    for name in ("specular", "metal", "glass", "coat"):
        getattr(mats, f"{name}_alpha")[:] = 0.3
        getattr(mats, f"{name}_multiscatter")[:] = 1.0
    lambertian = shading.lambertian_materials(mats)
    assert lambertian[0] and lambertian[1] and lambertian.sum() < n_mat - 5
    mt = bsdf.pack_materials(mats, ALL, lambertian)
    n = 4000
    rows = rng.choice(np.flatnonzero(lambertian), n)
    ns, ng, wo, front = _geometry(rng, n, smooth)
    u = rng.uniform(size=(n, 3))
    wi_eval = _unit(rng.normal(size=(n, 3)))
    fast, general = np.zeros((n, 24)), np.zeros((n, 24))
    _lambertian_both_ways(mt, rows, ns, ng, wo, front, smooth, u, wi_eval, fast, general)
    np.testing.assert_array_equal(fast, general)
    assert (fast[:, 3:6] > 0).any() and (fast[:, 12] > 0).any()     # the rows sample and evaluate something

    glossy = int(np.flatnonzero(~lambertian & (mats.metal_f0.max(axis=1) > 0))[0])
    from engine_core.kernels.bsdf_record import M_LAMBERTIAN, MaterialTable
    forced = mt.params.copy()
    forced[glossy, M_LAMBERTIAN] = 1.0                                 # a metal row sent down the short path
    rows[:] = glossy
    _lambertian_both_ways(MaterialTable(forced), rows, ns, ng, wo, front, smooth, u, wi_eval, fast, general)
    assert not np.array_equal(fast, general)
