"""Texture Coordinate > Camera and > Window against Cycles (TESTING.md F), through the flat-lit rig's Emission.

The unit plane of nodes_rig is seen by the rig's orthographic camera and by a perspective camera turned and shifted
(so neither coordinate is symmetric); the coordinate is mapped to colour by c / 4 + 1/2 (Emission keeps no negative
colour) and compared per pixel with Cycles' render of the same graph. Negative control: the camera's z not negated
(Blender's camera space instead of Cycles') fails.
"""
import math

import bpy
import numpy as np
import pytest

import nodes_rig as R

pytestmark = pytest.mark.usefixtures("kajiya")


def _scene(output, view, scale=(0.25, 0.25, 0.25)):
    sc, plane = R.scene()
    tree, emission = R.emission_material(plane, f"coords {output}")
    coords = tree.nodes.new("ShaderNodeTexCoord")
    mad = tree.nodes.new("ShaderNodeVectorMath")
    mad.operation = 'MULTIPLY_ADD'
    mad.inputs[1].default_value, mad.inputs[2].default_value = scale, (0.5, 0.5, 0.5)
    tree.links.new(coords.outputs[output], mad.inputs[0])
    tree.links.new(mad.outputs[0], emission.inputs["Color"])
    if view == "perspective":
        cam = sc.camera
        cam.data.type, cam.data.lens = 'PERSP', 35.0
        cam.data.shift_x, cam.data.shift_y = 0.1, -0.05
        cam.location, cam.rotation_euler = (0.7, 0.1, 1.6), (math.radians(15.0), 0.0, math.radians(10.0))
    return sc


def _inside(image):
    """Pixels whose 3 x 3 neighbourhood is all on the plane (the world is black): the plane's edge pixels are
    partly covered, and their coverage is each engine's own sampling noise."""
    on = image.max(axis=2) > 0.0
    inner = on.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(on, dy, axis=0), dx, axis=1)
    inner[[0, -1], :] = inner[:, [0, -1]] = False
    return inner


@pytest.mark.parametrize("output", ["Camera", "Window"])
@pytest.mark.parametrize("view", ["orthographic", "perspective"])
def test_camera_and_window_coordinates_match_cycles(tmp_path, output, view):
    kajiya, cycles = R.render_both(_scene(output, view), tmp_path)
    seen = _inside(cycles)
    assert seen.mean() > 0.15
    err = np.abs(kajiya - cycles)[seen]
    # the box filter averages a linear coordinate over the pixel: both engines take its mean, up to noise
    assert err.mean() < 2e-3 and err.max() < 2e-2, (err.mean(), err.max())


def test_negative_control_blender_camera_space_fails(tmp_path):
    """Kajiya renders the graph with z's scale negated (what Blender's camera space would give), Cycles the plain
    one: they must differ."""
    kajiya, _ = R.render_both(_scene("Camera", "perspective", scale=(0.25, 0.25, -0.25)), tmp_path / "negated")
    _, cycles = R.render_both(_scene("Camera", "perspective"), tmp_path / "plain")
    seen = _inside(cycles)
    assert np.abs(kajiya - cycles)[seen].mean() > 1e-2
