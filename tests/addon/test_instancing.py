"""Instancing through bpy: one geometry-nodes modifier instancing two meshes exports and renders each instance with
its own mesh and material, and instances of one mesh (geometry nodes or collection instances) still share one read.

Every geometry-nodes instance reports its host as ``inst.object.original`` and its generated mesh is named "Mesh",
so only the evaluated data block tells a cube from a cone (an exporter keyed by the object got cones everywhere).
"""
import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from kajiya_testing import node_tree, render_to_exr

SPACING = 3.0       # points of the Mesh Line along x; a cube spans 2 and a cone's base 2 units: no overlap


def _export(width=16, height=16):
    from kajiya.addon.export import export_scene
    return export_scene(bpy.context.evaluated_depsgraph_get(), width, height)


def _top_camera():
    """The scene's camera: orthographic, 12 units wide, looking down -z at the points (+y up in the image)."""
    b_cam = bpy.data.cameras.new("top")
    b_cam.type, b_cam.ortho_scale = 'ORTHO', 12.0
    cam = bpy.data.objects.new("top", b_cam)
    cam.location = (4.5, 0.0, 10.0)
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.scene.camera = cam
    return cam


def _input(node, *names):
    """A node's input socket by the first of ``names`` it has. The sockets used here have the same names in 4.2 and
    5.3; a Blender that renames one fails here with the names the node does have."""
    for name in names:
        if name in node.inputs:
            return node.inputs[name]
    raise KeyError(f"{node.bl_idname} has none of {names}: {[s.name for s in node.inputs]}")


def _diffuse(name, rgb):
    mat = bpy.data.materials.new(name)
    tree = node_tree(mat)
    tree.nodes.clear()
    out, bsdf = tree.nodes.new("ShaderNodeOutputMaterial"), tree.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (*rgb, 1.0)
    tree.links.new(bsdf.outputs[0], out.inputs["Surface"])
    return mat


def _instancer(n_points, with_cone=True):
    """A fresh file with one object whose geometry-nodes modifier puts, on a Mesh Line of ``n_points`` points
    SPACING apart on x, Instance on Points with Pick Instance on and the point index choosing (wrapped) between
    a Cube primitive (size 2, material "blue") and a Cone primitive (radius 1, depth 2, material "red"); without
    the cone, every point gets the cube. The host's own mesh is empty."""
    bpy.ops.wm.read_homefile(use_empty=True)
    host = bpy.data.objects.new("instancer", bpy.data.meshes.new("host"))
    bpy.context.scene.collection.objects.link(host)
    tree = bpy.data.node_groups.new("cubes_and_cones", 'GeometryNodeTree')
    tree.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    host.modifiers.new("instancing", 'NODES').node_group = tree
    nodes, links = tree.nodes, tree.links
    line = nodes.new("GeometryNodeMeshLine")
    _input(line, "Count").default_value = n_points
    _input(line, "Offset").default_value = (SPACING, 0.0, 0.0)
    prototypes = nodes.new("GeometryNodeGeometryToInstance")
    for kind, rgb in (("Cube", (0.05, 0.05, 0.8)), ("Cone", (0.8, 0.05, 0.05)))[:2 if with_cone else 1]:
        prim = nodes.new(f"GeometryNodeMesh{kind}")
        if kind == "Cube":
            _input(prim, "Size").default_value = (2.0, 2.0, 2.0)
        else:
            _input(prim, "Radius Bottom").default_value = 1.0
            _input(prim, "Depth").default_value = 2.0
        set_mat = nodes.new("GeometryNodeSetMaterial")
        _input(set_mat, "Material").default_value = _diffuse("blue" if kind == "Cube" else "red", rgb)
        links.new(prim.outputs["Mesh"], set_mat.inputs["Geometry"])
        links.new(set_mat.outputs["Geometry"], _input(prototypes, "Geometry"))
    on_points = nodes.new("GeometryNodeInstanceOnPoints")
    links.new(line.outputs["Mesh"], _input(on_points, "Points"))
    links.new(prototypes.outputs[0], _input(on_points, "Instance"))
    _input(on_points, "Pick Instance").default_value = True
    links.new(nodes.new("GeometryNodeInputIndex").outputs[0], _input(on_points, "Instance Index"))
    links.new(on_points.outputs[0], nodes.new("NodeGroupOutput").inputs[0])
    _top_camera()
    return host


def _blender_instances():
    """What Blender itself says each instance is, one vertex at a time (independent of the exporter's cache):
    [(x of its origin, 'cube' | 'cone', (V, 3) world vertices, loop-triangle count, material names)]."""
    out = []
    for inst in bpy.context.evaluated_depsgraph_get().object_instances:
        if not inst.is_instance or inst.object.type != 'MESH':
            continue
        mesh = inst.object.data
        mesh.calc_loop_triangles()
        kind = {8: "cube", 33: "cone"}[len(mesh.vertices)]
        world = np.array([tuple(inst.matrix_world @ v.co) for v in mesh.vertices])
        names = {m.name for m in mesh.materials if m is not None}
        out.append((inst.matrix_world.translation.x, kind, world, len(mesh.loop_triangles), names))
    return out


def test_geometry_nodes_instances_of_two_meshes_export_their_own_mesh(kajiya):
    _instancer(4)
    scene, _, report = _export()
    truth = _blender_instances()
    assert sorted(x for x, *_ in truth) == pytest.approx([0.0, 3.0, 6.0, 9.0])
    kinds = [kind for _, kind, *_ in sorted(truth, key=lambda t: t[0])]
    assert sorted(kinds) == ["cone", "cone", "cube", "cube"] and kinds[0] != kinds[1] == kinds[3]  # index picks
    # the exporter places each instance's own vertices, in the depsgraph's order
    expected = np.concatenate([w for _, _, w, _, _ in truth])
    assert scene.positions.shape == expected.shape          # 4 x 33 vertices when every instance got the cone
    assert np.allclose(scene.positions, expected, atol=1e-5)
    # around each point: that mesh's triangles (12 for the cube, 62 for the cone) with that mesh's material
    centroid = scene.positions[scene.triangles].mean(axis=1)
    names = np.array(scene.materials.names)[scene.material_idx]
    for x, kind, world, n_tri, mat_names in truth:
        here = np.abs(centroid[:, 0] - x) < SPACING / 2
        assert here.sum() == n_tri == (12 if kind == "cube" else 62), (x, kind, here.sum())
        assert set(names[here]) == mat_names == {"blue" if kind == "cube" else "red"}
        placed = scene.positions[np.unique(scene.triangles[here])]
        box = [[x - 1, -1, -1], [x + 1, 1, 1]] if kind == "cube" else [[x - 1, -1, 0], [x + 1, 1, 2]]  # cone: base z=0
        assert np.allclose([placed.min(0), placed.max(0)], box, atol=1e-5)
        assert np.allclose([world.min(0), world.max(0)], box, atol=1e-5)
    assert len(scene.triangles) == report.n_triangles == 2 * 12 + 2 * 62
    assert report.n_instances == 4
    assert report.n_objects == 3            # the host (no faces of its own) and one read per mesh


def test_geometry_nodes_instances_of_one_mesh_share_one_read(kajiya):
    _instancer(50, with_cone=False)
    scene, _, report = _export()
    assert report.n_instances == 50 and len(scene.triangles) == 50 * 12
    assert report.n_objects == 2            # the host and the cube, read once
    centers = SPACING * np.arange(50)
    assert np.allclose(np.unique(np.round(scene.positions[:, 0], 5)), np.sort(np.r_[centers - 1, centers + 1]))


def test_collection_instances_of_one_mesh_keep_object_materials(kajiya):
    """Two objects sharing one mesh, materials linked to the object (red, blue), instanced twice by a collection:
    one read per object (not per instance, not one for both: their slots differ)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    red = bpy.context.active_object
    blue = red.copy()
    red.data.materials.append(None)
    coll = bpy.data.collections.new("pair")
    materials = _diffuse("red", (0.8, 0.05, 0.05)), _diffuse("blue", (0.05, 0.05, 0.8))
    for obj, x, mat in zip((red, blue), (0.0, 3.0), materials):
        for c in obj.users_collection:
            c.objects.unlink(obj)
        coll.objects.link(obj)
        obj.location.x = x
        obj.material_slots[0].link = 'OBJECT'
        obj.material_slots[0].material = mat
    for k in range(2):
        empty = bpy.data.objects.new(f"inst{k}", None)
        empty.instance_type, empty.instance_collection = 'COLLECTION', coll
        empty.location.z = 5.0 * k
        bpy.context.scene.collection.objects.link(empty)
    _top_camera()
    scene, _, report = _export()
    assert report.n_instances == 4 and report.n_objects == 2 and len(scene.triangles) == 4 * 12
    centroid_x = scene.positions[scene.triangles].mean(axis=1)[:, 0]
    names = np.array(scene.materials.names)[scene.material_idx]
    assert set(names[centroid_x < 1.5]) == {"red"} and set(names[centroid_x > 1.5]) == {"blue"}


def test_geometry_nodes_cubes_and_cones_render(kajiya, tmp_path):
    """Top view (orthographic, white world, 8 px per unit): each cube is blue and fills the corners of its 2x2
    square; each cone is red and leaves them to the world (its base has radius 1)."""
    _instancer(4)
    truth = {round(x): kind for x, kind, *_ in _blender_instances()}
    b_scene = bpy.context.scene
    cam = b_scene.camera
    world = bpy.data.worlds.new("white")
    tree = node_tree(world)
    background = next(n for n in tree.nodes if n.type == 'BACKGROUND')
    background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    background.inputs["Strength"].default_value = 1.0
    b_scene.world = world
    b_scene.render.resolution_x, b_scene.render.resolution_y, b_scene.render.resolution_percentage = 96, 32, 100
    b_scene.render.engine = 'KAJIYA'
    b_scene.kajiya.samples = 4
    rgb = render_to_exr(b_scene, tmp_path / "cubes_and_cones.exr")[..., :3]

    def pixel(x, y, z=1.0):
        ndc = world_to_camera_view(b_scene, cam, Vector((x, y, z)))
        return rgb[int((1.0 - ndc.y) * rgb.shape[0]), int(ndc.x * rgb.shape[1])]

    for x, kind in truth.items():
        side = pixel(x + 0.5, 0.0, 0.5)                  # on the cube's top, on the cone's flank
        corner = pixel(x + 0.85, 0.85)                   # inside the square, 1.2 from the cone's axis
        if kind == "cube":
            assert side[2] > 0.5 > 0.2 > side[0], (x, side)
            assert corner[2] > 0.5 > 0.2 > corner[0], (x, corner)
        else:
            assert side[0] > 0.5 > 0.2 > side[2], (x, side)
            assert np.allclose(corner, 1.0, atol=1e-6), (x, corner)
    assert sorted(truth.values()) == ["cone", "cone", "cube", "cube"]
