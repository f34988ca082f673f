"""The exporter against bpy's own numbers: triangle counts, world transforms, materials, camera projection."""
import bpy

from kajiya_testing import node_tree
import pytest
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector


def _export(kajiya, width=None, height=None):
    from kajiya.addon.export import export_scene
    scene = bpy.context.scene
    w = width or scene.render.resolution_x
    h = height or scene.render.resolution_y
    return export_scene(bpy.context.evaluated_depsgraph_get(), w, h)


def _expected_world_positions(depsgraph):
    """Per-instance world-space vertices via mathutils, one vertex at a time (independent of the exporter)."""
    out = []
    for inst in depsgraph.object_instances:
        if inst.object.type != 'MESH' or (not inst.is_instance and not inst.show_self):
            continue
        mesh = inst.object.to_mesh()
        if len(mesh.polygons):
            out += [tuple(inst.matrix_world @ v.co) for v in mesh.vertices]
        inst.object.to_mesh_clear()
    return np.array(out)


def test_cornell_box_counts_and_transforms(open_scene, kajiya):
    open_scene("cornell_box")
    scene, camera, report = _export(kajiya)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    n_tri = 0
    for obj in bpy.context.scene.objects:
        if obj.type == 'MESH':
            mesh = obj.evaluated_get(depsgraph).data
            mesh.calc_loop_triangles()
            n_tri += len(mesh.loop_triangles)
    assert len(scene.triangles) == n_tri == report.n_triangles
    assert np.allclose(scene.positions, _expected_world_positions(depsgraph), atol=1e-6)
    assert not report.warnings
    # the emitter: one material with emission (15, 12.75, 9) and two triangles
    emissive = np.flatnonzero(scene.materials.emission.max(axis=1) > 0)
    assert len(emissive) == 1
    assert np.allclose(scene.materials.emission[emissive[0]], [15.0, 12.75, 9.0], rtol=1e-6)
    assert np.sum(scene.material_idx == emissive[0]) == 2
    # every face is flat: no corner normals are exported (the core shades with the geometric normal)
    assert all(obj.data.normals_domain == 'FACE' for obj in bpy.context.scene.objects if obj.type == 'MESH')
    assert scene.normals is None


def test_camera_projection_matches_blender(open_scene, kajiya):
    open_scene("cornell_box")
    b_scene = bpy.context.scene
    b_scene.render.resolution_x, b_scene.render.resolution_y = 320, 200     # non-square: exercises sensor fit
    b_scene.camera.data.shift_x = 0.1
    b_scene.camera.data.shift_y = -0.05
    _, cam, _ = _export(kajiya, 320, 200)
    m_inv = np.linalg.inv(cam.world_from_camera)
    x0, x1, y0, y1 = cam.frame
    rng = np.random.default_rng(0)
    for p in rng.uniform([-0.9, -0.5, 0.1], [0.9, 1.9, 1.9], size=(20, 3)):
        expected = world_to_camera_view(b_scene, b_scene.camera, Vector(p))
        local = m_inv @ np.append(p, 1.0)
        x, y = local[0] / -local[2], local[1] / -local[2]
        ndc = ((x - x0) / (x1 - x0), (y - y0) / (y1 - y0))
        assert np.allclose(ndc, (expected.x, expected.y), atol=1e-6), (ndc, tuple(expected))


def test_modifiers_instances_and_material_slots(kajiya):
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, 0))
    cube = bpy.context.active_object
    mod = cube.modifiers.new("array", 'ARRAY')
    mod.count = 3
    red, blue = bpy.data.materials.new("red"), bpy.data.materials.new("blue")
    cube.data.materials.append(red)
    cube.data.materials.append(blue)
    for i, poly in enumerate(cube.data.polygons):
        poly.material_index = i % 2
    coll = bpy.data.collections.new("instanced")
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.active_object
    for c in plane.users_collection:
        c.objects.unlink(plane)
    coll.objects.link(plane)
    for k in range(2):
        empty = bpy.data.objects.new(f"inst{k}", None)
        empty.instance_type = 'COLLECTION'
        empty.instance_collection = coll
        empty.location = (0, 0, 5 + k)
        bpy.context.scene.collection.objects.link(empty)
    bpy.ops.object.camera_add(location=(0, -10, 0), rotation=(np.pi / 2, 0, 0))
    bpy.context.scene.camera = bpy.context.active_object
    scene, _, report = _export(kajiya, 32, 32)
    assert len(scene.triangles) == 12 * 3 + 2 * 2          # array of 3 cubes + 2 instances of a 2-triangle plane
    assert report.n_instances == 3
    assert report.n_objects == 2                            # the cube, and the plane read once for both instances
    plane_z = scene.positions[scene.triangles[-4:]][..., 2]
    assert np.allclose(np.sort(np.unique(plane_z)), [5, 6])
    # two slots -> two rows, alternating per face (two triangles per face); the plane has no material
    names = scene.materials.names
    slots = [names[i] for i in scene.material_idx[:12]]
    assert slots == ["red", "red", "blue", "blue"] * 3
    assert any("without material" in w for w in report.warnings)


def test_unsupported_shader_falls_back_with_one_warning(kajiya):
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add()
    obj = bpy.context.active_object
    mat = bpy.data.materials.new("toon")
    tree = node_tree(mat)
    bsdf = tree.nodes.new("ShaderNodeBsdfToon")
    tree.links.new(bsdf.outputs[0], tree.get_output_node('ALL').inputs["Surface"])
    obj.data.materials.append(mat)
    bpy.ops.object.camera_add(location=(0, -6, 0), rotation=(np.pi / 2, 0, 0))
    bpy.context.scene.camera = bpy.context.active_object
    scene, _, report = _export(kajiya, 16, 16)
    toon = [w for w in report.warnings if "toon" in w]
    assert len(toon) == 1 and "diffuse grey 0.8" in toon[0]
    assert np.allclose(scene.materials.albedo[0], 0.8)


def test_smooth_and_flat_corner_normals(kajiya):
    """Corner normals equal Blender's (rotated and scaled object): flat faces give the face normal."""
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, location=(1, 2, 3))
    sphere = bpy.context.active_object
    sphere.rotation_euler = (0.3, 0.2, 0.1)
    sphere.scale = (1.0, 2.0, 0.5)
    bpy.ops.object.shade_smooth()
    bpy.ops.mesh.primitive_cube_add(location=(5, 0, 0))           # flat
    bpy.ops.object.camera_add(location=(0, -10, 0), rotation=(np.pi / 2, 0, 0))
    bpy.context.scene.camera = bpy.context.active_object
    scene, _, _ = _export(kajiya, 16, 16)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    expected, is_cube = [], []
    for inst in depsgraph.object_instances:                     # the exporter's order
        if inst.object.type != 'MESH':
            continue
        mesh = inst.object.data
        normal_matrix = inst.matrix_world.to_3x3().inverted().transposed()
        for tri in mesh.loop_triangles:
            expected.append([tuple((normal_matrix @ mesh.corner_normals[i].vector).normalized()) for i in tri.loops])
            is_cube.append(inst.object.name == "Cube")
    assert np.allclose(scene.normals, np.array(expected), atol=1e-5)
    is_cube = np.array(is_cube)
    tri = scene.positions[scene.triangles[is_cube]]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    face_n /= np.linalg.norm(face_n, axis=1, keepdims=True)
    assert np.allclose(scene.normals[is_cube], face_n[:, None, :], atol=1e-5)
    smooth = scene.normals[~is_cube]
    assert not np.allclose(smooth[:, 0], smooth[:, 1])                # interpolated, not faceted


def _grouped_glass_material():
    """A material whose surface comes from a node group: Group(Color, Roughness) -> Mix(Glass, Diffuse) inside,
    with the group's Color input fed by an RGB node outside and a reroute on the way to the output."""
    group = bpy.data.node_groups.new("GlassyGroup", "ShaderNodeTree")
    group.interface.new_socket("Color", in_out='INPUT', socket_type='NodeSocketColor')
    group.interface.new_socket("Roughness", in_out='INPUT', socket_type='NodeSocketFloat')
    group.interface.new_socket("Shader", in_out='OUTPUT', socket_type='NodeSocketShader')
    g_in, g_out = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    glass, diffuse = group.nodes.new("ShaderNodeBsdfGlass"), group.nodes.new("ShaderNodeBsdfDiffuse")
    mix = group.nodes.new("ShaderNodeMixShader")
    mix.inputs["Fac"].default_value = 0.25
    glass.inputs["IOR"].default_value = 1.33
    group.links.new(g_in.outputs["Color"], glass.inputs["Color"])
    group.links.new(g_in.outputs["Roughness"], glass.inputs["Roughness"])
    group.links.new(glass.outputs[0], mix.inputs[1])
    group.links.new(diffuse.outputs[0], mix.inputs[2])
    group.links.new(mix.outputs[0], g_out.inputs["Shader"])
    mat = bpy.data.materials.new("grouped")
    tree = node_tree(mat)
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    node.inputs["Roughness"].default_value = 0.5
    rgb = tree.nodes.new("ShaderNodeRGB")
    rgb.outputs[0].default_value = (0.9, 0.5, 0.2, 1.0)
    reroute = tree.nodes.new("NodeReroute")
    tree.links.new(rgb.outputs[0], node.inputs["Color"])
    tree.links.new(node.outputs["Shader"], reroute.inputs[0])
    tree.links.new(reroute.outputs[0], out.inputs["Surface"])
    return mat


@pytest.mark.parametrize("inline", [True, False])
def test_node_groups_are_flattened(kajiya, monkeypatch, inline):
    """Blender 5 inlines node groups; on 4.2-4.5 (no inline_shader_nodes) the exporter follows them itself.
    Both give the same lobes: 0.75 glass (tint from the RGB node, roughness 0.5 -> alpha 0.25, IOR 1.33) and
    0.25 diffuse (the node's default 0.8)."""
    from kajiya.addon.export import ExportReport, materials
    bpy.ops.wm.read_homefile(use_empty=True)
    mat = _grouped_glass_material()
    if not inline:
        monkeypatch.setattr(materials, "_shader_tree", lambda b_mat: (b_mat.node_tree, None))
    report = ExportReport()
    closure = materials.convert_material(mat, report)
    assert not report.warnings, report.warnings
    assert np.allclose(closure.rgb["glass_tint"], 0.75 * np.array([0.9, 0.5, 0.2]), atol=1e-6)
    assert np.isclose(closure.par["glass_alpha"], 0.25) and np.isclose(closure.par["glass_eta"], 1.33)
    assert np.allclose(closure.rgb["albedo"], 0.25 * 0.8, atol=1e-6)


def test_a_normal_map_is_not_dropped_silently(kajiya):
    """A node the evaluator does not know, linked into the Principled Normal input, is named in a warning (it used
    to be ignored quietly)."""
    from kajiya.addon.export import ExportReport, materials
    bpy.ops.wm.read_homefile(use_empty=True)
    mat = bpy.data.materials.new("bumpy")
    tree = node_tree(mat)
    node = tree.nodes.new("ShaderNodeVectorDisplacement")      # nothing the evaluator compiles
    tree.links.new(node.outputs[0], tree.nodes["Principled BSDF"].inputs["Normal"])
    report = ExportReport()
    materials.convert_material(mat, report)
    assert any("Vector Displacement" in w and "'bumpy'" in w for w in report.warnings), report.warnings
