"""Counter-based random numbers: u = hash(seed, pixel, sample, dimension) in [0, 1).

No state is carried between draws, so the value of a sample depends only on its key: an image does not depend on
wave size, thread chunking, evaluation order or cancel-and-resume, and the same seed gives the same image bit for bit.

The mixing function is the PCG-RXS-M-XS 32-bit output permutation (Jarzynski & Olano, "Hash Functions for GPU
Rendering", JCGT 2020), applied to uint32 arrays. The sample index is a uint64 folded in two 32-bit halves, so
streams do not repeat past 2^32 samples.
"""
import numpy as np

_U24 = np.float32(1.0 / (1 << 24))
_GOLDEN = np.uint32(0x9E3779B9)


def pcg(v):
    """One round of the PCG hash on a uint32 array (or scalar); wraps modulo 2^32."""
    v = np.asarray(v, dtype=np.uint32)
    with np.errstate(over="ignore"):
        state = v * np.uint32(747796405) + np.uint32(2891336453)
        shift = (state >> np.uint32(28)) + np.uint32(4)
        word = ((state >> shift) ^ state) * np.uint32(277803737)
    return (word >> np.uint32(22)) ^ word


def path_keys(seed, pixel, sample):
    """Per-path hash key from (seed, pixel, sample); shape of ``pixel`` and ``sample`` (broadcast), uint32.

    seed: int; pixel: (N,) integer pixel index (row-major from the top-left); sample: (N,) integer sample index < 2^64.
    """
    sample = np.asarray(sample, dtype=np.uint64)
    lo = (sample & np.uint64(0xFFFFFFFF)).astype(np.uint32)
    hi = (sample >> np.uint64(32)).astype(np.uint32)
    k = pcg(np.uint32(seed & 0xFFFFFFFF))
    k = pcg(k ^ np.asarray(pixel, dtype=np.uint32))
    k = pcg(k ^ hi)
    return pcg(k ^ lo)


def uniform(keys, dim):
    """Uniform float32 in [0, 1 - 2^-24] for sample dimension ``dim`` of each path key; never 1.0.

    The top 24 bits of the hash are exactly representable in float32, so no rounding can reach 1.0.
    """
    with np.errstate(over="ignore"):
        h = pcg(keys ^ pcg(np.uint32(dim) * _GOLDEN + np.uint32(1)))
    return (h >> np.uint32(8)).astype(np.float32) * _U24


def uniform2(keys, dim):
    """Two uniform dimensions ``dim`` and ``dim + 1`` as an (N, 2) float32 array."""
    return np.stack([uniform(keys, dim), uniform(keys, dim + 1)], axis=-1)
