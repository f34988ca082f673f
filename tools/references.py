"""Kajiya's one reference format: the converged images tests and benchmarks measure against, and the Cycles
settings that make Cycles comparable with Kajiya.

A reference is an EXR (ZIP scanlines) with these channels; arrays are (H, W, 3) float64 when read, row 0 = top:

    R, G, B              float32  per-pixel mean, linear Rec.709 (NaN: a pixel without a reference value)
    stderr.R/G/B         half     standard error of that mean (0 where the reference is analytic)
    <layer>.R/G/B | .Y   any      optional named layers: cycles64 (a 64-spp Cycles render, the noise floor of
                                  TESTING.md F), analytic (a closed-form image)

and the header's ``comment`` (how it was made), ``software`` (which script) and ``kajiya.reference_kind``
('cycles' or 'analytic'). Written by tests/refs/make_refs.py (tests/refs/) and tools/make_bench_refs.py
(docs/benchmarks/refs/). Reading needs only OpenEXR and NumPy (no bpy).
"""
import dataclasses
import pathlib

import numpy as np

# Cycles as a plain path tracer, matched to Kajiya: box filter 1 px, no denoising, adaptive sampling or clamping,
# light threshold 0, no glossy blur, no path guiding, the tabulated Sobol pattern, a fixed seed; only max_bounces
# truncates a path, as in Kajiya (Cycles' per-kind defaults, diffuse 4 and glossy 4, would cut paths earlier).
CYCLES_MATCHED = {
    "device": "CPU", "pixel_filter_type": "BOX", "filter_width": 1.0, "use_denoising": False,
    "use_adaptive_sampling": False, "sample_clamp_direct": 0.0, "sample_clamp_indirect": 0.0,
    "light_sampling_threshold": 0.0, "blur_glossy": 0.0, "use_guiding": False, "sampling_pattern": "TABULATED_SOBOL",
    "use_animated_seed": False,
    "diffuse_bounces": 1024, "glossy_bounces": 1024, "transmission_bounces": 1024, "volume_bounces": 1024,
    "transparent_max_bounces": 1024,
}


@dataclasses.dataclass
class Reference:
    """mean (H, W, 3) float64, stderr (H, W, 3) the standard error of that mean, layers {name: (H, W, 3) or
    (H, W)} the optional named layers, kind 'cycles' or 'analytic', comment the header's description."""
    mean: np.ndarray
    stderr: np.ndarray
    layers: dict = dataclasses.field(default_factory=dict)
    kind: str = "cycles"
    comment: str = ""

    @property
    def var(self):
        """The variance of the mean, stderr^2 (what error metrics subtract as the reference's own noise)."""
        return self.stderr ** 2


def read_exr(path):
    """(pixels (H, W, C) float64 top row first, header dict) of an EXR's first part; C = its R, G, B(, A)."""
    import OpenEXR
    with OpenEXR.File(str(path)) as f:
        header, ch = dict(f.header()), f.channels()     # copies: the file's header is cleared on close
        for key in ("RGBA", "RGB"):
            if key in ch:
                return np.asarray(ch[key].pixels, np.float64), header
        return np.stack([np.asarray(ch[c].pixels, np.float64) for c in "RGB"], axis=-1), header


def write_reference(path, mean, stderr, kind, comment, software, layers=None):
    """Write the reference EXR ``path``: mean as R, G, B (float32), stderr as stderr.R/G/B (half: a relative
    error of 5e-4, far below the estimate's own) and ``layers`` {channel name: 2-D array} as given (their dtype
    kept). Returns the path."""
    import OpenEXR
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, "comment": comment,
              "software": software, "kajiya.reference_kind": kind}
    channels = {c: np.ascontiguousarray(mean[..., i], np.float32) for i, c in enumerate("RGB")}
    channels.update({f"stderr.{c}": np.ascontiguousarray(stderr[..., i], np.float16) for i, c in enumerate("RGB")})
    channels.update({k: np.ascontiguousarray(v) for k, v in (layers or {}).items()})
    OpenEXR.File(header, channels).write(str(path))
    return path


def read_reference(path):
    """The Reference in ``path`` (see the module docstring). Raises FileNotFoundError when it is missing."""
    import OpenEXR
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: make it with tests/refs/make_refs.py or tools/make_bench_refs.py")
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header, ch = dict(f.header()), f.channels()
        pixels = {k: np.asarray(v.pixels, np.float64) for k, v in ch.items()}
    mean = np.stack([pixels.pop(c) for c in "RGB"], axis=-1)
    stderr = np.stack([pixels.pop(f"stderr.{c}") for c in "RGB"], axis=-1)
    layers = {}
    for key in sorted(pixels):
        layer, _, chan = key.rpartition(".")
        if chan == "Y":
            layers[layer] = pixels[key]
        elif chan == "R":
            layers[layer] = np.stack([pixels[f"{layer}.{c}"] for c in "RGB"], axis=-1)
    return Reference(mean, stderr, layers, str(header.get("kajiya.reference_kind", "cycles")),
                     str(header.get("comment", "")))
