"""Blender's render features with Kajiya: transparent film, border, percentage, view layers, animation."""
from types import SimpleNamespace

import bpy
import numpy as np
import pytest

from kajiya_testing import open_with_kajiya, read_exr, render_to_exr


def _furnace(samples=2):
    return open_with_kajiya("furnace", samples)


def test_transparent_film(kajiya, tmp_path):
    scene = _furnace()
    opaque = render_to_exr(scene, tmp_path / "opaque.exr")
    scene.render.film_transparent = True
    clear = render_to_exr(scene, tmp_path / "clear.exr")
    world = opaque[..., 0] == 1.0                                  # pixels that see only the world (radiance 1)
    sphere = np.abs(opaque[..., 0] - 0.8) < 1e-5
    assert world.sum() > 100 and sphere.sum() > 100
    assert np.all(clear[world][:, 3] == 0.0) and np.all(clear[world][:, :3] == 0.0)
    assert np.all(clear[sphere][:, 3] == 1.0) and np.allclose(clear[sphere][:, :3], 0.8, atol=1e-5)
    assert np.all(opaque[..., 3] == 1.0)


def test_resolution_percentage_and_border(kajiya, tmp_path):
    scene = _furnace()
    scene.render.resolution_percentage = 50
    half = render_to_exr(scene, tmp_path / "half.exr")
    assert half.shape[:2] == (32, 32)
    scene.render.resolution_percentage = 100
    full = render_to_exr(scene, tmp_path / "full.exr")
    scene.render.use_border, scene.render.use_crop_to_border = True, True
    scene.render.border_min_x, scene.render.border_max_x = 0.25, 0.75
    scene.render.border_min_y, scene.render.border_max_y = 0.5, 1.0
    crop = render_to_exr(scene, tmp_path / "crop.exr")
    assert crop.shape[:2] == (32, 32)
    # the crop is the top-middle of the frame (EXR rows run top down; the border's y runs bottom up)
    assert np.array_equal(crop[..., :3], full[0:32, 16:48, :3])


def test_two_view_layers_render_their_own_collections(kajiya, tmp_path):
    scene = _furnace()
    layer_a = scene.view_layers[0]
    layer_b = scene.view_layers.new("NoSphere")
    sphere = next(o for o in scene.objects if o.type == 'MESH')
    coll = bpy.data.collections.new("SphereCollection")
    scene.collection.children.link(coll)
    for c in list(sphere.users_collection):
        c.objects.unlink(sphere)
    coll.objects.link(sphere)
    layer_b.layer_collection.children["SphereCollection"].exclude = True
    settings = scene.render.image_settings
    from kajiya.addon import compat
    compat.set_multilayer_exr(settings)
    scene.render.filepath = str(tmp_path / "layers.exr")
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    import OpenEXR
    with OpenEXR.File(str(tmp_path / "layers.exr")) as f:
        channels = {name: np.asarray(ch.pixels) for part in f.parts for name, ch in part.channels.items()}
    a = channels[f"{layer_a.name}.Combined"]
    b = channels["NoSphere.Combined"]
    assert np.isclose(a[..., 0].min(), 0.8, atol=1e-5)             # the sphere is in layer A
    assert np.all(b[..., :3] == 1.0)                               # layer B sees only the world


def test_animation_renders_each_frame_with_the_camera_moving(kajiya, tmp_path):
    scene = _furnace()
    cam = scene.camera
    scene.frame_start, scene.frame_end = 1, 3
    for frame, x in ((1, 0.0), (3, 1.0)):
        cam.location.x = x
        cam.keyframe_insert("location", index=0, frame=frame)
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.filepath = str(tmp_path / "frame_####")
    scene.render.use_file_extension = True
    bpy.ops.render.render(animation=True)
    frames = [read_exr(tmp_path / f"frame_{i:04d}.exr") for i in (1, 2, 3)]
    centers = [np.argmin(f[..., 0].min(axis=0)) for f in frames]    # column where the sphere is darkest
    sphere_cols = [np.flatnonzero(np.abs(f[..., 0] - 0.8).min(axis=0) < 1e-4).mean() for f in frames]
    assert sphere_cols[0] > sphere_cols[1] > sphere_cols[2], (sphere_cols, centers)


def test_eta_past_the_time_limit_is_what_the_first_pass_has_left(kajiya):
    """The core renders every pixel's first sample whatever the time limit: past the limit the ETA is what that pass
    has left, not 0:00; before it, the limit caps the ETA; past both, 0."""
    from kajiya.addon.engine import _eta
    limited, unlimited = SimpleNamespace(time_limit=1.0, samples=64), SimpleNamespace(time_limit=0.0, samples=64)
    stats = SimpleNamespace(predicted_seconds=0.0)
    assert _eta(1 / 256, 2.0, limited, stats) == pytest.approx(6.0)     # a quarter of the pass in 2 s: 6 s left
    assert _eta(1 / 256, 0.1, limited, stats) == pytest.approx(0.9)     # the limit comes first
    assert _eta(2 / 64, 2.0, limited, stats) == 0.0
    assert _eta(0.5, 0.5, unlimited, stats) == pytest.approx(0.5)
    assert _eta(0.0, 0.5, limited, stats) is None
