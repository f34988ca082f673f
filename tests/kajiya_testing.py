"""Helpers shared by the add-on tests: EXR reading and rendering through bpy."""
import pathlib

import numpy as np

import references
from references import CYCLES_MATCHED

REPO = pathlib.Path(__file__).resolve().parents[1]


def node_tree(b_id):
    """The shader node tree of a new Material, World or Light on every Blender (4.x makes none until use_nodes)."""
    import addon_loader
    return addon_loader.compat().ensure_node_tree(b_id)


def read_exr(path):
    """(H, W, C) float64 array of an EXR's first part, rows top to bottom; channels RGB(A) in order."""
    return references.read_exr(path)[0]


def render_to_exr(scene, path):
    """Render ``scene`` with its engine through bpy.ops.render.render and return the EXR it wrote (H, W, C)."""
    import bpy
    settings = scene.render.image_settings
    settings.file_format = 'OPEN_EXR'
    settings.color_depth = '32'
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    # Exceptions inside render() are printed and swallowed by Blender: the file is the proof.
    assert pathlib.Path(path).exists(), "the render wrote no image"
    return read_exr(path)


_CYCLES_ONCE = {}


def render_cycles(scene, path, samples, seed=0, max_bounces=None, once=None):
    """Render ``scene`` with Cycles as a plain path tracer (references.CYCLES_MATCHED).

    ``once``: a key that names the scene (e.g. (__name__, case)) for fixtures that build the same scene once per
    Kajiya backend: Cycles renders it with these samples, seed and bounces the first time in this process and the
    later calls get a copy of that image (the backends' renders differ; Cycles' would be the same). A call whose
    scene differs from the first one's in its size or its objects' names is an error, not a stale image."""
    if once is not None:
        key = (once, samples, seed, max_bounces)
        names = (scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage,
                 sorted(o.name for o in scene.objects))
        if key not in _CYCLES_ONCE:
            _CYCLES_ONCE[key] = names, render_cycles(scene, path, samples, seed, max_bounces)
        first, image = _CYCLES_ONCE[key]
        assert first == names, f"render_cycles(once={once!r}) was given another scene: {first} then {names}"
        return image.copy()
    old = scene.render.engine
    scene.render.engine = 'CYCLES'
    for key, value in CYCLES_MATCHED.items():
        setattr(scene.cycles, key, value)
    scene.cycles.samples, scene.cycles.seed = samples, seed
    if max_bounces is not None:
        scene.cycles.max_bounces = max_bounces
    try:
        return render_to_exr(scene, path)
    finally:
        scene.render.engine = old


def open_with_kajiya(name, samples=2):
    """Open blend_scenes/<name>.blend with Kajiya selected at ``samples`` spp; returns the scene."""
    import addon_loader
    scene, _ = addon_loader.open_scene(name, engine='KAJIYA')
    scene.kajiya.samples = samples
    return scene


def rel_mse(x, ref):
    """TESTING.md F: mean((x - r)^2 / (r^2 + 0.01))."""
    return float(np.mean((x - ref) ** 2 / (ref ** 2 + 0.01)))


def floor_figures(kajiya, cycles, reference):
    """TESTING.md F's figures: Kajiya's image mean over the reference's, relMSE(Kajiya, ref) and Cycles' own
    relMSE at equal samples (the noise floor)."""
    return {"mean": float(kajiya.mean() / reference.mean()), "rel_mse": rel_mse(kajiya, reference),
            "floor": rel_mse(cycles, reference)}


def at_noise_floor(f, mean_tol=0.01, eps=1e-4):
    """The rule on floor_figures: mean within ``mean_tol`` and relMSE within 2x the floor + ``eps``."""
    return abs(f["mean"] - 1.0) < mean_tol and f["rel_mse"] <= 2.0 * f["floor"] + eps


def empty_scene(width, height=None, view_transform='Standard'):
    """An empty scene (the home file's empty state) at ``width`` x ``height`` (square by default) px, 100 %."""
    import bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, width if height is None else height
    scene.render.resolution_percentage = 100
    if view_transform is not None:
        scene.view_settings.view_transform = view_transform
    return scene


def background_world(scene, strength, color=None, name="world"):
    """A new world on ``scene``: its Background at ``strength`` (and ``color``, RGBA, when given); returns the node."""
    import bpy
    scene.world = bpy.data.worlds.new(name)
    background = node_tree(scene.world).nodes["Background"]
    if color is not None:
        background.inputs["Color"].default_value = color
    background.inputs["Strength"].default_value = strength
    return background


def ortho_camera(scene, location, rotation=(0.0, 0.0, 0.0), scale=1.0):
    """An orthographic camera "cam" of ``ortho_scale`` ``scale`` at ``location``, ``rotation`` (Euler, radians),
    made the scene's camera; returns the object."""
    import bpy
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.type, cam.data.ortho_scale = 'ORTHO', scale
    cam.location, cam.rotation_euler = location, rotation
    scene.collection.objects.link(cam)
    scene.camera = cam
    return cam


def shader_material(name, shader, obj=None, color=None, strength=None):
    """A new material whose surface is one shader node (``shader``, a bl_idname; the default nodes removed), with
    its Color (RGB) and Strength inputs when given; appended to ``obj``'s slots when given. Returns (material, node)."""
    import bpy
    mat = bpy.data.materials.new(name)
    tree = node_tree(mat)
    for node in [n for n in tree.nodes if n.type != 'OUTPUT_MATERIAL']:
        tree.nodes.remove(node)
    out = next(n for n in tree.nodes if n.type == 'OUTPUT_MATERIAL')
    node = tree.nodes.new(shader)
    if color is not None:
        node.inputs["Color"].default_value = (*color, 1.0)
    if strength is not None:
        node.inputs["Strength"].default_value = strength
    tree.links.new(node.outputs[0], out.inputs["Surface"])
    if obj is not None:
        obj.data.materials.append(mat)
    return mat, node


def area_light(scene, energy, location, rotation, size=1.0):
    """An area light "area" of ``energy`` W and ``size`` m at ``location``, ``rotation`` (Euler, radians)."""
    import bpy
    light = bpy.data.lights.new("area", 'AREA')
    light.energy, light.size = energy, size
    obj = bpy.data.objects.new("area", light)
    obj.location, obj.rotation_euler = location, rotation
    scene.collection.objects.link(obj)
    return obj


def lit_sphere_scene(material, world_strength, light_energy=None, light_location=(1.5, -2.5, 2.0),
                     light_rotation=(50.0, 0.0, 30.0), res=40, segments=64, ring_count=32, film_transparent=False,
                     seed=3, max_bounces=16):
    """The lit-sphere scene of the Principled, sheen and textured tests: a smooth UV sphere of radius 1 at the origin
    with a new material ``material`` (Blender's default Principled BSDF), seen by an orthographic camera (scale 2.2)
    from -y, in a white world of ``world_strength``, under an area light of ``light_energy`` W (none when None) at
    ``light_location`` turned by ``light_rotation`` (degrees); Kajiya at 64 spp, ``seed``, and ``max_bounces`` for
    both engines. Returns (scene, material)."""
    import math

    import bpy
    scene = empty_scene(res)
    scene.render.film_transparent = film_transparent
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=ring_count, radius=1.0)
    sphere = bpy.context.active_object
    sphere.data.shade_smooth()
    mat = bpy.data.materials.new(material)
    node_tree(mat)
    sphere.data.materials.append(mat)
    ortho_camera(scene, (0.0, -5.0, 0.0), (math.radians(90), 0.0, 0.0), 2.2)
    background_world(scene, world_strength, color=(1, 1, 1, 1))
    if light_energy is not None:
        area_light(scene, light_energy, light_location, tuple(math.radians(a) for a in light_rotation))
    scene.kajiya.samples, scene.kajiya.seed = 64, seed
    scene.kajiya.max_bounces = scene.cycles.max_bounces = max_bounces
    return scene, mat


def noise_floor_renders(scene, tmp_path, ref_seed, seed, ref_samples=1024, samples=64):
    """(Cycles reference at ``ref_samples``, Cycles at ``samples``, Kajiya at its own settings), full channels:
    the three images of TESTING.md F's noise-floor comparison. Leaves the scene on Kajiya."""
    ref = render_cycles(scene, tmp_path / "ref.exr", ref_samples, seed=ref_seed)
    cyc = render_cycles(scene, tmp_path / "cyc.exr", samples, seed=seed)
    scene.render.engine = 'KAJIYA'
    kaj = render_to_exr(scene, tmp_path / "kaj.exr")
    return ref, cyc, kaj


def environment_world(scene, image, name="env"):
    """A new world on ``scene`` whose Background colour is an Environment Texture of ``image``; returns
    (Background node, Environment Texture node)."""
    import bpy
    scene.world = bpy.data.worlds.new(name)
    tree = node_tree(scene.world)
    background = tree.nodes.get("Background") or tree.nodes.new("ShaderNodeBackground")
    tex = tree.nodes.new("ShaderNodeTexEnvironment")
    tex.image = image
    tree.links.new(tex.outputs["Color"], background.inputs["Color"])
    return background, tex
