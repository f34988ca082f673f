"""Cameras, resolutions and meshes at their extremes through bpy: each renders, or fails with a clear error."""
import bpy
import numpy as np
import pytest

from kajiya_testing import open_with_kajiya, render_cycles, render_to_exr, node_tree


def _furnace(samples=2):
    return open_with_kajiya("furnace", samples)


def test_orthographic_camera_matches_cycles(kajiya, tmp_path):
    scene = _furnace(samples=16)
    scene.camera.data.type = 'ORTHO'
    scene.camera.data.ortho_scale = 3.0
    kaj = render_to_exr(scene, tmp_path / "k.exr")[..., :3]
    cyc = render_cycles(scene, tmp_path / "c.exr", 16)[..., :3]
    sphere = np.abs(kaj - 0.8).max(axis=2) < 1e-4
    assert sphere.mean() > 0.2
    assert np.mean(np.abs(kaj - cyc).max(axis=2) < 0.02) > 0.97       # the same silhouette, pixel for pixel


@pytest.mark.parametrize("fov_deg", [1.0, 175.0])
def test_extreme_fields_of_view_render_finite(kajiya, tmp_path, fov_deg):
    scene = _furnace()
    scene.camera.data.angle = np.radians(fov_deg)
    img = render_to_exr(scene, tmp_path / "fov.exr")
    assert np.all(np.isfinite(img))
    assert img[..., :3].min() >= 0.8 - 1e-5                        # sphere (0.8) or world (1.0) only


def test_clip_start_and_end_are_honoured(kajiya, tmp_path):
    scene = _furnace()
    base = render_to_exr(scene, tmp_path / "base.exr")[..., 0]
    distance = (scene.camera.location - scene.objects["Sphere"].location).length if "Sphere" in scene.objects \
        else scene.camera.location.length
    scene.camera.data.clip_end = distance - 1.5                       # the sphere lies beyond clip_end
    far = render_to_exr(scene, tmp_path / "far.exr")[..., 0]
    scene.camera.data.clip_end = 1000.0
    scene.camera.data.clip_start = distance + 1.5                      # the sphere lies before clip_start
    near = render_to_exr(scene, tmp_path / "near.exr")[..., 0]
    assert base.min() < 0.81 and np.all(far == 1.0) and np.all(near == 1.0)


@pytest.mark.parametrize("size", [(4, 4), (4, 8192)])        # Blender's smallest is 4 x 4
def test_tiny_and_extreme_aspect_resolutions(kajiya, tmp_path, size):
    scene = _furnace(samples=1)
    scene.render.resolution_x, scene.render.resolution_y = size
    img = render_to_exr(scene, tmp_path / "r.exr")
    assert img.shape[:2] == (size[1], size[0]) and np.all(np.isfinite(img))


def test_camera_inside_a_closed_unlit_box_is_exactly_black(kajiya, tmp_path):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = 'KAJIYA'
    scene.render.resolution_x = scene.render.resolution_y = 16
    scene.kajiya.samples = 4
    bpy.ops.mesh.primitive_cube_add(size=4.0)
    bpy.ops.object.camera_add(location=(0, 0, 0), rotation=(1.2, 0.0, 0.3))
    scene.camera = bpy.context.active_object
    world = bpy.data.worlds.new("bright")
    scene.world = world
    node_tree(world).nodes["Background"].inputs["Strength"].default_value = 10.0
    img = render_to_exr(scene, tmp_path / "box.exr")
    assert np.all(img[..., :3] == 0.0)


def test_mirrored_cube_renders_like_the_original(kajiya, tmp_path):
    scene = _furnace(samples=4)
    sphere = next(o for o in scene.objects if o.type == 'MESH')
    a = render_to_exr(scene, tmp_path / "a.exr")
    sphere.scale = (-1.0, 1.0, 1.0)                                  # negative scale flips the winding
    b = render_to_exr(scene, tmp_path / "b.exr")
    assert np.mean(np.abs(a - b) < 1e-4) > 0.98


def test_mesh_without_faces_and_with_nan_vertices(kajiya, tmp_path, capfd):
    """Faceless, NaN and 1e30 m geometry: the render completes, finite, and says what it left out (the NaN
    triangle, and the 1e30 m one that float32 intersection cannot see), once each, with no numpy warning."""
    scene = _furnace()
    empty = bpy.data.meshes.new("empty")
    empty.from_pydata([(0, 0, 0), (1, 0, 0)], [(0, 1)], [])
    scene.collection.objects.link(bpy.data.objects.new("edges_only", empty))
    bad = bpy.data.meshes.new("bad")
    bad.from_pydata([(0, 0, 5), (1, 0, 5), (float("nan"), 1, 5)], [], [(0, 1, 2)])
    scene.collection.objects.link(bpy.data.objects.new("nan_tri", bad))
    huge = bpy.data.meshes.new("huge")
    huge.from_pydata([(3, 0, 5), (3.1, 0, 5), (3, 0.1, 1e30)], [], [(0, 1, 2)])
    scene.collection.objects.link(bpy.data.objects.new("huge_tri", huge))
    capfd.readouterr()
    img = render_to_exr(scene, tmp_path / "bad.exr")
    out = capfd.readouterr()
    assert np.all(np.isfinite(img)) and np.isclose(img[..., 0].min(), 0.8, atol=1e-5)
    text = out.out + out.err
    # one report each (4.2 also echoes the status line, which repeats the message: count the reports)
    assert text.count("Warning: 1 triangles dropped: a vertex is not a finite float32 number") == 1, text
    assert text.count("Warning: 1 triangles dropped: over 1e18 m across") == 1, text
    assert "RuntimeWarning" not in text, text


def test_zero_resolution_after_percentage_is_a_clear_error(kajiya, tmp_path):
    scene = _furnace()
    scene.render.resolution_x = scene.render.resolution_y = 4
    scene.render.resolution_percentage = 1                           # 4 px at 1 % is 0 px
    scene.render.filepath = str(tmp_path / "zero.exr")
    # Blender itself refuses before calling the engine ("Image too small"); the engine has its own check too
    with pytest.raises(RuntimeError, match="too small|Resolution 0x0 after percentage"):
        bpy.ops.render.render(write_still=True)
    scene.render.resolution_percentage = 100                          # and the next render works
    assert np.all(np.isfinite(render_to_exr(scene, tmp_path / "next.exr")))


def test_bad_materials_render_with_one_warning_each(kajiya, tmp_path):
    """NaN and out-of-range socket values, an empty slot, a Subsurface Scattering node: the render completes, each
    material warns once."""
    from kajiya.addon.export import export_scene
    scene = _furnace()
    sphere = next(o for o in scene.objects if o.type == 'MESH')
    nan_mat = bpy.data.materials.new("nan_values")
    bsdf = node_tree(nan_mat).nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = float("nan")
    bsdf.inputs["Base Color"].default_value = (5.0, -1.0, 0.5, 1.0)           # clamped to [0, 1]
    sss = bpy.data.materials.new("sss")
    node = node_tree(sss).nodes.new("ShaderNodeSubsurfaceScattering")
    sss.node_tree.links.new(node.outputs[0], sss.node_tree.get_output_node('ALL').inputs["Surface"])
    sphere.data.materials.clear()
    for m in (nan_mat, None, sss):
        sphere.data.materials.append(m)
    for i, poly in enumerate(sphere.data.polygons):
        poly.material_index = i % 3
    core_scene, _, report = export_scene(bpy.context.evaluated_depsgraph_get(), 64, 64)
    text = "\n".join(report.warnings)
    assert "nan_values" in text and "finite" in text
    assert "without material" in text
    assert "sss" in text and "Subsurface Scattering" in text
    assert len([w for w in report.warnings if "'sss'" in w]) == 1
    assert np.all(core_scene.materials.albedo <= 1.0) and np.all(core_scene.materials.albedo >= 0.0)
    img = render_to_exr(scene, tmp_path / "bad_materials.exr")
    assert np.all(np.isfinite(img))


def test_no_world_zero_strength_and_many_lights(kajiya, tmp_path):
    scene = _furnace()
    scene.world = None
    dark = render_to_exr(scene, tmp_path / "no_world.exr")
    assert np.all(dark[..., :3] == 0.0)
    for i in range(1000):                                          # a thousand small point lights
        data = bpy.data.lights.new(f"p{i}", 'POINT')
        data.energy = 0.5 if i % 10 else 0.0                       # some with zero power
        obj = bpy.data.objects.new(f"p{i}", data)
        obj.location = (np.cos(i) * 3, np.sin(i) * 3, 2 + (i % 7) * 0.1)
        scene.collection.objects.link(obj)
    lit = render_to_exr(scene, tmp_path / "lights.exr")
    assert np.all(np.isfinite(lit)) and lit[..., :3].max() > 0.0


@pytest.mark.parametrize("kind,setup", [
    ("SPOT", lambda d: setattr(d, "spot_size", np.radians(1.0))),        # Blender's smallest cone
    ("SPOT", lambda d: setattr(d, "spot_size", np.pi)),                   # 180 degrees
    ("SUN", lambda d: setattr(d, "angle", 0.0)),
    ("SUN", lambda d: setattr(d, "angle", np.pi)),
    ("AREA", lambda d: setattr(d, "size", 0.0)),
    ("POINT", lambda d: setattr(d, "energy", -100.0)),                    # negative power: skipped, warned
])
def test_light_extremes_render_finite(kajiya, tmp_path, kind, setup):
    scene = _furnace()
    scene.world = None
    data = bpy.data.lights.new("extreme", kind)
    data.energy = 100.0 if kind != 'SUN' else 3.0
    setup(data)
    obj = bpy.data.objects.new("extreme", data)
    obj.location = (0.0, -2.0, 3.0)
    scene.collection.objects.link(obj)
    img = render_to_exr(scene, tmp_path / "light.exr")
    assert np.all(np.isfinite(img)) and img[..., :3].min() >= 0.0
