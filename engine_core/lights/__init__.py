"""Lights for next-event estimation. Each module pairs sample(u, ...) with the pdf of the same measure.

Adding a light kind: a module here with sample/pdf, its entry in the integrator's light stage, the exporter mapping
in addon/export/, a closed-form test and a chi-square test in tests/core/.
"""
