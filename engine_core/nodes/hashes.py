"""Cycles' hashes, bit for bit, for the procedural textures: Bob Jenkins' lookup3 (util/hash.h) and the PCG
integer hash (Jarzynski & Olano) that newer Cycles uses for Voronoi cells.

lookup3's ``final``/``mix`` run on uint32 words with wrapping NumPy arithmetic: a float is hashed by its float32
bit pattern, a hash becomes a float in [0, 1] as float32(h) * 2^-32. PCG runs in signed int32 as Cycles writes it.
Only hash inputs that are themselves floats (White Noise, Voronoi cells under lookup3) go through float32.
"""
import numpy as np

U32 = np.uint32


def u32(x):
    """Integers (any signed type) -> their uint32 two's-complement words."""
    return (np.asarray(x).astype(np.int64) & 0xFFFFFFFF).astype(U32)


def _rot(x, k):
    return (x << U32(k)) | (x >> U32(32 - k))


# Bob Jenkins' lookup3 rounds as Cycles writes them (util/hash.h final and mix), as tables of (x, y, z, k):
# final: x = (x ^ y) - rot(y, k); mix: x = (x - z) ^ rot(z, k), then z = z + y.
_FINAL = (("c", "b", 14), ("a", "c", 11), ("b", "a", 25), ("c", "b", 16), ("a", "c", 4), ("b", "a", 14),
          ("c", "b", 24))
_MIX = (("a", "c", "b", 4), ("b", "a", "c", 6), ("c", "b", "a", 8), ("a", "c", "b", 16), ("b", "a", "c", 19),
        ("c", "b", "a", 4))


def _final(a, b, c):
    r = {"a": a, "b": b, "c": c}
    for x, y, k in _FINAL:
        r[x] = (r[x] ^ r[y]) - _rot(r[y], k)
    return r["c"]


def _mix(a, b, c):
    r = {"a": a, "b": b, "c": c}
    for x, z, y, k in _MIX:
        r[x] = (r[x] - r[z]) ^ _rot(r[z], k)
        r[z] = r[z] + r[y]
    return r["a"], r["b"], r["c"]


def hash_uint(*keys):
    """Cycles' hash_uint / hash_uint2 / hash_uint3 / hash_uint4 of 1-4 uint32 arrays (broadcast): uint32 array."""
    keys = np.broadcast_arrays(*[np.atleast_1d(np.asarray(k, U32)) for k in keys])
    n = len(keys)
    with np.errstate(over='ignore'):
        init = np.full(keys[0].shape, (0xdeadbeef + (n << 2) + 13) & 0xFFFFFFFF, U32)
        a, b, c = init.copy(), init.copy(), init.copy()
        if n == 4:
            a, b, c = _mix(a + keys[0], b + keys[1], c + keys[2])
            return _final(a + keys[3], b, c)
        a = a + keys[0]
        if n >= 2:
            b = b + keys[1]
        if n == 3:
            c = c + keys[2]
        return _final(a, b, c)


def uint_to_float(h):
    """Cycles' uint_to_float_incl: float32(h) * 2^-32 (the float32 of 0xFFFFFFFF is 2^32), in [0, 1]."""
    return (np.asarray(h).astype(np.float32) * np.float32(2.0 ** -32)).astype(np.float64)


def float_bits(x):
    return np.ascontiguousarray(np.asarray(x, np.float32)).view(U32)


def hash_float(*xs):
    """Cycles' hash_float{,2,3,4}_to_float: the float32 bit patterns of 1-4 floats hashed to [0, 1] (float64)."""
    return uint_to_float(hash_uint(*[float_bits(np.atleast_1d(x)) for x in xs]))


def hash_to_float3(*xs):
    """Cycles' hash_float{,2,3,4}_to_float3 (and hash_float3_to_float3): three hashes of the components, the
    later ones salted as Cycles salts them. (N, 3)."""
    xs = [np.asarray(x, np.float64) for x in xs]
    if len(xs) in (1, 2, 3):
        return np.stack([hash_float(*xs), hash_float(*xs, 1.0), hash_float(*xs, 2.0)], axis=-1)
    x, y, z, w = xs
    return np.stack([hash_float(x, y, z, w), hash_float(z, x, w, y), hash_float(w, z, y, x)], axis=-1)


def pcg_hash(v):
    """Cycles' hash_pcg{2,3}d_i (Jarzynski & Olano's PCG, in signed 32-bit integers as Cycles writes it, so the
    shift by 16 is arithmetic): a list of int32 arrays -> the hashed words, masked to 31 bits."""
    m = np.int32(1664525)
    with np.errstate(over='ignore'):
        v = [np.asarray(c, np.int64).astype(np.int32) * m + np.int32(1013904223) for c in v]
        for _ in range(2):
            if len(v) == 2:
                v[0] = v[0] + v[1] * m
                v[1] = v[1] + v[0] * m
            else:
                x, y, z = v
                x = x + y * z
                y = y + z * x
                z = z + x * y
                v = [x, y, z]
            if _ == 0:
                v = [c ^ (c >> np.int32(16)) for c in v]
    return [c & np.int32(0x7FFFFFFF) for c in v]


def hash_int_to_float(v):
    """Cycles' hash_int{2,3}_to_float{2,3}: PCG words as float32 / float32(0x7FFFFFFF) (= 2^-31), in [0, 1]."""
    return [(c.astype(np.float32) * np.float32(2.0 ** -31)).astype(np.float64) for c in pcg_hash(v)]
