"""Kajiya's estimator (integrators/path.py) and the wave loop that drives it (integrators/render.py)."""
