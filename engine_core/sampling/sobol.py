"""Stratified samples: Owen-scrambled Sobol points by hashing (Burley, "Practical Hash-based Owen Scrambling",
JCGT 2020) — the seed's "hierarchy with one sample per cell".

For each pixel and each pair of dimensions the sample index is shuffled by a nested uniform scramble, then mapped to
the first two Sobol dimensions (a (0, 2)-sequence: the first 2^k points of any aligned block put exactly one point in
every elementary interval of area 2^-k), and each coordinate is Owen-scrambled with its own hash seed. Pairs are
decorrelated by their seeds ("padding"), so every 2D projection is stratified and the sequence stays counter-based:
a value depends only on (seed, pixel, sample, dimension).
"""
import numpy as np

from .rng import pcg

_U24 = np.float32(1.0 / (1 << 24))


def _sobol_dim1_matrix():
    """Generator columns of Sobol's second dimension (primitive polynomial x + 1): v_j = v_{j-1} ^ (v_{j-1} >> 1)."""
    v = [1 << 31]
    for _ in range(31):
        v.append(v[-1] ^ (v[-1] >> 1))
    return np.array(v, dtype=np.uint32)


def _byte_tables(v):
    """XOR of the generator columns selected by each byte value, for each of the 4 bytes: (4, 256) uint32."""
    tables = np.zeros((4, 256), np.uint32)
    for b in range(4):
        for value in range(256):
            acc = 0
            for bit in range(8):
                if value >> bit & 1:
                    acc ^= int(v[8 * b + bit])
            tables[b, value] = acc
    return tables


_V1_TABLES = _byte_tables(_sobol_dim1_matrix())


def reverse_bits(x):
    """Reverse the 32 bits of each uint32."""
    x = np.asarray(x, np.uint32)
    x = ((x >> np.uint32(1)) & np.uint32(0x55555555)) | ((x & np.uint32(0x55555555)) << np.uint32(1))
    x = ((x >> np.uint32(2)) & np.uint32(0x33333333)) | ((x & np.uint32(0x33333333)) << np.uint32(2))
    x = ((x >> np.uint32(4)) & np.uint32(0x0F0F0F0F)) | ((x & np.uint32(0x0F0F0F0F)) << np.uint32(4))
    x = ((x >> np.uint32(8)) & np.uint32(0x00FF00FF)) | ((x & np.uint32(0x00FF00FF)) << np.uint32(8))
    return (x >> np.uint32(16)) | (x << np.uint32(16))


def _laine_karras(x, seed):
    """Burley's improved Laine-Karras hash: each bit is changed only by the bits below it (a nested scramble
    when applied to bit-reversed values)."""
    with np.errstate(over="ignore"):
        x = x + seed
        x ^= x * np.uint32(0x6C50B47C)
        x ^= x * np.uint32(0xB82F1E52)
        x ^= x * np.uint32(0xC7AFE638)
        x ^= x * np.uint32(0x8D22F6E6)
    return x


def owen_scramble(x, seed):
    """Nested uniform (Owen) scramble of 32-bit fixed-point values x in [0, 1), by hashing."""
    return reverse_bits(_laine_karras(reverse_bits(x), seed))


def sobol_dim1(index):
    """Second Sobol dimension of uint32 indices (the first is reverse_bits(index))."""
    index = np.asarray(index, np.uint32)
    t = _V1_TABLES
    return (t[0][index & np.uint32(0xFF)] ^ t[1][(index >> np.uint32(8)) & np.uint32(0xFF)]
            ^ t[2][(index >> np.uint32(16)) & np.uint32(0xFF)] ^ t[3][index >> np.uint32(24)])


def _to_unit(x):
    return (x >> np.uint32(8)).astype(np.float32) * _U24     # top 24 bits: exact in float32, never 1.0


def sample_2d(pixel_key, index, dim):
    """Stratified 2D points for dimensions (dim, dim + 1): (N, 2) float32 in [0, 1).

    pixel_key: (N,) uint32 hash of (seed, pixel); index: (N,) uint32 sample index within the pixel.
    """
    h, shuffled = _shuffle(pixel_key, index, dim)
    # owen_scramble(reverse_bits(s), k) == reverse_bits(_laine_karras(s, k)): two bit reversals saved
    x = reverse_bits(_laine_karras(shuffled, pcg(h ^ np.uint32(0xA511E9B3))))
    y = owen_scramble(sobol_dim1(shuffled), pcg(h ^ np.uint32(0x63D83595)))
    return np.stack([_to_unit(x), _to_unit(y)], axis=-1)


def _shuffle(pixel_key, index, dim):
    """Per-(pixel, dimension) hash and the Owen-shuffled sample index (keeps power-of-two prefixes stratified)."""
    with np.errstate(over="ignore"):
        h = pcg(pixel_key ^ pcg(np.uint32(dim) * np.uint32(0x9E3779B9) + np.uint32(7)))
    return h, owen_scramble(np.asarray(index, np.uint32), h)


def sample_1d(pixel_key, index, dim):
    """Stratified 1D values for dimension ``dim``: a scrambled van der Corput sequence, (N,) float32 in [0, 1)."""
    h, shuffled = _shuffle(pixel_key, index, dim)
    return _to_unit(reverse_bits(_laine_karras(shuffled, pcg(h ^ np.uint32(0xA511E9B3)))))
