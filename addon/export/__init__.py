"""Depsgraph -> core arrays. One module per datablock kind (mesh, camera, materials, world), as in Cycles' sync.

Nothing here renders; export_scene() returns the core's Scene and Camera plus the warnings collected on the way
(reported once each by the engine, never raised: a scene with something unsupported still renders).
"""
from dataclasses import dataclass, field

from . import camera, lights, materials, mesh, world


@dataclass
class ExportReport:
    warnings: list = field(default_factory=list)   # one line per problem (one per material at most)
    n_objects: int = 0
    n_instances: int = 0
    n_triangles: int = 0
    cancelled: bool = False   # test_break() stopped the export: the geometry is empty

    def warn(self, message):
        if message not in self.warnings:
            self.warnings.append(message)


def export_scene(b_depsgraph, width, height, test_break=None, progress=None):
    """Export the evaluated depsgraph; returns (core.Scene, core.Camera, ExportReport).

    test_break() is polled during the mesh export (every few thousand instances); progress(message) receives a
    status line about twice a second while a large mesh export runs (mesh.export_meshes)."""
    from ...engine_core import Scene

    report = ExportReport()
    table = materials.MaterialTable(report)
    geometry = mesh.export_meshes(b_depsgraph, table, report, test_break=test_break, progress=progress)
    b_scene = b_depsgraph.scene
    core_camera = camera.export_camera(b_scene, b_depsgraph, width, height)
    core_world = world.export_world(b_scene.world, report)
    core_lights = lights.export_lights(b_depsgraph, report)   # world space: the core rebases it
    scene = Scene(positions=geometry.positions, triangles=geometry.triangles,
                  material_idx=geometry.material_idx, materials=table.to_core(), normals=geometry.normals,
                  world_radiance=core_world.radiance, world=core_world, lights=core_lights,
                  object_index=geometry.object_index, uvs=geometry.uvs, attributes=geometry.attributes,
                  instances=geometry.instances, placements=geometry.placements)
    return scene, core_camera, report
