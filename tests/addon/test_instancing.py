"""Instancing through bpy: one geometry-nodes modifier instancing two meshes exports and renders each instance with
its own mesh and material, and instances of one mesh (geometry nodes or collection instances) still share one read.

Every geometry-nodes instance reports its host as ``inst.object.original`` and its generated mesh is named "Mesh",
so only the evaluated data block tells a cube from a cone (an exporter keyed by the object got cones everywhere).
"""
import bpy
import numpy as np
import pytest
from bench_instancing import geometry_nodes_host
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
    host, tree = geometry_nodes_host("cubes_and_cones")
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


@pytest.fixture(params=["written", "placed"])
def placed(request, monkeypatch):
    """Both ways a repeated mesh reaches the core: written out as triangles (the default below 2^18 triangles of
    copies) and kept placed (Scene.placements: Embree instances on the compiled backend)."""
    from kajiya.addon.export import mesh
    if request.param == "placed":
        monkeypatch.setattr(mesh, "INSTANCE_MIN_TRIANGLES", 0)
    return request.param == "placed"


def test_geometry_nodes_cubes_and_cones_render(kajiya, tmp_path, placed):
    """Top view (orthographic, white world, 8 px per unit): each cube is blue and fills the corners of its 2x2
    square; each cone is red and leaves them to the world (its base has radius 1)."""
    _instancer(4)
    scene, _, _ = _export()
    assert (scene.placements is not None) == placed
    if placed:                          # both meshes kept, two copies each, none written out
        assert len(scene.triangles) == 0 and sorted(np.bincount(scene.placements.proto)) == [2, 2]
        assert sorted(len(p.triangles) for p in scene.placements.prototypes) == [12, 62]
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


# --- Instancing at scale --------------------------------------------------------------------------------------------
# Many instances are recorded in bulk (geometry-nodes instances from the GeometrySet attributes on Blender 4.3+, a
# light loop over object_instances otherwise) and placed per mesh with NumPy: the arrays must still be Blender's.

GRID = (100, 50)    # points of the Mesh Grid: 5000 instances


def _many_instancer():
    """A transformed host whose geometry-nodes modifier puts, on a 100 x 50 grid of points 1 apart, randomly
    rotated and scaled instances picked at random between a smooth ico sphere made by the nodes (20 triangles,
    material "red") and an existing cube object (12 triangles, material "blue") instanced through Object Info:
    two kinds of instance reference, one of them nested."""
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(size=0.6, location=(0.0, 0.0, -50.0))
    cube = bpy.context.active_object
    cube.data.materials.append(_diffuse("blue", (0.0, 0.0, 0.0)))
    host, tree = geometry_nodes_host("many")
    host.location, host.rotation_euler, host.scale = (0.5, -0.25, 0.0), (0.0, 0.0, 0.1), (1.0, 1.0, 1.0)
    nodes, links = tree.nodes, tree.links
    grid = nodes.new("GeometryNodeMeshGrid")
    _input(grid, "Vertices X").default_value, _input(grid, "Vertices Y").default_value = GRID
    _input(grid, "Size X").default_value, _input(grid, "Size Y").default_value = GRID[0] - 1.0, GRID[1] - 1.0
    ico = nodes.new("GeometryNodeMeshIcoSphere")
    _input(ico, "Radius").default_value, _input(ico, "Subdivisions").default_value = 0.4, 1
    smooth, set_mat = nodes.new("GeometryNodeSetShadeSmooth"), nodes.new("GeometryNodeSetMaterial")
    _input(set_mat, "Material").default_value = _diffuse("red", (0.0, 0.0, 0.0))
    links.new(ico.outputs["Mesh"], smooth.inputs[0])
    links.new(smooth.outputs[0], _input(set_mat, "Geometry"))
    info = nodes.new("GeometryNodeObjectInfo")
    _input(info, "Object").default_value = cube
    _input(info, "As Instance").default_value = True
    prototypes = nodes.new("GeometryNodeGeometryToInstance")
    links.new(set_mat.outputs[0], prototypes.inputs[0])
    links.new(info.outputs["Geometry"], prototypes.inputs[0])
    on_points = nodes.new("GeometryNodeInstanceOnPoints")
    links.new(grid.outputs["Mesh"], _input(on_points, "Points"))
    links.new(prototypes.outputs[0], _input(on_points, "Instance"))
    _input(on_points, "Pick Instance").default_value = True
    pick = nodes.new("FunctionNodeRandomValue")
    pick.data_type = 'INT'
    next(s for s in pick.inputs if s.name == "Max" and s.type == 'INT').default_value = 1
    links.new(next(s for s in pick.outputs if s.type == 'INT' and s.enabled), _input(on_points, "Instance Index"))
    turn, size = nodes.new("FunctionNodeRandomValue"), nodes.new("FunctionNodeRandomValue")
    turn.data_type = size.data_type = 'FLOAT_VECTOR'
    next(s for s in size.inputs if s.name == "Min" and s.type == 'VECTOR').default_value = (0.6, 0.6, 0.6)
    links.new(turn.outputs[0], _input(on_points, "Rotation"))
    links.new(size.outputs[0], _input(on_points, "Scale"))
    links.new(on_points.outputs[0], nodes.new("NodeGroupOutput").inputs[0])
    cam = _top_camera()
    cam.data.ortho_scale, cam.location = 16.0, (0.0, 0.0, 10.0)    # 16 x 8 units of the grid around its middle
    return host


def _instance_truth():
    """Blender's own account of every mesh it shows, in depsgraph order: (is_instance, matrix_world as a mathutils
    copy, the mesh's vertices (V, 3) in object space, loop-triangle count); independent of the exporter. Here
    that is the cube object itself, then the 5000 instances (the host has no faces)."""
    out = []
    for inst in bpy.context.evaluated_depsgraph_get().object_instances:
        if inst.object.type != 'MESH' or (not inst.is_instance and not inst.show_self):
            continue
        mesh = inst.object.data
        mesh.calc_loop_triangles()
        if len(mesh.loop_triangles):
            co = np.empty(len(mesh.vertices) * 3, np.float32)
            mesh.vertices.foreach_get("co", co)
            out.append((inst.is_instance, inst.matrix_world.copy(), co.reshape(-1, 3), len(mesh.loop_triangles)))
    return out


def test_five_thousand_instances_of_two_meshes_are_blenders(kajiya, monkeypatch):
    from kajiya.addon.export import mesh
    _many_instancer()
    bulk = hasattr(bpy.types.Object, "evaluated_geometry")
    if bulk:                # Blender 4.3+: no Python step per instance (the loop would fail the export)
        monkeypatch.setattr(mesh, "_record_loop", lambda *a: pytest.fail("bulk route not taken"))
    scene, _, report = _export()
    monkeypatch.undo()
    truth = _instance_truth()
    n_tri = [t for is_instance, _, _, t in truth if is_instance]
    assert len(n_tri) == GRID[0] * GRID[1] and len(truth) == report.n_instances == len(n_tri) + 1   # + the cube
    assert sorted(set(n_tri)) == [12, 20] and min(n_tri.count(12), n_tri.count(20)) > 2000   # both picked
    assert len(scene.triangles) == report.n_triangles == sum(t for *_, t in truth)
    # sampled instances: their vertices are Blender's matrix_world times Blender's mesh, in depsgraph order
    first = np.cumsum([0] + [len(co) for _, _, co, _ in truth])
    assert len(scene.positions) == first[-1]
    for i in np.random.default_rng(1).choice(len(truth), 25, replace=False):
        _, matrix, co, _ = truth[i]
        expected = [tuple(matrix @ Vector(v)) for v in co]
        assert np.allclose(scene.positions[first[i]:first[i + 1]], expected, atol=2e-5), i
    names = np.array(scene.materials.names)[scene.material_idx]
    assert np.sum(names == "red") == 20 * n_tri.count(20)
    assert np.sum(names == "blue") == 12 * (n_tri.count(12) + 1)
    assert scene.normals is not None and np.allclose(np.linalg.norm(scene.normals, axis=2), 1.0, atol=1e-5)
    # the loop over object_instances gives the same arrays bit for bit (on 4.2 both runs take it)
    monkeypatch.setattr(mesh, "BULK", False)
    loop, _, loop_report = _export()
    for name in ("positions", "triangles", "material_idx", "normals", "object_index"):
        assert np.array_equal(getattr(scene, name), getattr(loop, name)), name
    assert (loop_report.n_objects, loop_report.n_instances) == (report.n_objects, report.n_instances)


def test_five_thousand_instances_kept_placed_are_the_written_out_ones(kajiya, monkeypatch):
    """Kept placed (Scene.placements), the 5000 copies write out (Scene.flattened) to the very triangles the
    exporter writes: the same rows of vertex positions, materials and normals, bit for bit, in another order
    (the copies of each mesh after the rest)."""
    from kajiya.addon.export import mesh
    _many_instancer()
    written, _, report = _export()
    monkeypatch.setattr(mesh, "INSTANCE_MIN_TRIANGLES", 0)
    kept, _, kept_report = _export()
    assert written.placements is None and len(kept.placements.proto) == GRID[0] * GRID[1]
    assert len(kept.triangles) == 12 and kept_report.n_triangles == report.n_triangles     # the cube object itself
    flat = kept.flattened()

    def rows(scene):
        corners = scene.positions[scene.triangles].reshape(-1, 9)
        table = np.column_stack([corners, scene.material_idx, scene.normals.reshape(-1, 9)])
        return table[np.lexsort(table.T[::-1])]
    np.testing.assert_array_equal(rows(flat), rows(written))


def test_five_thousand_instances_render_where_cycles_does(kajiya, tmp_path, placed):
    """Black instances on a white world seen from above: Kajiya covers the pixels Cycles covers."""
    from kajiya_testing import render_cycles
    _many_instancer()
    b_scene = bpy.context.scene
    world = bpy.data.worlds.new("white")
    background = next(n for n in node_tree(world).nodes if n.type == 'BACKGROUND')
    background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    b_scene.world = world
    b_scene.render.resolution_x, b_scene.render.resolution_y, b_scene.render.resolution_percentage = 128, 64, 100
    b_scene.render.engine = 'KAJIYA'
    b_scene.kajiya.samples = 8
    ours = render_to_exr(b_scene, tmp_path / "kajiya.exr")[..., :3].mean(axis=2)
    theirs = render_cycles(b_scene, tmp_path / "cycles.exr", samples=8)[..., :3].mean(axis=2)
    covered = theirs < 0.5
    assert 0.1 < covered.mean() < 0.9, covered.mean()             # instances and world both in view
    assert np.mean((ours < 0.5) != covered) < 0.03, np.mean((ours < 0.5) != covered)


def test_export_polls_test_break_and_reports_progress(kajiya, monkeypatch):
    """test_break is polled every few thousand instances and between batches (not per instance); when it says
    stop, the export ends with no geometry and report.cancelled; progress gets status lines."""
    from kajiya.addon.export import mesh
    _many_instancer()
    monkeypatch.setattr(mesh, "PROGRESS_SECONDS", 0.0)
    monkeypatch.setattr(mesh, "CHUNK_TRIANGLES", 20 * 1000)
    for bulk in (True, False):
        monkeypatch.setattr(mesh, "BULK", bulk)
        polls, messages = [], []
        scene, _, report = _export_with(lambda: polls.append(1) and False, messages.append)
        assert len(scene.triangles) == report.n_triangles > 0 and not report.cancelled
        assert 3 <= len(polls) <= 30, len(polls)                   # ~5000 / 1000 batches, + 5000 / 4096 loop steps
        assert messages and all(m.startswith("Exporting") for m in messages), messages[:3]
        scene, _, report = _export_with(lambda: True, None)
        assert report.cancelled and len(scene.triangles) == 0 and report.n_triangles == 0


def _export_with(test_break, progress):
    from kajiya.addon.export import export_scene
    return export_scene(bpy.context.evaluated_depsgraph_get(), 16, 16, test_break=test_break, progress=progress)


def test_time_limit_covers_the_export(kajiya):
    """A time limit that runs out while 5000 instances export stops there with a clear error, not a render."""
    _many_instancer()
    b_scene = bpy.context.scene
    b_scene.render.engine = 'KAJIYA'
    b_scene.render.resolution_x = b_scene.render.resolution_y = 16
    b_scene.kajiya.time_limit = 1e-6
    with pytest.raises(RuntimeError, match="time limit .* ran out while exporting"):
        bpy.ops.render.render()
    b_scene.kajiya.time_limit = 0.0
    bpy.ops.render.render()                                             # and without it the same scene renders
