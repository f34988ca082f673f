"""Row-wise vector helpers for (N, 3) arrays (numpy's axis-1 reductions over 3 elements are slow, and so is fancy
indexing of 2-D arrays: ``take`` gathers rows 2-3x faster by np.take / np.compress)."""
import numpy as np

# Rec.709 luminance weights (Blender's default working space): the one definition of "how bright" the core uses to
# pick lights, lobes and cells, and to rank pixels (any positive weights would keep the estimators unbiased).
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def dot(a, b):
    """Row-wise dot product of (N, 3) arrays: (N,)."""
    return np.einsum("ij,ij->i", a, b)


def normalize(a):
    """Unit rows of (N, 3) ``a`` (zero rows stay zero)."""
    length = np.sqrt(dot(a, a))
    return a / np.where(length > 0.0, length, 1.0)[:, None]


def max_rgb(a):
    """Largest channel of each (N, 3) row."""
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])


def finite_rows(*arrays):
    """None when every element of the (N, k) arrays is finite (one fast pass), else the (N,) mask of rows whose
    elements are all finite in every array."""
    if all(np.isfinite(a).all() for a in arrays):
        return None
    ok = np.ones(len(arrays[0]), bool)
    for a in arrays:
        ok &= np.isfinite(a).all(axis=1)
    return ok


def take(a, idx):
    """a[idx] along the first axis, for an index array or a boolean mask (np.take / np.compress: the same values,
    2-3x faster than fancy indexing on (N, k) arrays)."""
    if isinstance(idx, slice):
        return a[idx]
    idx = np.asarray(idx)
    if idx.dtype == bool:
        return np.compress(idx, a, axis=0)
    return np.take(a, idx, axis=0)
