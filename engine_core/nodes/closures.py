"""Kernels of the closure algebra when a BSDF input is textured: the Principled BSDF's specular layer per hit.

The exporter folds these for constant inputs with the same formulas in plain floats (addon/export/materials.py).
"""
import numpy as np

from .expr import kernel


def _f0(ior, level):
    ior, level = np.asarray(ior, np.float64), np.asarray(level, np.float64)
    r = (ior - 1.0) / (ior + 1.0)
    return np.minimum(r * r * 2.0 * level, 0.999)


@kernel("principled.has_specular")
def has_specular(ctx, ior, level):
    """1 where the specular layer reflects (F0 = ((ior - 1)/(ior + 1))^2 2 level > 0), else 0."""
    return np.where(_f0(ior, level) > 0.0, 1.0, 0.0)


@kernel("principled.layer_eta")
def layer_eta(ctx, ior, level):
    """The IOR whose normal-incidence reflectance is F0 (Specular IOR Level scales it); 1 without a layer,
    inverted for ior < 1."""
    f0 = _f0(ior, level)
    s = np.sqrt(np.maximum(f0, 0.0))
    eta = np.where(f0 > 0.0, (1.0 + s) / (1.0 - s), 1.0)
    return np.where((np.asarray(ior) < 1.0) & (f0 > 0.0), 1.0 / eta, eta)


@kernel("positive_or")
def positive_or(ctx, x, fallback):
    """x where it is a positive finite number, else ``fallback`` (an IOR)."""
    x = np.asarray(x, np.float64)
    return np.where(np.isfinite(x) & (x > 0.0), x, fallback)
