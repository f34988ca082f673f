"""The Light Path node against Cycles (TESTING.md F: Cycles of the same bpy as the independent reference).

Three scenes, each a use artists make of the node:
- the ray's kind and depths shown as a colour: an orthographic camera sees an emitter directly (a camera ray) and,
  beside it, through a 45-degree mirror (a singular glossy reflection: depth 1, its length the mirror-to-wall
  distance), the emitter's colour built from Ray Length, Ray Depth, Is Camera/Reflection/Glossy/Singular Ray;
- an object that casts no shadow: Mix Shader(Is Shadow Ray, Diffuse, Transparent) on a blocker over a sun-lit
  floor;
- an emitter seen in one colour and lighting in another: Mix(Is Camera Ray, red, blue) as the Emission colour.
Each passes when Kajiya's relMSE against a 1024-spp Cycles render is within 2x Cycles' own at equal samples (plus
1e-5: these scenes are nearly noiseless) and the mean within 1 %; each has a negative control that fails the rule.
"""
import math

import bpy
import pytest

from kajiya_testing import (at_noise_floor, background_world, empty_scene, floor_figures, node_tree, ortho_camera,
                            render_cycles, render_to_exr)

pytestmark = pytest.mark.usefixtures("kajiya")

SPP, REF_SPP = 32, 1024


def _quad(name, corners, material):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(c) for c in corners], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    obj.data.materials.append(material)
    return obj


def _material(name):
    mat = bpy.data.materials.new(name)
    tree = node_tree(mat)
    for node in [n for n in tree.nodes if n.type != 'OUTPUT_MATERIAL']:
        tree.nodes.remove(node)
    return mat, tree, next(n for n in tree.nodes if n.type == 'OUTPUT_MATERIAL')


def _math(tree, operation, a, b):
    node = tree.nodes.new("ShaderNodeMath")
    node.operation = operation
    for i, value in enumerate((a, b)):
        if isinstance(value, (int, float)):
            node.inputs[i].default_value = value
        else:
            tree.links.new(value, node.inputs[i])
    return node.outputs[0]


def _ray_colour_material(skip=None):
    """Emission = (0.1 Ray Length, 0.5 Ray Depth + 0.25 Is Camera Ray, 0.2 Is Reflection + 0.3 Is Glossy +
    0.4 Is Singular); ``skip`` names an output left out (the negative controls)."""
    mat, tree, out = _material("ray colour")
    lp = tree.nodes.new("ShaderNodeLightPath").outputs

    def term(name, k):
        return 0.0 if name == skip else _math(tree, 'MULTIPLY', lp[name], k)
    x = term("Ray Length", 0.1)
    y = _math(tree, 'ADD', term("Ray Depth", 0.5), term("Is Camera Ray", 0.25))
    z = _math(tree, 'ADD', _math(tree, 'ADD', term("Is Reflection Ray", 0.2), term("Is Glossy Ray", 0.3)),
              term("Is Singular Ray", 0.4))
    combine = tree.nodes.new("ShaderNodeCombineXYZ")
    for i, value in enumerate((x, y, z)):
        if isinstance(value, float):
            combine.inputs[i].default_value = value
        else:
            tree.links.new(value, combine.inputs[i])
    emission = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(combine.outputs[0], emission.inputs["Color"])
    tree.links.new(emission.outputs[0], out.inputs["Surface"])
    return mat


def _mirror_scene(skip=None):
    """Camera (orthographic, looking down) over an emitter quad (x < 0, z = 0) and a mirror tilted 45 degrees
    (x > 0) that sends its rays toward -x, onto an emitter wall at x = -3."""
    sc = empty_scene(32)
    background_world(sc, 0.0)
    ortho_camera(sc, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), 2.0)
    emitter = _ray_colour_material(skip)
    _quad("floor", [(-1, -1, 0), (0, -1, 0), (0, 1, 0), (-1, 1, 0)], emitter)
    _quad("wall", [(-3, -1, -4), (-3, 1, -4), (-3, 1, 4), (-3, -1, 4)], emitter)
    mat, tree, out = _material("mirror")
    glossy = tree.nodes.new("ShaderNodeBsdfGlossy")
    glossy.inputs["Roughness"].default_value = 0.0
    glossy.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    tree.links.new(glossy.outputs[0], out.inputs["Surface"])
    # the mirror's normal (-1, 0, 1)/sqrt(2): rays going -z leave toward -x
    _quad("mirror", [(0, -1, -0.5), (1, -1, 0.5), (1, 1, 0.5), (0, 1, -0.5)], mat)
    sc.kajiya.max_bounces = sc.cycles.max_bounces = 2
    return sc


def _shadow_scene(shadow_aware=True):
    """A sun-lit diffuse floor under a blocker whose material is Mix Shader(Is Shadow Ray, Diffuse, Transparent):
    seen, but casting no shadow (``shadow_aware`` False: a plain Diffuse blocker, which does)."""
    sc = empty_scene(32)
    background_world(sc, 0.1)
    ortho_camera(sc, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), 3.0)
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.data.angle = 2.0, 0.0
    sun.rotation_euler = (math.radians(30.0), 0.0, 0.0)
    sc.collection.objects.link(sun)
    floor, tree, out = _material("floor")
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    tree.links.new(diffuse.outputs[0], out.inputs["Surface"])
    _quad("floor", [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], floor)
    blocker, tree, out = _material("blocker")
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (0.2, 0.6, 0.2, 1.0)
    if shadow_aware:
        mix = tree.nodes.new("ShaderNodeMixShader")
        transparent = tree.nodes.new("ShaderNodeBsdfTransparent")
        tree.links.new(tree.nodes.new("ShaderNodeLightPath").outputs["Is Shadow Ray"], mix.inputs["Fac"])
        tree.links.new(diffuse.outputs[0], mix.inputs[1])
        tree.links.new(transparent.outputs[0], mix.inputs[2])
        tree.links.new(mix.outputs[0], out.inputs["Surface"])
    else:
        tree.links.new(diffuse.outputs[0], out.inputs["Surface"])
    _quad("blocker", [(-0.4, -0.4, 0.8), (0.4, -0.4, 0.8), (0.4, 0.4, 0.8), (-0.4, 0.4, 0.8)], blocker)
    sc.kajiya.max_bounces = sc.cycles.max_bounces = 3
    return sc


def _two_colour_scene(use_light_path=True):
    """A floor lit only by an emitter panel above it whose Emission colour is Mix(Is Camera Ray, blue, red): the
    camera sees the panel red and the floor lit blue (``use_light_path`` False: red everywhere)."""
    sc = empty_scene(32)
    background_world(sc, 0.0)
    ortho_camera(sc, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), 3.0)
    floor, tree, out = _material("floor")
    tree.links.new(tree.nodes.new("ShaderNodeBsdfDiffuse").outputs[0], out.inputs["Surface"])
    _quad("floor", [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], floor)
    panel, tree, out = _material("panel")
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type = 'RGBA'
    mix.inputs["A"].default_value = (0.1, 0.2, 1.0, 1.0)
    mix.inputs["B"].default_value = (1.0, 0.1, 0.05, 1.0)
    if use_light_path:
        tree.links.new(tree.nodes.new("ShaderNodeLightPath").outputs["Is Camera Ray"], mix.inputs["Factor"])
    else:
        mix.inputs["Factor"].default_value = 1.0
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 12.0
    tree.links.new(mix.outputs["Result"], emission.inputs["Color"])
    tree.links.new(emission.outputs[0], out.inputs["Surface"])
    # facing down (winding), over the floor's left half, small for its height (Kajiya samples a triangle by area,
    # Cycles a close one by solid angle: a large panel near the floor would compare the two samplers' noise)
    _quad("panel", [(-1.2, -0.3, 2), (-1.2, 0.3, 2), (-0.6, 0.3, 2), (-0.6, -0.3, 2)], panel)
    sc.kajiya.max_bounces = sc.cycles.max_bounces = 3
    return sc


SCENES = {"mirror": _mirror_scene, "shadow": _shadow_scene, "two_colour": _two_colour_scene}
CONTROLS = {"mirror": lambda: _mirror_scene(skip="Is Singular Ray"), "shadow": lambda: _shadow_scene(False),
            "two_colour": lambda: _two_colour_scene(False)}


def _kajiya(sc, path):
    sc.render.engine = 'KAJIYA'
    sc.kajiya.samples, sc.kajiya.seed = SPP, 1
    return render_to_exr(sc, path)[..., :3]


_figures = floor_figures


def _passes(f):
    return at_noise_floor(f, eps=1e-5)         # these scenes are nearly noiseless


@pytest.fixture(scope="module")
def references(tmp_path_factory):
    out = {}
    for name, build in SCENES.items():
        path = tmp_path_factory.mktemp(f"lp_{name}")
        sc = build()
        out[name] = tuple(render_cycles(sc, path / f"cycles_{spp}.exr", spp, seed=seed, max_bounces=sc.kajiya.max_bounces)
                          [..., :3] for spp, seed in ((SPP, 7), (REF_SPP, 3)))
    return out


@pytest.mark.parametrize("name", list(SCENES))
def test_light_path_matches_cycles(references, tmp_path, name):
    f = _figures(_kajiya(SCENES[name](), tmp_path / "kajiya.exr"), *references[name])
    print(name, f)
    assert _passes(f), f


@pytest.mark.parametrize("name", list(SCENES))
def test_negative_control_fails(references, tmp_path, name):
    f = _figures(_kajiya(CONTROLS[name](), tmp_path / "control.exr"), *references[name])
    print(name, "control", f)
    assert not _passes(f), f
