"""Every committed scene opens on the Blender under test, as saved by the oldest supported Blender (4.2 LTS):
files saved by 5.x use a header 4.2 cannot read ("not a blend file")."""
import json

import bpy
import pytest

from kajiya_testing import REPO

SCENES = sorted((REPO / "blend_scenes").glob("*.blend"))
OLDEST = (4, 2)


def test_scene_list_is_complete():
    assert len(SCENES) >= 11
    for blend in SCENES:
        assert blend.with_suffix(".json").is_file(), f"{blend.name} has no sidecar"


@pytest.mark.parametrize("blend", SCENES, ids=[p.stem for p in SCENES])
def test_scene_opens_with_kajiya_selected(kajiya, blend):
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    assert tuple(bpy.data.version[:2]) == OLDEST, \
        f"{blend.name} was saved by Blender {bpy.data.version}: re-run blend_scenes/build_*.py under " \
        f"./kajiya python --blender 4.2"
    scene = bpy.context.scene
    assert scene.render.engine == 'KAJIYA'
    assert scene.camera is not None
    sidecar = json.loads(blend.with_suffix(".json").read_text())
    assert [scene.render.resolution_x, scene.render.resolution_y] == sidecar["resolution"]
    meshes = [o for o in scene.objects if o.type == 'MESH']
    assert meshes and all(len(o.data.polygons) > 0 for o in meshes)
