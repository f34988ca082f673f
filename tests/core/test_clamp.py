"""Sample clamping (Cycles-style, per contribution): off by default (bit-identical), and when on a measured trade:
less variance, a mean biased low."""
import numpy as np
import pytest

from engine_core import RenderSettings, render

from analytic_scenes import floor_and_light_scene, look_at_camera

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)


def _render(**kw):
    camera = look_at_camera(eye=(0, -1.5, 0.6), target=(0, 0, 0), half_width=0.5, size=(24, 24))
    scene = floor_and_light_scene(radiance=200.0, light_half=0.05, height=0.5)
    return render(scene, camera, RenderSettings(samples=64, stratified=False, **kw))[0]


def test_clamp_off_by_default_is_bit_identical():
    a, b = _render(), _render(clamp_direct=0.0, clamp_indirect=0.0)
    assert np.array_equal(a.sum, b.sum)


def test_clamp_trades_bias_for_variance():
    free = _render()
    clamped = _render(clamp_direct=1.0, clamp_indirect=1.0)
    floor = free.mean().max(axis=2) < 5.0           # not the lamp itself (emission seen directly is never clamped)
    var_free, var_clamped = (free.std_error()[floor] ** 2).mean(), (clamped.std_error()[floor] ** 2).mean()
    bias = clamped.mean()[floor].mean() / free.mean()[floor].mean() - 1.0
    # measured on this scene with both clamps at 1: floor variance x 0.53, floor mean -9.2 %
    assert var_clamped < 0.75 * var_free, (var_free, var_clamped)
    assert bias < -0.01, bias
    assert np.all(clamped.mean() <= free.mean() + 4 * free.std_error() + 1e-12)
