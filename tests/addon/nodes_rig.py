"""A flat-lit rig for shader-node tests: an orthographic camera looking straight down at a unit plane (UV 0..1 over
the frame, Generated = UV, object space = world) whose material is an Emission shader of strength 1 fed by the node
graph under test, so each pixel shows the node's value directly (no lighting, no noise but the box filter's
footprint). Rendered by Kajiya and by the Cycles of the same bpy (an independent reference, TESTING.md)."""
import bpy
import numpy as np

from kajiya_testing import node_tree, render_cycles, render_to_exr

RES = 32


def scene(res=RES):
    """An empty scene with the camera and a plane; returns (scene, plane object)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    sc = bpy.context.scene
    sc.render.resolution_x = sc.render.resolution_y = res
    sc.render.resolution_percentage = 100
    sc.view_settings.view_transform = 'Standard'
    sc.world = bpy.data.worlds.new("world")
    node_tree(sc.world).nodes["Background"].inputs["Strength"].default_value = 0.0
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.5, 0.5, 0.0))
    plane = bpy.context.active_object
    cam_data = bpy.data.cameras.new("cam")
    cam_data.type, cam_data.ortho_scale = 'ORTHO', 1.0
    cam = bpy.data.objects.new("cam", cam_data)
    cam.location = (0.5, 0.5, 2.0)
    sc.collection.objects.link(cam)
    sc.camera = cam
    sc.kajiya.samples, sc.kajiya.seed = 16, 1
    return sc, plane


def emission_material(plane, name="nodes"):
    """A material whose surface is an Emission shader (strength 1) on ``plane``; returns (tree, emission node)."""
    mat = bpy.data.materials.new(name)
    tree = node_tree(mat)
    for node in [n for n in tree.nodes if n.type != 'OUTPUT_MATERIAL']:
        tree.nodes.remove(node)
    out = next(n for n in tree.nodes if n.type == 'OUTPUT_MATERIAL')
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 1.0
    tree.links.new(emission.outputs[0], out.inputs["Surface"])
    plane.data.materials.clear()
    plane.data.materials.append(mat)
    return tree, emission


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
