"""The counter-based sampler of sampling/ (rng.py, sobol.py, sampler.py) per row, and per bounce for a whole wave:
the same uint32 arithmetic, so every u is the NumPy sampler's bit for bit (tests/core/test_kernels_core.py).

A path's keys are (pixel_key, index, path_key) as SampleKeys holds them; ``stratified_dims`` is the Sampler's:
dimensions below it draw Owen-scrambled Sobol points, the rest the independent hash.

The arithmetic is written once, in uint32 steps (``_pcg32`` ... ``_sobol_2d32``: every product and sum cast back to
uint32, because numba widens integer arithmetic to 64 bits), inlined both into the per-row functions (``get1d``,
``get2d``) and into ``bounce_samples``, which draws the numbers one bounce of a wave's live paths reads, for all of
them at once. That loop has no branch and no table (Sobol's second dimension in five shifts,
``_sobol_dim1_reversed32``), so LLVM runs it on several paths per instruction (SIMD).
"""
import numpy as np

from ..integrators.path import DIM_BSDF, DIM_LIGHT_POINT, DIM_LIGHT_SELECT, DIM_LOBE, DIM_RR
from ..sampling.sampler import DIM_LENS
from .jit import kernel, step

_U24 = 1.0 / (1 << 24)
u32 = np.uint32

# bounce_samples' rows: one bounce's numbers per live path (integrators/path.py's dimension layout)
U_LIGHT_SELECT, U_LIGHT_0, U_LIGHT_1, U_LOBE, U_BSDF_0, U_BSDF_1, U_RR = range(7)
N_BOUNCE_SAMPLES = 7


@step
def _pcg32(v):
    """rng.pcg on a uint32: PCG-RXS-M-XS, modulo 2^32."""
    state = u32(u32(v * u32(747796405)) + u32(2891336453))
    shift = u32(u32(state >> u32(28)) + u32(4))
    word = u32(u32(u32(state >> shift) ^ state) * u32(277803737))
    return u32(u32(word >> u32(22)) ^ word)


@step
def _reverse32(x):
    """sobol.reverse_bits on a uint32."""
    x = u32(u32(u32(x >> u32(1)) & u32(0x55555555)) | u32(u32(x & u32(0x55555555)) << u32(1)))
    x = u32(u32(u32(x >> u32(2)) & u32(0x33333333)) | u32(u32(x & u32(0x33333333)) << u32(2)))
    x = u32(u32(u32(x >> u32(4)) & u32(0x0F0F0F0F)) | u32(u32(x & u32(0x0F0F0F0F)) << u32(4)))
    x = u32(u32(u32(x >> u32(8)) & u32(0x00FF00FF)) | u32(u32(x & u32(0x00FF00FF)) << u32(8)))
    return u32(u32(x >> u32(16)) | u32(x << u32(16)))


@step
def _laine_karras32(x, seed):
    """sobol._laine_karras on a uint32."""
    x = u32(x + seed)
    x = u32(x ^ u32(x * u32(0x6C50B47C)))
    x = u32(x ^ u32(x * u32(0xB82F1E52)))
    x = u32(x ^ u32(x * u32(0xC7AFE638)))
    return u32(x ^ u32(x * u32(0x8D22F6E6)))


@step
def _owen32(x, seed):
    return _reverse32(_laine_karras32(_reverse32(x), seed))


@step
def _sobol_dim1_reversed32(index):
    """sobol.sobol_dim1 with its bits reversed, in five shifts. Its generator columns are Pascal's triangle mod 2
    (v_j = v_{j-1} ^ v_{j-1} >> 1): bit 31 - k of the point is the XOR of the index bits j whose positions contain
    k's (Lucas: C(j, k) is odd iff k's bits are among j's), so the reversed point is the index's superset sum over
    bit positions, one pass per bit of a position (tests/core/test_kernels_core.py holds it to the byte tables)."""
    z = u32(index)
    z = u32(z ^ u32(u32(z >> u32(1)) & u32(0x55555555)))
    z = u32(z ^ u32(u32(z >> u32(2)) & u32(0x33333333)))
    z = u32(z ^ u32(u32(z >> u32(4)) & u32(0x0F0F0F0F)))
    z = u32(z ^ u32(u32(z >> u32(8)) & u32(0x00FF00FF)))
    return u32(z ^ u32(u32(z >> u32(16)) & u32(0x0000FFFF)))


@step
def _unit24(x):
    """The top 24 bits of a uint32 as a float in [0, 1 - 2^-24] (through int32: a conversion SIMD units have)."""
    return np.float64(np.int32(u32(x >> u32(8)))) * _U24


@step
def _uniform32(path_key, dim):
    """rng.uniform: u in [0, 1 - 2^-24] for dimension ``dim`` of a path key."""
    salt = _pcg32(u32(u32(u32(dim) * u32(0x9E3779B9)) + u32(1)))
    return _unit24(_pcg32(u32(path_key) ^ salt))


@step
def _shuffle32(pixel_key, index, dim):
    salt = _pcg32(u32(u32(u32(dim) * u32(0x9E3779B9)) + u32(7)))
    h = _pcg32(u32(u32(pixel_key) ^ salt))
    return h, _owen32(u32(index), h)


@step
def _sobol_1d32(pixel_key, index, dim):
    """sobol.sample_1d: a scrambled van der Corput value in [0, 1)."""
    h, shuffled = _shuffle32(pixel_key, index, dim)
    return _unit24(_reverse32(_laine_karras32(shuffled, _pcg32(u32(h ^ u32(0xA511E9B3))))))


@step
def _sobol_2d32(pixel_key, index, dim):
    """sobol.sample_2d: a stratified point for dimensions (dim, dim + 1)."""
    h, shuffled = _shuffle32(pixel_key, index, dim)
    x = _reverse32(_laine_karras32(shuffled, _pcg32(u32(h ^ u32(0xA511E9B3)))))
    # Owen-scrambled Sobol dimension 1: reverse(LK(reverse(y))), the inner reverse undone by the reversed point
    y = _reverse32(_laine_karras32(_sobol_dim1_reversed32(shuffled), _pcg32(u32(h ^ u32(0x63D83595)))))
    return _unit24(x), _unit24(y)


@step
def _stratified_1d(dim, stratified_dims):
    """Sampler.get1d's choice: a Sobol draw below the stratified dimensions, the hash beyond."""
    return dim < stratified_dims


@step
def _stratified_2d(dim, stratified_dims):
    """Sampler.get2d's choice: both dimensions stratified, or the lens pair whenever anything is."""
    return dim + 1 < stratified_dims or (dim == DIM_LENS and stratified_dims > 0)


@step
def _get1d(pixel_key, index, path_key, stratified_dims, dim):
    """Sampler.get1d, both draws made and one kept (no branch: the SIMD loop's form)."""
    s = _sobol_1d32(pixel_key, index, dim)
    h = _uniform32(path_key, dim)
    return s if _stratified_1d(dim, stratified_dims) else h


@step
def _get2d(pixel_key, index, path_key, stratified_dims, dim):
    """Sampler.get2d, both draws made and one kept."""
    s0, s1 = _sobol_2d32(pixel_key, index, dim)
    h0, h1 = _uniform32(path_key, dim), _uniform32(path_key, dim + 1)
    stratified = _stratified_2d(dim, stratified_dims)
    return (s0 if stratified else h0), (s1 if stratified else h1)


@kernel
def pcg(v):
    """rng.pcg on one value (an integer < 2^32): PCG-RXS-M-XS, modulo 2^32 (as a uint64)."""
    return np.uint64(_pcg32(u32(v)))


@kernel
def get1d(pixel_key, index, path_key, stratified_dims, dim):
    """Sampler.get1d for one path (only the draw kept is made)."""
    if _stratified_1d(dim, stratified_dims):
        return _sobol_1d32(pixel_key, index, dim)
    return _uniform32(path_key, dim)


@kernel
def get2d(pixel_key, index, path_key, stratified_dims, dim):
    """Sampler.get2d for one path (only the draws kept are made)."""
    if _stratified_2d(dim, stratified_dims):
        return _sobol_2d32(pixel_key, index, dim)
    return _uniform32(path_key, dim), _uniform32(path_key, dim + 1)


@kernel
def bounce_samples(pixel_key, index, path_key, depth, n, stratified_dims, dim_bounce, dims_per_bounce, out):
    """The numbers one bounce reads, for paths 0..n-1 at their own depth (vertex dimension d = dim_bounce +
    dims_per_bounce depth): out[U_LIGHT_SELECT, i] = get1d(d + DIM_LIGHT_SELECT), out[U_LIGHT_0:U_LIGHT_1 + 1, i] =
    get2d(d + DIM_LIGHT_POINT), then the lobe (get1d), the BSDF direction (get2d) and Russian roulette (get1d).
    ``out`` (N_BOUNCE_SAMPLES, >= n) float64; the first light sample's numbers only (light_samples > 1 draws the
    others per row)."""
    for i in range(n):
        pk, idx, key = pixel_key[i], index[i], path_key[i]
        d = dim_bounce + dims_per_bounce * depth[i]
        out[U_LIGHT_SELECT, i] = _get1d(pk, idx, key, stratified_dims, d + DIM_LIGHT_SELECT)
        out[U_LIGHT_0, i], out[U_LIGHT_1, i] = _get2d(pk, idx, key, stratified_dims, d + DIM_LIGHT_POINT)
        out[U_LOBE, i] = _get1d(pk, idx, key, stratified_dims, d + DIM_LOBE)
        out[U_BSDF_0, i], out[U_BSDF_1, i] = _get2d(pk, idx, key, stratified_dims, d + DIM_BSDF)
        out[U_RR, i] = _get1d(pk, idx, key, stratified_dims, d + DIM_RR)
