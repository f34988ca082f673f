"""A flat-lit rig for shader-node tests: an orthographic camera looking straight down at a unit plane (UV 0..1 over
the frame, Generated = UV, object space = world) whose material is an Emission shader of strength 1 fed by the node
graph under test, so each pixel shows the node's value directly (no lighting, no noise but the box filter's
footprint). Rendered by Kajiya and by the Cycles of the same bpy (an independent reference, TESTING.md)."""
import bpy
import numpy as np

from kajiya_testing import (background_world, empty_scene, ortho_camera, render_cycles, render_to_exr,
                            shader_material)

RES = 32


def scene(res=RES):
    """An empty scene with the camera and a plane; returns (scene, plane object)."""
    sc = empty_scene(res)
    background_world(sc, 0.0)
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.5, 0.5, 0.0))
    plane = bpy.context.active_object
    ortho_camera(sc, (0.5, 0.5, 2.0))
    sc.kajiya.samples, sc.kajiya.seed = 16, 1
    return sc, plane


def emission_material(plane, name="nodes"):
    """A material whose surface is an Emission shader (strength 1) on ``plane``; returns (tree, emission node)."""
    mat, emission = shader_material(name, "ShaderNodeEmission", strength=1.0)
    plane.data.materials.clear()
    plane.data.materials.append(mat)
    return mat.node_tree, emission


def render_both(sc, tmp_path, samples=16):
    """(Kajiya RGB, Cycles RGB), (H, W, 3) float64, both at ``samples`` spp with the box filter."""
    sc.render.engine = 'KAJIYA'
    sc.kajiya.samples = samples
    kajiya = render_to_exr(sc, tmp_path / "kajiya.exr")[..., :3]
    cycles = render_cycles(sc, tmp_path / "cycles.exr", samples, max_bounces=0)[..., :3]
    return kajiya, cycles


def image(name, pixels, colorspace="sRGB", alpha_mode='STRAIGHT', is_float=False):
    """A packed-in-memory Blender image from (H, W, 4) float pixels, rows bottom to top."""
    h, w = pixels.shape[:2]
    img = bpy.data.images.new(name, w, h, alpha=True, float_buffer=is_float)
    img.colorspace_settings.name = colorspace
    img.alpha_mode = alpha_mode
    img.pixels.foreach_set(np.ascontiguousarray(pixels, np.float32).ravel())
    img.pack()
    return img


def sine_height(tree, coord):
    """The bump tests' height 0.04 sin(14 x) + 0.03 sin(9 y + 1) of the vector socket ``coord`` (UV or a position,
    meters) as Math nodes in ``tree``; returns its output socket."""
    sep = tree.nodes.new("ShaderNodeSeparateXYZ")
    tree.links.new(coord, sep.inputs[0])

    def wave(axis, k, phase, amplitude):
        mul = tree.nodes.new("ShaderNodeMath")
        mul.operation, mul.use_clamp = 'MULTIPLY_ADD', False
        tree.links.new(sep.outputs[axis], mul.inputs[0])
        mul.inputs[1].default_value, mul.inputs[2].default_value = k, phase
        sine = tree.nodes.new("ShaderNodeMath")
        sine.operation = 'SINE'
        tree.links.new(mul.outputs[0], sine.inputs[0])
        scale = tree.nodes.new("ShaderNodeMath")
        scale.operation = 'MULTIPLY'
        tree.links.new(sine.outputs[0], scale.inputs[0])
        scale.inputs[1].default_value = amplitude
        return scale.outputs[0]
    add = tree.nodes.new("ShaderNodeMath")
    add.operation = 'ADD'
    tree.links.new(wave(0, 14.0, 0.0, 0.04), add.inputs[0])
    tree.links.new(wave(1, 9.0, 1.0, 0.03), add.inputs[1])
    return add.outputs[0]
