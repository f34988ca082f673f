"""The world's Environment Texture through Texture Coordinate -> Mapping: the rotated HDRI against Cycles.

A generated equirectangular image with a bright patch, rotated 90 degrees about z and 30 about x by a Mapping node,
lights a diffuse sphere and is seen directly by the camera. Kajiya's image mean within 2 % of a converged Cycles
render and its relMSE within 2x Cycles' own noise floor (Cycles at Kajiya's spp against the converged one); the
un-rotated world (the Mapping muted) is the negative control and must fail both. A core check: the mapped world's
pdf integrates to 1 and equals the sampled pdf (a non-uniform scale exercises the Jacobian |det A| / |A d|^3).
"""
import bpy
import numpy as np
import pytest

from kajiya_testing import empty_scene, environment_world, rel_mse, render_cycles, render_to_exr, shader_material

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)


def _scene(rotated=True):
    scene = empty_scene(40, 30)
    img = bpy.data.images.new("env", 64, 32, float_buffer=True)
    v, u = np.meshgrid((np.arange(32) + 0.5) / 32, (np.arange(64) + 0.5) / 64, indexing="ij")
    rgba = np.stack([0.1 + 0.3 * u, 0.1 + 0.2 * v, 0.15 + 0.0 * u, np.ones_like(u)], -1)
    # the bright patch: a smooth bump (a hard-edged one seen directly measures the texel filter, not the mapping)
    bump = np.exp(-(((u - 0.66) / 0.04) ** 2 + ((v - 0.68) / 0.07) ** 2))
    rgba[..., :3] += bump[..., None] * np.array([40.0, 30.0, 20.0])
    img.pixels.foreach_set(rgba.astype(np.float32).ravel())
    img.pack()
    _, tex = environment_world(scene, img)
    tree = scene.world.node_tree
    coord = tree.nodes.new("ShaderNodeTexCoord")
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (np.radians(30.0), 0.0, np.radians(90.0))
    mapping.mute = not rotated
    tree.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    cam_data = bpy.data.cameras.new("cam")
    cam_data.angle = np.radians(100)
    cam = bpy.data.objects.new("cam", cam_data)
    cam.location = (0.0, -3.0, 0.0)
    cam.rotation_euler = (np.radians(90), 0, 0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    bpy.ops.mesh.primitive_uv_sphere_add(radius=1.0, location=(0.0, 0.0, 0.0), segments=48, ring_count=24)
    bpy.ops.object.shade_smooth()
    shader_material("grey", "ShaderNodeBsdfDiffuse", bpy.context.active_object, color=(0.8, 0.8, 0.8))
    return scene


def _kajiya(scene, path, spp):
    """Kajiya's RGB at ``spp``, max_bounces 4, adaptive sampling off."""
    scene.render.engine = 'KAJIYA'
    scene.kajiya.samples, scene.kajiya.max_bounces = spp, 4
    if hasattr(scene.kajiya, 'use_adaptive_sampling'):
        scene.kajiya.use_adaptive_sampling = False
    return render_to_exr(scene, path)[..., :3]


def test_rotated_environment_matches_cycles(kajiya, tmp_path):
    spp = 64
    scene = _scene(rotated=True)
    ref = render_cycles(scene, tmp_path / "ref.exr", samples=1024, max_bounces=4)[..., :3]
    cyc = render_cycles(scene, tmp_path / "cyc.exr", samples=spp, seed=7, max_bounces=4)[..., :3]
    kaj = _kajiya(scene, tmp_path / "kaj.exr", spp)
    floor = rel_mse(cyc, ref)
    mean_ratio = kaj.mean() / ref.mean()
    err = rel_mse(kaj, ref)
    print(f"rotated: mean ratio {mean_ratio:.4f}, relMSE {err:.3e}, Cycles floor {floor:.3e}")
    assert abs(mean_ratio - 1.0) < 0.02, mean_ratio
    assert err < 2.0 * floor, (err, floor)
    # negative control: the same world un-rotated (Mapping muted) must not pass
    scene = _scene(rotated=False)
    plain = _kajiya(scene, tmp_path / "plain.exr", spp)
    err_plain = rel_mse(plain, ref)
    print(f"un-rotated control: mean ratio {plain.mean() / ref.mean():.4f}, relMSE {err_plain:.3e}")
    assert err_plain > 2.0 * floor, (err_plain, floor)


def test_mapped_world_pdf_is_consistent(kajiya):
    from kajiya.engine_core.lights.world import build_world, eval_radiance, pdf, sample
    from kajiya.addon.export.world import mapping_linear

    rng = np.random.default_rng(3)
    image = rng.uniform(0.1, 1.0, (16, 32, 3))
    image[5:7, 10:12] = 50.0
    a, _ = mapping_linear('POINT', (0, 0, 0), (0.3, -0.7, 1.9), (1.0, 2.0, 0.5))
    world = build_world(np.zeros(3), image, a)
    # integral of the pdf over the sphere by quadrature (a fine equal-area grid)
    n = 800
    z = 1.0 - 2.0 * (np.arange(n) + 0.5) / n
    phi = 2.0 * np.pi * (np.arange(2 * n) + 0.5) / (2 * n)
    zz, pp = np.meshgrid(z, phi, indexing="ij")
    r = np.sqrt(1.0 - zz ** 2)
    d = np.stack([r * np.cos(pp), r * np.sin(pp), zz], -1).reshape(-1, 3)
    total = pdf(world, d).sum() * 4.0 * np.pi / len(d)
    assert abs(total - 1.0) < 5e-3, total
    # the sampled directions' pdf equals pdf(); their mean radiance/pdf estimates the integral of the radiance
    wi, radiance, p = sample(world, rng.uniform(size=(200000, 2)))
    assert np.allclose(p, pdf(world, wi), rtol=1e-6)
    from kajiya.engine_core import LUMINANCE as lum
    exact = (eval_radiance(world, d) @ lum).sum() * 4.0 * np.pi / len(d)
    estimate = np.mean((radiance @ lum) / p)
    assert abs(estimate / exact - 1.0) < 0.01, (estimate, exact)
    # negative control: the map-space pdf without the Jacobian is no density over the sphere
    length = np.linalg.norm(d @ a.T, axis=1)
    no_jacobian = pdf(world, d) * length ** 3 / abs(np.linalg.det(a))
    assert abs(no_jacobian.sum() * 4.0 * np.pi / len(d) - 1.0) > 0.05
