"""BSDFs: each knows f, pdf and sample for its lobe; none knows about paths.

Adding a material kind: a file here with eval/pdf/sample, a registry entry in the integrator's material dispatch,
the exporter mapping in addon/export/materials.py, a closed-form test and a chi-square test in tests/core/.
"""
