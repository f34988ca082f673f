"""Cycles' microfiber sheen on the Principled BSDF, Kajiya against the Cycles of the same bpy.

A smooth sphere (base blue 0.1/0.2/0.5, Specular IOR Level 0.5, sheen weight 1, tint white, sheen roughness 0.3 and
0.8) in a white furnace and under an area light, full path tracing: other scenes than the table's fitting data
(tools/make_sheen_table.py measured a bare Sheen BSDF under delta suns, direct light only), so the layering of the
sheen over the specular layer and the base, the area light and the indirect bounces are all under test. Kajiya
passes when the sphere's mean is within 2 % of Cycles' and, per pixel, relMSE(Kajiya 64 spp, Cycles 1024 spp) is
within 2x Cycles' own 64-spp relMSE (TESTING.md F), relMSE = mean((x - r)² / (r² + 0.01)).
"""
import math

import bpy
import numpy as np
import pytest

from kajiya_testing import node_tree, render_cycles, render_to_exr

RES = 40
BASE = (0.1, 0.2, 0.5)


def _scene(furnace):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = RES
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.view_settings.view_transform = 'Standard'
    bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32, radius=1.0)
    sphere = bpy.context.active_object
    sphere.data.shade_smooth()
    mat = bpy.data.materials.new("sheen")
    node_tree(mat)
    sphere.data.materials.append(mat)
    cam_data = bpy.data.cameras.new("cam")
    cam_data.type, cam_data.ortho_scale = 'ORTHO', 2.2
    cam = bpy.data.objects.new("cam", cam_data)
    cam.location, cam.rotation_euler = (0.0, -5.0, 0.0), (math.radians(90), 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    world = bpy.data.worlds.new("world")
    scene.world = world
    background = node_tree(world).nodes["Background"]
    background.inputs["Strength"].default_value = 1.0 if furnace else 0.0
    background.inputs["Color"].default_value = (1, 1, 1, 1)
    if not furnace:                     # behind and above the sphere, to its side: the sheen's grazing rim lights up
        light = bpy.data.lights.new("area", 'AREA')
        light.energy, light.size = 300.0, 1.0
        obj = bpy.data.objects.new("area", light)
        obj.location, obj.rotation_euler = (1.8, 1.5, 1.5), (math.radians(-50), math.radians(45), 0.0)
        scene.collection.objects.link(obj)
    scene.kajiya.samples, scene.kajiya.seed = 64, 3
    scene.kajiya.max_bounces = scene.cycles.max_bounces = 16
    return scene, mat


def _set(mat, roughness, weight=1.0):
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*BASE, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.5
    bsdf.inputs["Sheen Weight"].default_value = weight
    bsdf.inputs["Sheen Roughness"].default_value = roughness
    bsdf.inputs["Sheen Tint"].default_value = (1.0, 1.0, 1.0, 1.0)


def _rel_mse(x, ref, seen):
    return float(np.mean((x[seen][:, :3] - ref[seen][:, :3]) ** 2 / (ref[seen][:, :3] ** 2 + 0.01)))


def _compare(scene, tmp_path):
    """(mean ratio Kajiya / Cycles reference, relMSE Kajiya, relMSE Cycles 64 spp) on the sphere's pixels."""
    ref = render_cycles(scene, tmp_path / "ref.exr", samples=1024, seed=1)
    cyc = render_cycles(scene, tmp_path / "c64.exr", samples=64, seed=2)
    scene.render.engine = 'KAJIYA'
    kaj = render_to_exr(scene, tmp_path / "k.exr")
    seen = ref[..., 3] > 0.999
    assert seen.sum() > 0.6 * RES * RES
    ratio = kaj[seen][:, :3].mean() / ref[seen][:, :3].mean()
    return ratio, _rel_mse(kaj, ref, seen), _rel_mse(cyc, ref, seen)


CASES = [(furnace, r) for furnace in (True, False) for r in (0.3, 0.8)]


@pytest.mark.parametrize("furnace, roughness", CASES,
                         ids=[f"{'furnace' if f else 'area'}-r{r}" for f, r in CASES])
def test_principled_sheen_matches_cycles(kajiya, tmp_path, furnace, roughness):
    scene, mat = _scene(furnace)
    _set(mat, roughness)
    ratio, k_err, c_err = _compare(scene, tmp_path)
    assert abs(ratio - 1.0) < 0.02, (ratio, k_err, c_err)
    assert k_err <= 2.0 * c_err + 1e-5, (ratio, k_err, c_err)


def test_negative_control_dropping_the_sheen_is_caught(kajiya, tmp_path, monkeypatch):
    """With Kajiya's sheen dropped (Cycles keeps it) the same comparison fails: the test can see the sheen."""
    from kajiya.addon.export import materials
    real = materials._principled_closure
    monkeypatch.setattr(materials, "_principled_closure", lambda *a, **kw: real(*a, **{**kw, "sheen": 0.0}))
    scene, mat = _scene(furnace=False)
    _set(mat, 0.8)
    ratio, k_err, c_err = _compare(scene, tmp_path)
    assert abs(ratio - 1.0) > 0.05 and k_err > 2.0 * c_err, (ratio, k_err, c_err)


def test_sheen_bsdf_node_in_a_furnace(kajiya, tmp_path):
    """The standalone Sheen BSDF (Microfiber, white, roughness 0.5) alone: its albedo, sphere mean within 2 %."""
    scene, mat = _scene(furnace=True)
    nodes = mat.node_tree.nodes
    sheen = nodes.new("ShaderNodeBsdfSheen")
    sheen.distribution = 'MICROFIBER'
    sheen.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    sheen.inputs["Roughness"].default_value = 0.5
    output = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    mat.node_tree.links.new(sheen.outputs[0], output.inputs["Surface"])
    ratio, k_err, c_err = _compare(scene, tmp_path)
    assert abs(ratio - 1.0) < 0.02, (ratio, k_err, c_err)
    assert k_err <= 2.0 * c_err + 1e-5, (ratio, k_err, c_err)
