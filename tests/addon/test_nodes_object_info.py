"""Object Info against Cycles (TESTING.md F), through Emission on the flat-lit rig's camera.

Four small planes, each its own object (location, viewport colour and alpha, pass index) and two materials of
different pass indices, show Object Info's Location (scaled into [0, 1]), Color, Alpha, Random, Object Index and
Material Index as colours; Kajiya's pixels must equal Cycles' (a flat emitter: the box filter's coverage at the
planes' edges is left out). Negative control: Random read as 0.5 everywhere differs.
"""
import bpy
import numpy as np
import pytest

import nodes_rig as R
from kajiya_testing import shader_material

pytestmark = pytest.mark.usefixtures("kajiya")

OUTPUTS = ["Location", "Color", "Alpha", "Random", "Object Index", "Material Index"]


def _scene(output, constant_random=False):
    sc, plane = R.scene(res=48)
    bpy.data.objects.remove(plane)
    materials = []
    for k, index in enumerate((3, 7)):
        mat, emission = shader_material(f"info {k}", "ShaderNodeEmission", strength=1.0)
        mat.pass_index = index
        tree = mat.node_tree
        info = tree.nodes.new("ShaderNodeObjectInfo")
        value = info.outputs[output]
        if output == "Location":
            scale = tree.nodes.new("ShaderNodeVectorMath")
            scale.operation = 'MULTIPLY'
            scale.inputs[1].default_value = (1.0, 1.0, 0.5)
            tree.links.new(value, scale.inputs[0])
            value = scale.outputs[0]
        elif output in {"Object Index", "Material Index"}:
            scale = tree.nodes.new("ShaderNodeMath")
            scale.operation = 'MULTIPLY'
            scale.inputs[1].default_value = 0.1
            tree.links.new(value, scale.inputs[0])
            value = scale.outputs[0]
        if constant_random and output == "Random":
            value = None                               # the negative control: grey instead of Random
        if value is not None:
            tree.links.new(value, emission.inputs["Color"])
        else:
            emission.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1.0)
        materials.append(mat)
    for k, (x, y) in enumerate(((0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75))):
        bpy.ops.mesh.primitive_plane_add(size=0.4, location=(x, y, 0.1 * k))
        obj = bpy.context.active_object
        obj.name = f"plane {k}"
        obj.color = (0.2 + 0.2 * k, 0.9 - 0.2 * k, 0.5, 0.3 + 0.15 * k)
        obj.pass_index = 2 + 3 * k
        obj.data.materials.append(materials[k % 2])
    return sc


def _inside(image):
    on = image.max(axis=2) > 0.0
    inner = on.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(on, dy, axis=0), dx, axis=1)
    return inner


@pytest.mark.parametrize("output", OUTPUTS)
def test_object_info_matches_cycles(tmp_path, output):
    kajiya, cycles = R.render_both(_scene(output), tmp_path)
    seen = _inside(cycles) & _inside(kajiya)
    assert seen.mean() > 0.2
    err = np.abs(kajiya - cycles)[seen]
    assert err.max() < 1e-4, (output, err.max())


def test_negative_control_constant_random_differs(tmp_path):
    kajiya, _ = R.render_both(_scene("Random", constant_random=True), tmp_path / "grey")
    _, cycles = R.render_both(_scene("Random"), tmp_path / "random")
    seen = _inside(cycles) & _inside(kajiya)
    assert np.abs(kajiya - cycles)[seen].max() > 0.05
