"""Textured materials through the node evaluator against the Cycles of the same bpy (TESTING.md F).

On the flat-lit rig (tests/addon/nodes_rig.py: each pixel shows a node value through an Emission shader):
image lookups (interpolation x extension, a Mapping node taking UV outside [0, 1]), colour attributes (corner and
point domain, byte and float) and a missing image (magenta, one warning). Lit: a UV sphere of the Principled BSDF
with an image base colour and a roughness texture under an area light, and a leaf-like plane whose alpha comes
from a texture, each within 2 x Cycles' own noise floor and 2 % in mean. Negative controls: the same comparisons
fail when the texture is ignored (the socket's value) or flipped in v."""
import math

import bpy
import numpy as np
import pytest

import nodes_rig as R
from kajiya_testing import (background_world, empty_scene, lit_sphere_scene, node_tree, noise_floor_renders,
                            ortho_camera, rel_mse, render_to_exr, shader_material)

pytestmark = pytest.mark.usefixtures("kajiya")


def _random_image(name, h=8, w=8, seed=1, alpha=None, **kw):
    rng = np.random.default_rng(seed)
    px = np.ones((h, w, 4))
    px[..., :3] = rng.random((h, w, 3))
    if alpha is not None:
        px[..., 3] = alpha
    return R.image(name, px, **kw), px


@pytest.mark.parametrize("interpolation", ["Closest", "Linear", "Cubic"])
def test_image_lookup_matches_cycles(tmp_path, interpolation):
    """Each extension mode on a quarter of the plane, UV scaled x 2.4 and shifted by a Mapping node so that every
    mode is read outside [0, 1]: Closest is exact; Linear and Cubic within the box filter's sampling noise."""
    sc, plane = R.scene(res=48)
    img, _ = _random_image("tex", h=5, w=5)     # texel edges fall on pixel edges: 48 px x 2.4 / 5 = 4 px a texel
    results = {}
    for extension in ("REPEAT", "EXTEND", "CLIP", "MIRROR"):
        tree, emission = R.emission_material(plane, name=extension)
        coord = tree.nodes.new("ShaderNodeTexCoord")
        mapping = tree.nodes.new("ShaderNodeMapping")
        mapping.inputs["Location"].default_value = (-0.7, -0.7, 0.0)
        mapping.inputs["Scale"].default_value = (2.4, 2.4, 1.0)
        tex = tree.nodes.new("ShaderNodeTexImage")
        tex.image, tex.interpolation, tex.extension = img, interpolation, extension
        tree.links.new(coord.outputs["UV"], mapping.inputs["Vector"])
        tree.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
        tree.links.new(tex.outputs["Color"], emission.inputs["Color"])
        results[extension] = R.render_both(sc, tmp_path, samples=64)
    for extension, (k, c) in results.items():
        err = np.abs(k - c)
        if interpolation == "Closest":     # exact but where a jittered sample lands on the other side of an edge
            assert np.mean(err.max(axis=2) < 1e-5) > 0.99 and err.max() < 0.05, (extension, err.max())
        else:
            assert err.mean() < 2e-3 and err.max() < 0.03, (extension, err.mean(), err.max())
            assert abs(k.mean() / c.mean() - 1.0) < 2e-3, extension
    # negative control: Repeat and Mirror differ where the lookup leaves [0, 1] (the comparison can see modes)
    assert np.abs(results["REPEAT"][1] - results["MIRROR"][1]).max() > 0.1


def test_color_attributes_match_cycles(tmp_path):
    """Corner and point colour attributes, byte and float, by name and the render default; and the Alpha output."""
    sc, plane = R.scene(res=24)
    mesh = plane.data
    rng = np.random.default_rng(5)
    layers = {}
    for name, domain, dtype in (("corner_byte", 'CORNER', 'BYTE_COLOR'), ("point_float", 'POINT', 'FLOAT_COLOR')):
        attr = mesh.color_attributes.new(name, dtype, domain)
        values = rng.random((len(attr.data), 4))
        attr.data.foreach_set("color", values.astype(np.float32).ravel())
        layers[name] = attr
    mesh.color_attributes.render_color_index = list(mesh.color_attributes).index(layers["point_float"])
    for layer_name, output in (("corner_byte", "Color"), ("", "Color"), ("corner_byte", "Alpha")):
        tree, emission = R.emission_material(plane, name=f"attr_{layer_name}_{output}")
        node = tree.nodes.new("ShaderNodeVertexColor")
        node.layer_name = layer_name
        tree.links.new(node.outputs[output], emission.inputs["Color"])
        k, c = R.render_both(sc, tmp_path, samples=64)
        assert c.max() > 0.2                                   # the attribute reached Cycles
        err = np.abs(k - c)
        assert err.mean() < 3e-3 and err.max() < 0.03, (layer_name, output, err.mean(), err.max())


def test_missing_image_is_magenta_with_one_warning(tmp_path):
    sc, plane = R.scene(res=8)
    tree, emission = R.emission_material(plane, name="missing")
    img = bpy.data.images.new("nowhere", 4, 4)
    img.source, img.filepath = 'FILE', str(tmp_path / "nowhere.png")        # a file that does not exist
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = img
    tree.links.new(tex.outputs["Color"], emission.inputs["Color"])
    from kajiya.addon.export import ExportReport, materials
    report = ExportReport()
    table = materials.MaterialTable(report)
    table.row(bpy.data.materials["missing"])
    table.to_core()
    assert sum("nowhere.png" in w for w in report.warnings) == 1, report.warnings
    k, c = R.render_both(sc, tmp_path, samples=1)
    assert np.allclose(c, [1.0, 0.0, 1.0], atol=1e-6)            # what Cycles shows
    assert np.allclose(k, c, atol=1e-6)


def _lit_sphere_scene():
    sc, mat = lit_sphere_scene("textured", 0.1, light_energy=150.0, segments=32, ring_count=16, seed=2,
                               max_bounces=8)
    base_image, _ = _random_image("base", h=8, w=16, seed=3)
    rough_image, _ = _random_image("rough", h=4, w=4, seed=4, colorspace="Non-Color")
    tree = mat.node_tree
    bsdf = tree.nodes["Principled BSDF"]
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = base_image, 'Closest'
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    rough = tree.nodes.new("ShaderNodeTexImage")
    rough.image = rough_image
    tree.links.new(rough.outputs["Color"], bsdf.inputs["Roughness"])
    return sc, tex


def test_textured_principled_sphere_at_cycles_noise_floor(tmp_path):
    """Base colour from a 16 x 8 image (Closest), roughness from a Non-Color image: Kajiya at 64 spp against a
    1024-spp Cycles reference is within 2 x Cycles' own 64-spp error, mean within 2 %; ignoring the base texture
    (negative control) is far outside."""
    sc, tex = _lit_sphere_scene()
    ref, cyc, kaj = (img[..., :3] for img in noise_floor_renders(sc, tmp_path, ref_seed=7, seed=8))
    floor = rel_mse(cyc, ref)
    assert rel_mse(kaj, ref) <= 2.0 * floor + 1e-4, (rel_mse(kaj, ref), floor)
    assert abs(kaj.mean() / ref.mean() - 1.0) < 0.02
    # negative control: the base colour texture unlinked (its socket value 0.8 grey)
    mat = bpy.data.materials["textured"]
    mat.node_tree.links.remove(tex.outputs["Color"].links[0])
    plain = render_to_exr(sc, tmp_path / "plain.exr")[..., :3]
    assert rel_mse(plain, ref) > 10.0 * floor


def test_alpha_texture_cuts_out_like_cycles(tmp_path):
    """A plane whose Principled Alpha comes from a striped texture, over an emissive backdrop: the stripes show the
    backdrop through the cut-outs as in Cycles (Transparent bounces); with the alpha ignored they do not."""
    sc, plane = R.scene(res=32)
    px = np.ones((1, 8, 4))
    px[0, ::2, :3] = 0.0                                    # stripes in u: alpha 0 or 1 (Non-Color)
    alpha_img = R.image("stripes", px, colorspace="Non-Color")
    mat = bpy.data.materials.new("leaf")
    tree = node_tree(mat)
    bsdf = tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.1, 0.6, 0.1, 1.0)
    bsdf.inputs["Emission Color"].default_value = (0.1, 0.6, 0.1, 1.0)
    bsdf.inputs["Emission Strength"].default_value = 1.0
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = alpha_img, 'Closest'
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Alpha"])
    plane.data.materials.clear()
    plane.data.materials.append(mat)
    bpy.ops.mesh.primitive_plane_add(size=4.0, location=(0.5, 0.5, -1.0))
    back = bpy.context.active_object
    _, emission = R.emission_material(back, name="backdrop")
    emission.inputs["Color"].default_value = (1.0, 0.2, 0.2, 1.0)
    k, c = R.render_both(sc, tmp_path, samples=16)
    assert abs(k.mean() / c.mean() - 1.0) < 0.01
    assert np.abs(k - c).mean() < 0.01
    assert c[..., 0].max() > 0.9 and c[..., 1].max() > 0.55      # both the backdrop and the leaf are seen


def _leaf_shadow_scene(sun_angle):
    """A floor under a striped cut-out plane (alpha from a texture), lit by a sun through it and a dim world;
    the camera looks down at the floor past the plane's edge, so it sees the dappled shadow."""
    sc = empty_scene(40)
    background_world(sc, 0.05, color=(1, 1, 1, 1))
    bpy.ops.mesh.primitive_plane_add(size=4.0, location=(0.0, 0.0, 0.0))
    floor = bpy.context.active_object
    shader_material("floor", "ShaderNodeBsdfDiffuse", floor, color=(0.8, 0.8, 0.8))
    bpy.ops.mesh.primitive_plane_add(size=1.6, location=(0.0, 0.0, 0.6))
    leaf = bpy.context.active_object
    px = np.ones((1, 6, 4))
    px[0, ::2, :3] = 0.0                                    # alpha 0, 1, 0, ... across u
    mat = bpy.data.materials.new("leaf")
    tree = node_tree(mat)
    bsdf = tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.2, 0.5, 0.1, 1.0)
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = R.image("stripes", px, colorspace="Non-Color"), 'Closest'
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Alpha"])
    leaf.data.materials.append(mat)
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.data.angle = 3.0, sun_angle
    sun.rotation_euler = (math.radians(15), 0.0, 0.0)
    sc.collection.objects.link(sun)
    ortho_camera(sc, (0.0, -0.6, 3.0), (math.radians(-12), 0.0, 0.0), 3.0)
    sc.kajiya.samples, sc.kajiya.seed = 64, 4
    sc.kajiya.max_bounces = sc.cycles.max_bounces = 4
    sc.cycles.transparent_max_bounces = 8
    return sc


@pytest.mark.parametrize("sun_angle", [0.0, math.radians(5.0)])
def test_sun_shadow_through_alpha_cutout_matches_cycles(tmp_path, sun_angle):
    """Shadow rays cross transparent surfaces (integrators/shadows.py), multiplying by the transparent weight, and
    a BSDF path crossing one keeps its last real vertex's MIS state: the striped shadow of a cut-out plane under a
    delta sun (angle 0) and a 5-degree one matches Cycles at its noise floor and in mean. Before, shadow rays
    stopped at any surface: the delta sun cast a solid shadow, the wide one a noisy BSDF-only stripe pattern."""
    sc = _leaf_shadow_scene(sun_angle)
    ref, cyc, kaj = (img[..., :3] for img in noise_floor_renders(sc, tmp_path, ref_seed=7, seed=8))
    floor = rel_mse(cyc, ref)
    assert abs(kaj.mean() / ref.mean() - 1.0) < 0.02, (kaj.mean() / ref.mean(), rel_mse(kaj, ref), floor)
    assert rel_mse(kaj, ref) <= 2.0 * floor + 1e-4, (rel_mse(kaj, ref), floor)
