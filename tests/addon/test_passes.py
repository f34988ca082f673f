"""Kajiya's passes in Blender: sockets on the Render Layers node, a multilayer EXR with every pass, the Denoise
node on Kajiya's denoising data, and Bounce passes that sum to Combined."""
import bpy
import numpy as np
import pytest

from kajiya_testing import REPO, open_with_kajiya
from references import read_reference

pytestmark = pytest.mark.usefixtures("backend_module")   # every render here on both backends (conftest.py)

ALL_PASSES = ["Depth", "Position", "Normal", "UV", "Object Index", "Material Index", "Emission", "Environment",
              "Diffuse Color", "Glossy Color", "Transmission Color", "Denoising Normal", "Denoising Albedo",
              "Bounce 0", "Bounce 1", "Bounce 2", "Bounce 3+", "Std Error", "Sample Count"]


def _enable_all(view_layer):
    from kajiya.addon.passes import BLENDER_PASSES
    for spec in BLENDER_PASSES:
        setattr(view_layer, spec.toggle, True)
    s = view_layer.kajiya
    s.use_pass_bounces = s.use_denoising_data = s.use_pass_std_error = s.use_pass_sample_count = True
    s.bounce_passes = 3


def _cornell(percentage=25, samples=8):
    scene = open_with_kajiya("cornell_box", samples)
    scene.render.resolution_percentage = percentage
    return scene


def _compositor(scene):
    from kajiya.addon import compat
    tree = compat.compositor_tree(scene)
    layers = tree.nodes.new("CompositorNodeRLayers")
    layers.scene = scene
    return tree, layers


def test_render_layers_node_shows_every_pass(kajiya):
    scene = _cornell()
    _enable_all(scene.view_layers[0])
    _, layers = _compositor(scene)
    names = {o.name for o in layers.outputs if o.enabled}
    missing = [p for p in ALL_PASSES if p not in names]
    assert not missing, missing


def _read_multilayer(path):
    import OpenEXR
    out = {}
    with OpenEXR.File(str(path)) as f:
        for part in f.parts:
            for name, ch in part.channels.items():
                out[name] = np.asarray(ch.pixels, np.float64)
    return out


@pytest.fixture(scope="module")
def multilayer(backend_module, kajiya, tmp_path_factory):
    scene = _cornell(percentage=25, samples=8)
    _enable_all(scene.view_layers[0])
    bpy.data.objects["TallBox"].pass_index = 7
    settings = scene.render.image_settings
    from kajiya.addon import compat
    compat.set_multilayer_exr(settings)
    settings.color_depth = '32'
    path = tmp_path_factory.mktemp("ml") / "cornell_multilayer.exr"
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    assert path.exists()
    return _read_multilayer(path), scene.view_layers[0].name


def _channels(exr, layer, name, ids):
    """The pass ``name`` as (H, W, len(ids)); OpenEXR 3.x groups a pass's channels under "<layer>.<name>"."""
    key = f"{layer}.{name}"
    if key in exr:
        value = exr[key]
        return value[..., None] if value.ndim == 2 else value
    keys = [f"{key}.{c}" for c in ids]
    missing = [k for k in keys if k not in exr]
    assert not missing, (missing, sorted(exr)[:40])
    return np.stack([exr[k] for k in keys], axis=-1)


def test_multilayer_exr_holds_every_pass_with_sane_values(multilayer):
    exr, layer = multilayer
    from kajiya.addon.passes import BLENDER_PASSES, DENOISING, SAMPLE_COUNT, STD_ERROR
    specs = {p.name: p for p in BLENDER_PASSES + DENOISING + (STD_ERROR, SAMPLE_COUNT)}
    combined = _channels(exr, layer, "Combined", "RGBA")
    assert combined.shape == (64, 64, 4)
    for name in ALL_PASSES:
        ids = specs[name].chan_id if name in specs else "RGB"
        values = _channels(exr, layer, name, ids)
        assert values.shape[:2] == (64, 64) and np.isfinite(values).all(), name
    bounces = sum(_channels(exr, layer, n, "RGB") for n in ("Bounce 0", "Bounce 1", "Bounce 2", "Bounce 3+"))
    assert np.allclose(bounces, combined[..., :3], rtol=1e-5, atol=1e-6)
    assert np.all(_channels(exr, layer, "Sample Count", "X") == 8)
    normal = _channels(exr, layer, "Normal", "XYZ")
    depth = _channels(exr, layer, "Depth", "Z")[..., 0]
    seen = depth < 1e9
    assert seen.mean() > 0.5 and np.allclose(np.linalg.norm(normal[seen & (depth > 0)], axis=-1)[:10], 1, atol=0.3)
    index = _channels(exr, layer, "Object Index", "X")[..., 0]
    assert np.any(np.isclose(index, 7.0))                        # the tall box's pass index
    emission = _channels(exr, layer, "Emission", "RGB")
    assert np.isclose(emission.max(), 15.0, rtol=1e-4)          # the light seen directly
    assert _channels(exr, layer, "Std Error", "RGB").max() > 0


def test_denoise_node_on_kajiya_passes_gets_closer_to_the_reference(kajiya, tmp_path):
    """Render Layers -> Denoise (Image, Denoising Albedo, Denoising Normal) -> Group Output, rendered headless:
    the denoised 16-spp Cornell box is closer to the Cycles reference than the noisy one."""
    from kajiya_testing import read_exr
    ref = read_reference(REPO / "tests" / "refs" / "cornell_box_cycles.exr").mean
    ref = ref.reshape(128, 2, 128, 2, 3).mean(axis=(1, 3))            # the reference at 50 %
    scene = _cornell(percentage=50, samples=4)
    scene.view_layers[0].kajiya.use_denoising_data = True
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    scene.render.use_file_extension = False
    scene.render.filepath = str(tmp_path / "noisy.exr")
    bpy.ops.render.render(write_still=True)
    noisy = read_exr(tmp_path / "noisy.exr")[..., :3]
    from kajiya.addon import compat
    tree, layers = _compositor(scene)
    denoise = tree.nodes.new("CompositorNodeDenoise")
    out = compat.compositor_output(tree)
    tree.links.new(layers.outputs["Image"], denoise.inputs["Image"])
    tree.links.new(layers.outputs["Denoising Albedo"], denoise.inputs["Albedo"])
    tree.links.new(layers.outputs["Denoising Normal"], denoise.inputs["Normal"])
    tree.links.new(denoise.outputs[0], out)
    scene.render.filepath = str(tmp_path / "denoised.exr")
    bpy.ops.render.render(write_still=True)
    denoised = read_exr(tmp_path / "denoised.exr")[..., :3]
    def rel_mse(x):      # TESTING.md's metric; plain RMSE is dominated by the light's edge (radiance 15)
        return np.mean((x - ref) ** 2 / (ref ** 2 + 0.01))
    assert not np.allclose(noisy, denoised)
    assert rel_mse(denoised) < 0.5 * rel_mse(noisy), (rel_mse(noisy), rel_mse(denoised))
