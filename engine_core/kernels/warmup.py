"""A tiny scene that walks every compiled stage once, so that numba compiles (or loads from its cache) each kernel
before a real render needs it: a smooth sphere (glossy and glass lobes) on a diffuse floor under an emissive
triangle, a point light, a sun and a grey world, rendered at 8 x 8 pixels with next-event estimation: smooth and flat,
through the fused bounce (rays traced in the kernels) and through the array route (programs, transparent shadows)."""
import numpy as np

from ..lights.light_set import LightSet, make_light
from ..render import RenderSettings, render
from ..scene import Camera, Materials, Scene


def _scene():
    floor = np.array([[-2.0, -2.0, 0.0], [2.0, -2.0, 0.0], [2.0, 2.0, 0.0], [-2.0, 2.0, 0.0]])
    lamp = np.array([[-0.3, -0.3, 2.0], [0.3, -0.3, 2.0], [0.0, 0.3, 2.0]])
    octa = np.array([[0, 0, 1.5], [0.5, 0, 1], [0, 0.5, 1], [-0.5, 0, 1], [0, -0.5, 1], [0, 0, 0.5]], float)
    positions = np.concatenate([floor, lamp, octa])
    triangles = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5]] + [[7 + a, 7 + b, 7 + c] for a, b, c in (
        (0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 1), (5, 2, 1), (5, 3, 2), (5, 4, 3), (5, 1, 4))])
    material_idx = np.array([0, 0, 1] + [2] * 8)
    materials = Materials(albedo=[[0.8, 0.8, 0.8], [0, 0, 0], [0.2, 0.3, 0.4]],
                          emission=[[0, 0, 0], [5.0, 5.0, 5.0], [0, 0, 0]],
                          specular_tint=[[0, 0, 0], [0, 0, 0], [1, 1, 1]], specular_alpha=[0.25, 0.25, 0.2],
                          glass_tint=[[0, 0, 0], [0, 0, 0], [0.5, 0.5, 0.5]], glass_alpha=[0.0, 0.0, 0.1])
    normals = positions[triangles] - np.array([0.0, 0.0, 1.0])
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    lights = LightSet.concatenate([make_light(0, [20.0, 20.0, 20.0], origin=np.array([1.0, 1.0, 2.0]), radius=0.1),
                                   make_light(2, [1.0, 1.0, 1.0], world_from_light=np.eye(4), radius=0.05)])
    return Scene(positions, triangles, material_idx, materials, world_radiance=[0.2, 0.2, 0.2], normals=normals,
                 lights=lights)


def render_tiny():
    m = np.eye(4)
    m[:3, 3] = (0.0, -4.0, 1.5)
    m[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    camera = Camera(world_from_camera=m, frame=(-0.5, 0.5, -0.5, 0.5), width=8, height=8)
    from . import path
    fused = path.FUSED
    try:
        for smooth, path.FUSED in ((True, fused), (False, fused), (True, False)):   # the last: the array route
            scene = _scene()
            if not smooth:
                scene.normals = None
            render(scene, camera, RenderSettings(samples=1, backend="COMPILED", threads=1, max_bounces=4))
    finally:
        path.FUSED = fused
