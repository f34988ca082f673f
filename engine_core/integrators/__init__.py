"""Kajiya's estimator (integrators/path.py), the shading normal each vertex's BSDF is built on (shading.py), the
passes it fills (passes.py), and the wave loop that drives it (engine_core/render.py)."""
