"""A linked Detail against Cycles: Noise (fBm and the multifractal types), Voronoi (fractal F1/F2) and Wave with
Detail driven across the plane (the pixel-centre x or y -> Map Range 0..1 -> 0..8, so a pixel's detail is one of
0, 0.125, ... 8: integer and fractional octave counts side by side; Roughness/Lacunarity linked too in some), in the
rig of test_nodes_procedural.py: four settings per render, one per quadrant, shown through an Emission shader.
Smooth textures agree per pixel at the existing Noise tolerance (1e-4); Voronoi's cell edges may flip at points
within float32 rounding, so >= 99 % of its pixels within 1e-3. Negative control: Kajiya with the Detail socket
unlinked (a constant 4, the gradient's mean) is rejected by the same comparison."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from test_nodes_procedural import BLENDER, Quads, edges_agree, smooth_agrees, stats  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.usefixtures("kajiya")]


def _ramp(r, sock, lo=0.0, hi=8.0):
    """Map Range (linear, clamped) of ``sock`` from 0..1 to lo..hi: exact in float32 at the pixel centres."""
    n = r.node("ShaderNodeMapRange", data_type='FLOAT', interpolation_type='LINEAR')
    r.link(sock, n.inputs["Value"])
    n.inputs["From Min"].default_value, n.inputs["From Max"].default_value = 0.0, 1.0
    n.inputs["To Min"].default_value, n.inputs["To Max"].default_value = lo, hi
    return n.outputs["Result"]


def _detail(r, constant, axis="x", hi=8.0):
    """The Detail input: a gradient across the plane, or (negative control) the constant ``constant``."""
    return constant if constant is not None else _ramp(r, r.x if axis == "x" else r.y, 0.0, hi)


def test_noise_linked_detail(tmp_path):
    """Noise fBm Fac (detail along x), fBm Color with a linked Roughness (detail along y), and the multifractal
    types (4.1+; else fBm 2D/4D): per pixel within 1e-4 of Cycles."""
    def build(constant):
        r = Quads(z=0.37)
        r.texture("ShaderNodeTexNoise", "Fac", {"Scale": 3.0, "Detail": _detail(r, constant), "Roughness": 0.6},
                  noise_dimensions='3D')
        r.texture("ShaderNodeTexNoise", "Color", {"Scale": 2.0, "Detail": _detail(r, constant, "y"),
                                                  "Roughness": _ramp(r, r.x, 0.3, 0.8), "Distortion": 0.4},
                  noise_dimensions='3D')
        if BLENDER >= (4, 1, 0):
            r.texture("ShaderNodeTexNoise", "Fac", {"Scale": 2.5, "Detail": _detail(r, constant), "Offset": 0.3,
                                                    "Gain": 1.5, "Lacunarity": _ramp(r, r.y, 1.8, 2.6)},
                      noise_dimensions='2D', noise_type='HYBRID_MULTIFRACTAL')
            r.texture("ShaderNodeTexNoise", "Fac", {"Scale": 2.0, "Detail": _detail(r, constant, "y"),
                                                    "Offset": 0.5}, noise_dimensions='3D',
                      noise_type='HETERO_TERRAIN')
        else:
            r.texture("ShaderNodeTexNoise", "Fac", {"Scale": 2.5, "Detail": _detail(r, constant), "W": 0.3},
                      noise_dimensions='4D')
            r.texture("ShaderNodeTexNoise", "Fac", {"Scale": 3.0, "Detail": _detail(r, constant, "y")},
                      noise_dimensions='2D')
        return r.render(tmp_path / ("constant" if constant is not None else "linked"))
    kajiya, cycles = build(None)
    assert smooth_agrees(kajiya, cycles), stats(kajiya, cycles)
    wrong_k, _ = build(4.0)                     # negative control: an unlinked Detail of 4 everywhere
    print("negative control:", stats(wrong_k, cycles))
    assert not smooth_agrees(wrong_k, cycles), stats(wrong_k, cycles)


def test_noise_ridged_and_multifractal_linked_detail(tmp_path):
    """Ridged (no fractional octave in Cycles) and Multifractal with a linked Detail, 1D fBm with W and Detail
    linked, and Detail beyond the socket's range (0..20 -> clamped to 15, as Cycles' node clamps)."""
    if BLENDER < (4, 1, 0):
        pytest.skip("noise types came to the Noise node in Blender 4.1")

    def build(constant):
        r = Quads(z=0.37)
        r.texture("ShaderNodeTexNoise", "Fac", {"Scale": 3.0, "Detail": _detail(r, constant), "Offset": 1.0,
                                                "Gain": 2.0}, noise_dimensions='3D', noise_type='RIDGED_MULTIFRACTAL')
        r.texture("ShaderNodeTexNoise", "Fac", {"Scale": 3.0, "Detail": _detail(r, constant, "y"),
                                                "Roughness": 0.5}, noise_dimensions='3D', noise_type='MULTIFRACTAL')
        r.texture("ShaderNodeTexNoise", "Fac", {"Scale": 3.0, "Detail": _detail(r, constant),
                                                "W": r.math('ADD', r.x, r.y)}, vector=False, noise_dimensions='1D')
        r.texture("ShaderNodeTexNoise", "Fac", {"Scale": 2.0, "Detail": _detail(r, constant, "x", 20.0),
                                                "Roughness": 0.7}, noise_dimensions='3D')
        return r.render(tmp_path / ("constant" if constant is not None else "linked"))
    kajiya, cycles = build(None)
    assert smooth_agrees(kajiya, cycles), stats(kajiya, cycles)
    wrong_k, _ = build(4.0)
    print("negative control:", stats(wrong_k, cycles))
    assert not smooth_agrees(wrong_k, cycles), stats(wrong_k, cycles)


def test_voronoi_linked_detail(tmp_path):
    """Fractal Voronoi (Detail exists from Blender 4.0) F1 Distance, F1 Color (normalized), F2 Distance and F1
    Position with a linked Detail (and Roughness): >= 99 % of pixels within 1e-3 of Cycles."""
    def build(constant):
        r = Quads(z=0.37)
        r.texture("ShaderNodeTexVoronoi", "Distance", {"Scale": 3.0, "Detail": _detail(r, constant),
                                                       "Roughness": 0.6}, feature='F1', voronoi_dimensions='3D')
        r.texture("ShaderNodeTexVoronoi", "Color", {"Scale": 2.5, "Detail": _detail(r, constant, "y"),
                                                    "Roughness": _ramp(r, r.x, 0.3, 0.9)},
                  feature='F1', voronoi_dimensions='3D', normalize=True)
        r.texture("ShaderNodeTexVoronoi", "Distance", {"Scale": 2.0, "Detail": _detail(r, constant),
                                                       "Lacunarity": _ramp(r, r.y, 1.5, 2.5)},
                  feature='F2', voronoi_dimensions='2D', distance='MANHATTAN')
        r.texture("ShaderNodeTexVoronoi", "Position", {"Scale": 3.0, "Detail": _detail(r, constant, "y")},
                  feature='F1', voronoi_dimensions='2D')
        return r.render(tmp_path / ("constant" if constant is not None else "linked"))
    kajiya, cycles = build(None)
    assert edges_agree(kajiya, cycles), stats(kajiya, cycles)
    wrong_k, _ = build(4.0)
    print("negative control:", stats(wrong_k, cycles))
    assert not edges_agree(wrong_k, cycles), stats(wrong_k, cycles)


def test_wave_linked_detail(tmp_path):
    """Wave bands and rings with Distortion and a linked Detail (and Detail Roughness): per pixel within 1e-4
    of Cycles where the profile is smooth (sine, triangle)."""
    def build(constant):
        r = Quads(z=0.37)
        r.texture("ShaderNodeTexWave", "Fac", {"Scale": 1.3, "Distortion": 2.0, "Detail": _detail(r, constant)},
                  wave_type='BANDS', bands_direction='DIAGONAL', wave_profile='SIN')
        r.texture("ShaderNodeTexWave", "Fac", {"Scale": 0.8, "Distortion": 3.0, "Detail": _detail(r, constant, "y"),
                                               "Detail Roughness": _ramp(r, r.x, 0.3, 0.8)},
                  wave_type='RINGS', rings_direction='SPHERICAL', wave_profile='SIN')
        r.texture("ShaderNodeTexWave", "Fac", {"Scale": 1.0, "Distortion": 1.5, "Detail": _detail(r, constant),
                                               "Detail Scale": 3.0}, wave_type='BANDS', bands_direction='X',
                  wave_profile='TRI')
        r.texture("ShaderNodeTexWave", "Color", {"Scale": 0.9, "Distortion": 2.5,
                                                 "Detail": _detail(r, constant, "y")},
                  wave_type='RINGS', rings_direction='X', wave_profile='SIN')
        return r.render(tmp_path / ("constant" if constant is not None else "linked"))
    kajiya, cycles = build(None)
    assert smooth_agrees(kajiya, cycles), stats(kajiya, cycles)
    wrong_k, _ = build(4.0)
    print("negative control:", stats(wrong_k, cycles))
    assert not smooth_agrees(wrong_k, cycles), stats(wrong_k, cycles)
