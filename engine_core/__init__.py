"""Kajiya's core: a wavefront path tracer on NumPy arrays with Embree ray queries.

It never imports bpy or mathutils (a test enforces it): it takes plain arrays (scene.Scene, scene.Camera) and
returns NumPy buffers (film.Film). Import ranks, one direction only:
records -> sampling -> geometry/accel -> bsdfs/lights/camera -> integrators -> film -> adaptive -> render.

The public API is ``__all__`` below: the only names the add-on imports (tests/core/test_import_wall.py fails on an
``addon/`` import of anything deeper), so modules under engine_core/ may move without touching the add-on.

    scene, in world space    Scene, Camera, Materials, Instances, PANORAMAS (camera projections by Blender's name),
                             Placements, Prototype (copies of object-space meshes), place (writes them out)
                             LOBE_RGB, LOBE_SCALARS (the Materials fields of every lobe: scene.LOBE_FIELDS)
    lights                   blender_light (one light from Blender's type, power and matrix), LightSet,
                             LIGHT_KINDS, build_world (the world light)
    render                   render, RenderSettings (its test and debug switches: DebugSwitches), RenderStats, Film
    pass names               AOV_CHANNELS (first-hit passes and their channels), bounce_pass_names
    shader nodes             expr, compile_program, Image, TiledImage, LIGHT_PATH_OUTPUTS, hash_uint
    colour                   LUMINANCE (the Rec.709 weights every "how bright" in the core uses)
    compiled backend         resolve_backend, warm_kernels, kernels_warm, set_kernel_cache_dir,
                             release_kernel_memory (kernels/: resolve, warm, is_warm, set_cache_dir, release; none
                             of them imports numba until asked to load it)

Everything a Scene holds is in world space; ``render.prepare`` rebases geometry and lights to the camera (the
accelerator's origin) in float64 before any float32 cast. ``expr`` is a namespace, not one function: the node
expression builder's vocabulary (apply, const, is_const, mul, add, channel, as_color, ...), which the add-on's node
handlers spell ``E.apply(...)``; re-exporting its dozen helpers one by one would crowd this list with names that
mean something only inside a node tree.
"""
from .camera import PANORAMAS
from .film import Film
from .integrators.passes import AOV_CHANNELS, bounce_pass_names
from .kernels import is_warm as kernels_warm, resolve as resolve_backend, set_cache_dir as set_kernel_cache_dir
from .kernels import release as release_kernel_memory, warm as warm_kernels
from .lights.light_set import KIND_NAMES as LIGHT_KINDS, LightSet, blender_light
from .lights.world import build_world
from .nodes import compile_program, expr
from .nodes.hashes import hash_uint
from .nodes.inputs import LIGHT_PATH_OUTPUTS
from .nodes.textures import Image, TiledImage
from .placement import Placements, Prototype, place
from .render import DebugSwitches, RenderSettings, RenderStats, render
from .scene import LOBE_RGB, LOBE_SCALARS, Camera, Instances, Materials, Scene
from .vec import LUMINANCE

__all__ = [
    "AOV_CHANNELS", "Camera", "DebugSwitches", "Film", "Image", "Instances", "LIGHT_KINDS", "LIGHT_PATH_OUTPUTS", "LOBE_RGB",
    "LOBE_SCALARS", "LUMINANCE",
    "LightSet",
    "Materials", "PANORAMAS", "Placements", "Prototype", "RenderSettings", "RenderStats", "Scene", "TiledImage", "blender_light",
    "bounce_pass_names", "build_world", "compile_program", "expr", "hash_uint", "kernels_warm", "place",
    "release_kernel_memory", "render", "resolve_backend", "set_kernel_cache_dir", "warm_kernels",
]
