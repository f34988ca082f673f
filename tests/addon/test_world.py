"""The world through bpy against Cycles: an Environment Texture's mapping, radiance and lighting."""
import bpy
import numpy as np
import pytest

from kajiya_testing import empty_scene, environment_world, render_cycles, render_to_exr, shader_material

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)


def _env_scene(with_sphere):
    scene = empty_scene(48, 24, view_transform=None)
    img = bpy.data.images.new("env", 32, 16, float_buffer=True)
    v, u = np.meshgrid(np.linspace(0, 1, 16), np.linspace(0, 1, 32), indexing="ij")
    rgba = np.stack([0.2 + u, 0.3 + 0.5 * v, 0.5 + 0.0 * u, np.ones_like(u)], -1)
    rgba[10:12, 20:23, :3] = 30.0                                   # a bright patch: importance sampling matters
    img.pixels.foreach_set(rgba.astype(np.float32).ravel())          # rows bottom up, as Blender stores them
    background, _ = environment_world(scene, img)
    background.inputs["Strength"].default_value = 1.5
    cam_data = bpy.data.cameras.new("cam")
    cam_data.type = 'PERSP'
    cam_data.angle = np.radians(120)
    cam = bpy.data.objects.new("cam", cam_data)
    cam.location = (0, 0, 0)
    cam.rotation_euler = (np.radians(100), 0, np.radians(30))
    scene.collection.objects.link(cam)
    scene.camera = cam
    if with_sphere:
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(0.6, 1.8, 0.0))
        shader_material("grey", "ShaderNodeBsdfDiffuse", bpy.context.active_object, color=(0.7, 0.7, 0.7))
    return scene


def test_environment_mapping_matches_cycles(kajiya, tmp_path):
    """Camera rays that see only the world: each pixel is the box-filtered texture, identical in both engines."""
    scene = _env_scene(with_sphere=False)
    scene.render.engine = 'KAJIYA'
    scene.kajiya.samples = 64
    kaj = render_to_exr(scene, tmp_path / "k.exr")[..., :3]
    cyc = render_cycles(scene, tmp_path / "c.exr", samples=64)[..., :3]
    rel = np.abs(kaj - cyc) / np.maximum(cyc, 1e-3)
    assert np.median(rel) < 0.01 and np.mean(rel < 0.05) > 0.97, (np.median(rel), np.mean(rel < 0.05))
    # negative control: mirrored left-right, the red channel (which varies along u) no longer matches
    mirrored = np.abs(kaj[:, ::-1, 0] - cyc[..., 0]) / np.maximum(cyc[..., 0], 1e-3)
    assert np.median(mirrored) > 0.05


def test_environment_lighting_matches_cycles(kajiya, tmp_path):
    """A diffuse sphere lit by the environment (with its bright patch): image means agree within 2 %."""
    scene = _env_scene(with_sphere=True)
    scene.render.engine = 'KAJIYA'
    scene.kajiya.samples = 128
    kaj = render_to_exr(scene, tmp_path / "k.exr")[..., :3]
    cyc = render_cycles(scene, tmp_path / "c.exr", samples=512)[..., :3]
    ratio = kaj.mean(axis=(0, 1)) / cyc.mean(axis=(0, 1))
    assert np.all(np.abs(ratio - 1.0) < 0.02), ratio
