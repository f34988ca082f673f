"""Spectral colour kernels with Cycles' values (svm_blackbody.h, svm_wavelength.h): Blackbody and Wavelength,
from the CIE 1931 2-degree observer tabulated here, in linear Rec.709.
"""
import numpy as np

from .expr import kernel
from .maths import f64


# CIE 1931 2-degree colour matching functions x, y, z at 380, 385, ..., 780 nm (the CIE's published table)
_CIE_1931 = np.array("""
    0.001368 3.9e-05 0.00645 0.002236 6.4e-05 0.01055 0.004243 0.00012 0.02005 0.00765 0.000217 0.03621 0.01431
    0.000396 0.06785 0.02319 0.00064 0.1102 0.04351 0.00121 0.2074 0.07763 0.00218 0.3713 0.13438 0.004 0.6456
    0.21477 0.0073 1.03905 0.2839 0.0116 1.3856 0.3285 0.01684 1.62296 0.34828 0.023 1.74706 0.34806 0.0298 1.7826
    0.3362 0.038 1.77211 0.3187 0.048 1.7441 0.2908 0.06 1.6692 0.2511 0.0739 1.5281 0.19536 0.09098 1.28764 0.1421
    0.1126 1.0419 0.09564 0.13902 0.81295 0.05795 0.1693 0.6162 0.03201 0.20802 0.46518 0.0147 0.2586 0.3533 0.0049
    0.323 0.272 0.0024 0.4073 0.2123 0.0093 0.503 0.1582 0.0291 0.6082 0.1117 0.06327 0.71 0.07825 0.1096 0.7932
    0.05725 0.1655 0.862 0.04216 0.22575 0.91485 0.02984 0.2904 0.954 0.0203 0.3597 0.9803 0.0134 0.43345 0.99495
    0.00875 0.51205 1 0.00575 0.5945 0.995 0.0039 0.6784 0.9786 0.00275 0.7621 0.952 0.0021 0.8425 0.9154 0.0018
    0.9163 0.87 0.00165 0.9786 0.8163 0.0014 1.0263 0.757 0.0011 1.0567 0.6949 0.001 1.0622 0.631 0.0008 1.0456
    0.5668 0.0006 1.0026 0.503 0.00034 0.9384 0.4412 0.00024 0.85445 0.381 0.00019 0.7514 0.321 0.0001 0.6424 0.265
    5e-05 0.5419 0.217 3e-05 0.4479 0.175 2e-05 0.3608 0.1382 1e-05 0.2835 0.107 2.11758e-22 0.2187 0.0816 0 0.1649
    0.061 0 0.1212 0.04458 0 0.0874 0.032 0 0.0636 0.0232 0 0.04677 0.017 0 0.0329 0.01192 0 0.0227 0.00821 0
    0.01584 0.005723 0 0.0113592 0.004102 0 0.00811092 0.002929 0 0.00579035 0.002091 0 0.00410946 0.001484 0
    0.00289933 0.001047 0 0.00204919 0.00074 0 0.00143997 0.00052 0 0.000999949 0.0003611 0 0.000690079 0.0002492 0
    0.000476021 0.0001719 0 0.000332301 0.00012 0 0.000234826 8.48e-05 0 0.000166151 6e-05 0 0.000117413 4.24e-05 0
    8.30753e-05 3e-05 0 5.87065e-05 2.12e-05 0 4.15099e-05 1.499e-05 0
""".split(), np.float64).reshape(81, 3)
_CIE_NM = np.arange(380.0, 781.0, 5.0)

# Rec.709 / sRGB primaries with the D65 white: XYZ -> linear Rec.709, applied to the CIE tristimulus values without
# a chromatic adaptation (what Cycles' Blackbody and Wavelength give, measured against its renders: the E-to-D65
# Bradford adaptation moves the colours by up to 0.2)
XYZ_TO_REC709 = np.array([[3.2409699, -1.5373832, -0.4986108],
                          [-0.9692436, 1.8759675, 0.0415551],
                          [0.0556301, -0.2039770, 1.0569715]])


def _blackbody_table(mireds):
    """Linear Rec.709 of Planck's spectrum at temperatures 1e6 / mireds (K), luminance (Y) 1."""
    lam = _CIE_NM * 1e-9
    t = 1e6 / mireds
    with np.errstate(over="ignore"):
        planck = lam ** -5.0 / np.expm1(1.4387769e-2 / (lam[None, :] * t[:, None]))     # (T, 81), a common scale
    xyz = planck @ _CIE_1931
    return (xyz / xyz[:, 1:2]) @ XYZ_TO_REC709.T


_BB_MIREDS = np.linspace(1e6 / 12000.0, 1e6 / 800.0, 1024)
_BB_TABLE = _blackbody_table(_BB_MIREDS)


@kernel("blackbody")
def blackbody(ctx, temperature):
    """Blackbody node: the colour of a black body at ``temperature`` K (clamped to Cycles' 800..12000 K) in linear
    Rec.709, normalised to luminance 1 and clamped at 0; Planck's law integrated against the CIE 1931 observer,
    tabulated on 1024 steps of 1/T and interpolated linearly (absolute error < 1e-5)."""
    t = np.clip(np.nan_to_num(f64(temperature), nan=6500.0), 800.0, 12000.0)
    m = 1e6 / t
    rgb = np.stack([np.interp(m, _BB_MIREDS, _BB_TABLE[:, i]) for i in range(3)], axis=-1)
    return np.maximum(rgb, 0.0)


@kernel("wavelength")
def wavelength(ctx, nm):
    """Wavelength node: the CIE 1931 colour of monochromatic light of ``nm`` nanometres (the 5 nm table
    interpolated linearly, black outside 380..780 nm) in linear Rec.709, divided by 2.52 (Cycles' scale, about 1
    at its brightest) and clamped at 0."""
    nm = np.nan_to_num(f64(nm), nan=0.0)
    xyz = np.stack([np.interp(nm, _CIE_NM, _CIE_1931[:, i], left=0.0, right=0.0) for i in range(3)], axis=-1)
    return np.maximum(xyz @ XYZ_TO_REC709.T / 2.52, 0.0)
