"""Sampling presets and adaptive sampling through bpy: each preset sets its values, an edit turns it Custom and the
Custom values survive any switching (even through a saved .blend), each preset renders headless, the tooltips quote
measured figures, and an adaptive render shows where its samples went (Sample Count pass, stats in the EXR header)."""
import json

import bpy
import numpy as np
import pytest

from kajiya_testing import REPO, open_with_kajiya, render_to_exr


def _presets():
    from kajiya.addon import presets
    return presets


def _assert_values(settings, values):
    for name, want in values.items():
        got = getattr(settings, name)
        if isinstance(want, float):
            assert got == pytest.approx(want, rel=1e-6), name
        else:
            assert got == want, name


@pytest.fixture
def settings(kajiya):
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene.kajiya


def test_adaptive_panel_sits_in_sampling(kajiya):
    from kajiya.addon import ui
    assert ui.KAJIYA_RENDER_PT_sampling_adaptive.is_registered
    assert ui.KAJIYA_RENDER_PT_sampling_adaptive.bl_parent_id == "KAJIYA_RENDER_PT_sampling"
    assert hasattr(ui.KAJIYA_RENDER_PT_sampling, "draw_header_preset")       # the preset menu, where Cycles has it


def test_defaults_are_custom(settings):
    assert settings.preset == 'CUSTOM' and settings.samples == 64 and not settings.use_adaptive_sampling


def test_each_preset_sets_its_values_and_reaches_the_core(settings):
    for key, values in _presets().PRESETS.items():
        settings.preset = key
        assert settings.preset == key
        _assert_values(settings, values)
        core = settings.to_core(bpy.context.scene)
        assert core.samples == values["samples"] and core.max_bounces == values["max_bounces"]
        assert core.use_adaptive == values["use_adaptive_sampling"]
        assert core.adaptive_threshold == pytest.approx(values["adaptive_threshold"])
        assert core.clamp_indirect == pytest.approx(values["sample_clamp_indirect"])
    assert not _presets().PRESETS['REFERENCE']["sample_clamp_indirect"]       # the reference is unbiased


def test_an_edit_makes_the_preset_custom_and_custom_values_survive_switching(settings):
    settings.preset = 'PRODUCTION'
    settings.samples = 300                      # the artist edits a value the preset owns
    assert settings.preset == 'CUSTOM'
    settings.max_bounces = 5
    mine = _presets().values(settings)
    settings.preset = 'PREVIEW'
    _assert_values(settings, _presets().PRESETS['PREVIEW'])
    settings.preset = 'REFERENCE'
    settings.preset = 'CUSTOM'                  # back to the artist's own values, not the last preset's
    _assert_values(settings, mine)
    assert settings.samples == 300 and settings.max_bounces == 5


def test_setting_a_value_a_preset_already_has_keeps_the_preset(settings):
    settings.preset = 'PREVIEW'
    settings.samples = _presets().PRESETS['PREVIEW']["samples"]
    assert settings.preset == 'PREVIEW'


def test_presets_leave_seed_time_limit_and_noise_halt_alone(settings):
    settings.seed, settings.time_limit, settings.noise_threshold = 7, 12.0, 0.02
    for key in ('PREVIEW', 'REFERENCE', 'CUSTOM'):
        settings.preset = key
        assert (settings.seed, settings.time_limit) == (7, 12.0)
        assert settings.noise_threshold == pytest.approx(0.02)


def test_custom_values_survive_a_saved_blend(settings, tmp_path):
    settings.samples, settings.light_samples = 77, 3
    settings.preset = 'PREVIEW'
    path = str(tmp_path / "presets.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    settings = bpy.context.scene.kajiya
    assert settings.preset == 'PREVIEW' and settings.samples == 64
    settings.preset = 'CUSTOM'
    assert settings.samples == 77 and settings.light_samples == 3


def test_tooltips_cite_the_measured_figures(kajiya):
    presets = _presets()
    items = {i.identifier: i.description
             for i in bpy.types.Scene.bl_rna.properties["kajiya"].fixed_type.properties["preset"].enum_items}
    assert set(items) == {'PREVIEW', 'PRODUCTION', 'REFERENCE', 'CUSTOM'}
    figures = presets.load_figures()
    doc = REPO / presets.DOC
    for key in presets.PRESETS:
        assert presets.DOC in items[key], items[key]
        if figures:
            # every figure in the tooltip comes from the benchmark's file, which the doc was written from
            assert doc.exists()
            for scene, m in figures[key].items():
                assert f"{scene} {m['seconds']:.0f} s, relMSE {m['relmse']:.2g}" in items[key]
                assert scene in doc.read_text()
    if figures:
        data = json.loads(presets.FIGURES_FILE.read_text())
        assert data["presets"] == figures and "cornell_box" in figures['PRODUCTION']


@pytest.mark.parametrize("key", ['PREVIEW', 'PRODUCTION', 'REFERENCE'])
def test_each_preset_renders_headless(kajiya, tmp_path, key):
    scene = open_with_kajiya("cornell_box")
    scene.render.resolution_percentage = 6                       # 15 x 15
    scene.kajiya.preset = key
    img = render_to_exr(scene, tmp_path / f"{key}.exr")
    assert img.shape[:2] == (15, 15) and np.all(np.isfinite(img))
    assert 0.05 < img[..., :3].mean() < 1.0


def test_adaptive_render_shows_where_the_samples_went(kajiya, tmp_path):
    import OpenEXR
    scene = open_with_kajiya("cornell_box", samples=64)
    scene.render.resolution_percentage = 12
    scene.kajiya.use_adaptive_sampling = True
    scene.kajiya.adaptive_threshold = 0.05
    layer = scene.view_layers[0]
    layer.kajiya.use_pass_sample_count = True
    settings = scene.render.image_settings
    from kajiya.addon import compat
    compat.set_multilayer_exr(settings)
    settings.color_depth = '32'
    scene.render.use_stamp = True
    path = tmp_path / "adaptive.exr"
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    assert path.exists()
    with OpenEXR.File(str(path)) as f:
        header = {k: str(v) for k, v in f.header().items()}
        channels = {name: np.asarray(ch.pixels) for part in f.parts for name, ch in part.channels.items()}
    key = f"{layer.name}.Sample Count"
    count = channels[key] if key in channels else channels[f"{key}.X"]
    assert count.min() >= 8 and count.max() == 64 and count.min() < count.max()      # pilot 8, cap 64
    assert "threshold 0.05" in header["Kajiya Adaptive"], header
