"""Kajiya's core: a wavefront path tracer on NumPy arrays with Embree ray queries.

It never imports bpy or mathutils (a test enforces it): it takes plain arrays (scene.Scene, scene.Camera) and
returns NumPy buffers (film.Film). Import ranks, one direction only:
records -> sampling -> geometry/accel -> bsdfs/lights/camera -> integrators -> film -> adaptive -> render.
"""
from .film import Film
from .render import RenderSettings, RenderStats, render
from .scene import Camera, Materials, Scene

__all__ = ["Camera", "Film", "Materials", "RenderSettings", "RenderStats", "Scene", "render"]
