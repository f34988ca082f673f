"""BSDFs: each knows f, pdf and sample for its lobe; none knows about paths.

    microfacet.py  GGX distribution, Smith masking, visible-normal sampling
    fresnel.py     dielectric Fresnel, Schlick, reflect/refract
    conductor.py   GGX reflection (metal, specular layer), mirror below alpha 1e-4
    dielectric.py  rough and smooth glass (reflection + refraction, radiance-scaled)
    albedo.py      tabulated single-scattering GGX albedos (ggx_albedo.npz, tools/make_ggx_tables.py) and the
                   Multiscatter GGX energy scale built on them
    layering.py    how a Principled BSDF's layers share energy: Multiscatter scales, specular layer, clear coat
    sheen.py       microfiber sheen: an LTC lobe with the albedo table sheen_ltc.npz measured from Cycles
                   (tools/make_sheen_table.py)
    principled.py  a material row's lobes summed (Lambertian diffuse included), one lobe sampled per vertex

Adding a material kind: a lobe module here with eval_f/pdf/sample, its weights and parameters in scene.Materials
and its stage in principled.py (prepare, _eval_local, sample, active_lobes), its share of energy in
layering.py if it is a layer, the exporter mapping in addon/export/materials.py, a closed-form or furnace test and a
chi-square test in tests/core/, and a comparison with Cycles in tests/addon/test_principled_cycles.py.
"""
