"""Row-wise vector helpers for (N, 3) arrays (numpy's axis-1 reductions over 3 elements are slow)."""
import numpy as np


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
