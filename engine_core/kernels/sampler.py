"""The counter-based sampler of sampling/ (rng.py, sobol.py, sampler.py) per row: the same uint32 arithmetic in
uint64 registers masked to 32 bits, so every u is the NumPy sampler's bit for bit (tests/core/test_kernels_core.py).

A path's keys are (pixel_key, index, path_key) as SampleKeys holds them; ``stratified_dims`` is the Sampler's:
dimensions below it draw Owen-scrambled Sobol points, the rest the independent hash.
"""
import numpy as np

from ..sampling.sampler import DIM_LENS
from ..sampling.sobol import _V1_TABLES
from .jit import kernel

_M32 = 0xFFFFFFFF
_V1 = _V1_TABLES.astype(np.uint64)      # (4, 256): XOR of the generator columns each byte selects (sobol.py)
_U24 = 1.0 / (1 << 24)


@kernel
def pcg(v):
    """rng.pcg on one value (an integer < 2^32): PCG-RXS-M-XS, modulo 2^32."""
    state = (np.uint64(v) * np.uint64(747796405) + np.uint64(2891336453)) & np.uint64(_M32)
    shift = (state >> np.uint64(28)) + np.uint64(4)
    word = (((state >> shift) ^ state) * np.uint64(277803737)) & np.uint64(_M32)
    return (word >> np.uint64(22)) ^ word


@kernel
def uniform(path_key, dim):
    """rng.uniform: u in [0, 1 - 2^-24] for dimension ``dim`` of a path key."""
    salt = pcg((np.uint64(dim) * np.uint64(0x9E3779B9) + np.uint64(1)) & np.uint64(_M32))
    h = pcg(np.uint64(path_key) ^ salt)
    return float(h >> np.uint64(8)) * _U24


@kernel
def reverse_bits(x):
    x = np.uint64(x)
    x = ((x >> np.uint64(1)) & np.uint64(0x55555555)) | ((x & np.uint64(0x55555555)) << np.uint64(1))
    x = ((x >> np.uint64(2)) & np.uint64(0x33333333)) | ((x & np.uint64(0x33333333)) << np.uint64(2))
    x = ((x >> np.uint64(4)) & np.uint64(0x0F0F0F0F)) | ((x & np.uint64(0x0F0F0F0F)) << np.uint64(4))
    x = ((x >> np.uint64(8)) & np.uint64(0x00FF00FF)) | ((x & np.uint64(0x00FF00FF)) << np.uint64(8))
    return ((x >> np.uint64(16)) | (x << np.uint64(16))) & np.uint64(_M32)


@kernel
def _laine_karras(x, seed):
    m = np.uint64(_M32)
    x = (np.uint64(x) + np.uint64(seed)) & m
    x ^= (x * np.uint64(0x6C50B47C)) & m
    x ^= (x * np.uint64(0xB82F1E52)) & m
    x ^= (x * np.uint64(0xC7AFE638)) & m
    x ^= (x * np.uint64(0x8D22F6E6)) & m
    return x


@kernel
def _owen(x, seed):
    return reverse_bits(_laine_karras(reverse_bits(x), seed))


@kernel
def _sobol_dim1(index):
    """sobol.sobol_dim1: Sobol's second dimension of a 32-bit index, a table lookup per byte."""
    i = np.uint64(index)
    return (_V1[0, i & np.uint64(0xFF)] ^ _V1[1, (i >> np.uint64(8)) & np.uint64(0xFF)]
            ^ _V1[2, (i >> np.uint64(16)) & np.uint64(0xFF)] ^ _V1[3, (i >> np.uint64(24)) & np.uint64(0xFF)])


@kernel
def _shuffle(pixel_key, index, dim):
    salt = pcg((np.uint64(dim) * np.uint64(0x9E3779B9) + np.uint64(7)) & np.uint64(_M32))
    h = pcg(np.uint64(pixel_key) ^ salt)
    return h, _owen(index, h)


@kernel
def sobol_1d(pixel_key, index, dim):
    """sobol.sample_1d: a scrambled van der Corput value in [0, 1)."""
    h, shuffled = _shuffle(pixel_key, index, dim)
    x = reverse_bits(_laine_karras(shuffled, pcg(h ^ np.uint64(0xA511E9B3))))
    return float(x >> np.uint64(8)) * _U24


@kernel
def sobol_2d(pixel_key, index, dim):
    """sobol.sample_2d: a stratified point for dimensions (dim, dim + 1)."""
    h, shuffled = _shuffle(pixel_key, index, dim)
    x = reverse_bits(_laine_karras(shuffled, pcg(h ^ np.uint64(0xA511E9B3))))
    y = _owen(_sobol_dim1(shuffled), pcg(h ^ np.uint64(0x63D83595)))
    return float(x >> np.uint64(8)) * _U24, float(y >> np.uint64(8)) * _U24


@kernel
def get1d(pixel_key, index, path_key, stratified_dims, dim):
    """Sampler.get1d for one path."""
    if dim < stratified_dims:
        return sobol_1d(pixel_key, index, dim)
    return uniform(path_key, dim)


@kernel
def get2d(pixel_key, index, path_key, stratified_dims, dim):
    """Sampler.get2d for one path."""
    if dim + 1 < stratified_dims or (dim == DIM_LENS and stratified_dims > 0):
        return sobol_2d(pixel_key, index, dim)
    return uniform(path_key, dim), uniform(path_key, dim + 1)
