"""Converter kernels against closed forms: Cycles' "safe" math at its poles (no NaN or inf ever reaches a BSDF),
HSV/HSL round trips, ramp lookup and Map Range at known points. (Renders against Cycles:
tests/addon/test_nodes_converters.py.)"""
import warnings

import numpy as np
import pytest

from engine_core.nodes import colour, maths

EXTREMES = np.array([0.0, -0.0, 1.0, -1.0, 0.5, -2.5, 1e-30, -1e-30, 1e30, -1e30, 710.0, -710.0, np.inf, -np.inf,
                     np.nan])


@pytest.mark.parametrize("operation", sorted(maths.MATH))
def test_math_is_finite_everywhere(operation):
    a, b = np.meshgrid(EXTREMES, EXTREMES)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # a NumPy overflow/invalid warning fails the test
        out = maths.math(None, a.ravel(), b.ravel(), 0.3, operation=operation, use_clamp=False)
    assert np.all(np.isfinite(out)), operation


@pytest.mark.parametrize("operation, a, b, c, expected", [
    ('DIVIDE', 1.0, 0.0, 0.0, 0.0), ('DIVIDE', -3.0, 2.0, 0.0, -1.5), ('SQRT', -4.0, 0.0, 0.0, 0.0),
    ('INVERSE_SQRT', 0.0, 0.0, 0.0, 0.0), ('INVERSE_SQRT', 4.0, 0.0, 0.0, 0.5), ('LOGARITHM', -1.0, 2.0, 0.0, 0.0),
    ('LOGARITHM', 8.0, 1.0, 0.0, 0.0), ('LOGARITHM', 8.0, 2.0, 0.0, 3.0), ('POWER', -2.0, 0.5, 0.0, 0.0),
    ('POWER', -2.0, 3.0, 0.0, -8.0), ('MODULO', 5.0, 0.0, 0.0, 0.0), ('MODULO', -5.0, 3.0, 0.0, -2.0),
    ('FLOORED_MODULO', -5.0, 3.0, 0.0, 1.0), ('WRAP', 2.5, 1.0, 0.0, 0.5), ('WRAP', 2.5, 1.0, 1.0, 1.0),
    ('PINGPONG', 2.5, 1.0, 0.0, 0.5), ('PINGPONG', 2.5, 0.0, 0.0, 0.0), ('SNAP', 2.7, 0.5, 0.0, 2.5),
    ('SNAP', 2.7, 0.0, 0.0, 0.0), ('COMPARE', 1.0, 1.05, 0.1, 1.0), ('COMPARE', 1.0, 1.05, 0.0, 0.0),
    ('SMOOTH_MIN', 1.0, 1.0, 1.0, 1.0 - 1.0 / 6.0), ('ROUND', -1.5, 0.0, 0.0, -1.0), ('TRUNC', -1.5, 0.0, 0.0, -1.0),
    ('ARCSINE', 2.0, 0.0, 0.0, np.pi / 2), ('SIGN', 0.0, 0.0, 0.0, 0.0),
])
def test_math_values(operation, a, b, c, expected):
    assert maths.math(None, a, b, c, operation=operation, use_clamp=False) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("operation", sorted(maths.VECTOR_MATH))
def test_vector_math_is_finite_on_zero_and_huge_vectors(operation):
    a = np.array([[0.0, 0.0, 0.0], [1e30, -1e30, 1.0], [1.0, 2.0, 3.0], [-1.0, 0.0, 0.5]])
    b = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1e-30, 0.0, 0.0], [-2.0, 0.5, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = maths.vector_math(None, a, b, a, 1.5, operation=operation)
    assert out.shape == (4, 3) and np.all(np.isfinite(out))


def test_vector_math_values():
    a, b = np.array([1.0, 2.0, 2.0]), np.array([0.0, 0.0, 2.0])
    assert maths.vector_math_value(None, a, b, operation='LENGTH') == pytest.approx(3.0)
    assert maths.vector_math_value(None, a, b, operation='DOT_PRODUCT') == pytest.approx(4.0)
    assert maths.vector_math_value(None, a, b, operation='DISTANCE') == pytest.approx(np.sqrt(5.0))
    assert np.allclose(maths.vector_math(None, a, b, a, 0.0, operation='PROJECT'), [0, 0, 2])
    assert np.allclose(maths.vector_math(None, a, b, a, 0.0, operation='REFLECT'), [1, 2, -2])
    # refraction at eta 1 passes straight through; total internal reflection gives 0
    d = np.array([0.6, 0.0, -0.8])
    assert np.allclose(maths.vector_math(None, d, [0, 0, 1.0], d, 1.0, operation='REFRACT'), d)
    assert np.allclose(maths.vector_math(None, d, [0, 0, 1.0], d, 2.0, operation='REFRACT'), 0.0)
    assert np.allclose(maths.vector_math(None, a, b, [0, 0, -1.0], 0.0, operation="FACEFORWARD"), a)
    assert np.allclose(maths.vector_math(None, a, b, [0, 0, 1.0], 0.0, operation="FACEFORWARD"), -a)


def test_hsv_and_hsl_round_trip():
    rng = np.random.default_rng(7)
    rgb = np.concatenate([rng.random((2000, 3)), np.array([[0.5, 0.5, 0.5], [0, 0, 0], [1, 0, 0], [0, 1, 1]])])
    assert np.allclose(colour.hsv_to_rgb(colour.rgb_to_hsv(rgb)), rgb, atol=1e-12)
    assert np.allclose(colour.hsl_to_rgb(colour.rgb_to_hsl(rgb)), rgb, atol=1e-12)
    # known values: pure red, cyan at half lightness
    assert np.allclose(colour.rgb_to_hsv([1.0, 0.0, 0.0]), [0, 1, 1])
    assert np.allclose(colour.rgb_to_hsl([0.0, 0.5, 0.5]), [0.5, 1.0, 0.25])
    # negative control: HSV coordinates read as HSL do not round-trip
    assert not np.allclose(colour.hsl_to_rgb(colour.rgb_to_hsv(rgb)), rgb, atol=1e-3)


def test_ramp_lookup():
    table = np.array([[0.0], [1.0], [4.0]])                     # entries at 0, 0.5, 1
    f = np.array([-0.5, 0.0, 0.25, 0.5, 0.75, 1.0, 1.5, np.nan])
    assert np.allclose(colour.ramp_lookup(table, f, True, False)[:, 0], [0, 0, 0.5, 1, 2.5, 4, 4, 0])
    assert np.allclose(colour.ramp_lookup(table, f, False, False)[:, 0], [0, 0, 0, 1, 1, 4, 4, 0])
    assert np.allclose(colour.ramp_lookup(table, f, True, True)[:, 0], [-1, 0, 0.5, 1, 2.5, 4, 7, 0])


def test_map_range_values():
    v = np.array([0.0, 0.25, 0.5, 0.99, 1.5])
    lin = maths.map_range(None, v, 0.0, 1.0, 10.0, 20.0, 4.0, interpolation='LINEAR', clamp=True)
    assert np.allclose(lin, [10, 12.5, 15, 19.9, 20])
    stepped = maths.map_range(None, v, 0.0, 1.0, 0.0, 1.0, 4.0, interpolation='STEPPED', clamp=False)
    assert np.allclose(stepped, [0, 0.25, 0.5, 1.0, 1.75])
    smooth = maths.map_range(None, v, 0.0, 1.0, 0.0, 1.0, 4.0, interpolation='SMOOTHSTEP', clamp=False)
    assert np.allclose(smooth, [0, 0.15625, 0.5, 3 * 0.99 ** 2 - 2 * 0.99 ** 3, 1])
    # an empty source range gives to_min (safe division), never NaN
    assert maths.map_range(None, 0.3, 0.5, 0.5, 2.0, 3.0, 4.0, interpolation='LINEAR', clamp=False) == 2.0


def test_colour_adjustments():
    c = np.array([[0.5, 0.25, 0.0], [-0.1, 2.0, 1.0]])
    assert np.allclose(colour.gamma(None, c, 2.0), [[0.25, 0.0625, 0.0], [-0.1, 4.0, 1.0]])
    assert np.allclose(colour.gamma(None, c, 0.0), 1.0)
    assert np.allclose(colour.bright_contrast(None, c, 0.1, 0.0), np.maximum(c + 0.1, 0.0))
    # Hue/Saturation/Value at its defaults (hue 0.5, saturation 1, value 1) is the identity on non-negative colours
    assert np.allclose(colour.hue_sat(None, 0.5, 1.0, 1.0, 1.0, c[:1]), c[:1])
    assert np.all(colour.hue_sat(None, 0.2, 2.0, 1.0, 1.0, c) >= 0.0)
