"""The sampler behind every random decision of a path: (seed, pixel, sample, dimension) -> u in [0, 1).

Two modes share one interface. ``stratified`` (default) draws Owen-scrambled Sobol points (sobol.py) for the
dimensions that matter most, the film and lens positions and the first vertices' BSDF, light and roulette choices
(the integrator sets how many: integrators/path.py STRATIFIED_VERTICES); deeper dimensions, whose variance is averaged
over many paths, use the independent hash (rng.py), which is cheaper.
``independent`` uses the hash for every dimension. Either way the value is a pure function of its key.
"""
from dataclasses import dataclass

import numpy as np

from . import rng, sobol
from ..records import Record

# The camera lens position (u, v) of depth of field: a named pair of dimensions past every path vertex's
# (integrators/path.py: DIM_BOUNCE + DIMS_PER_BOUNCE * depth stays below it for any depth Blender allows) and
# below the light-splitting ones (DIM_SPLIT_BASE = 2^20). It is drawn only by a camera with an aperture, so
# turning depth of field on or off moves no other dimension, and a pinhole camera's image keeps its bits.
DIM_LENS = (1 << 20) - 2


@dataclass
class SampleKeys(Record):
    """Per-path keys, compacted together with the path."""
    pixel_key: np.ndarray   # (N,) uint32 hash of (seed, pixel, sample >> 32)
    index: np.ndarray       # (N,) uint32 sample index within the pixel (low 32 bits)
    path_key: np.ndarray    # (N,) uint32 hash of (seed, pixel, sample) for independent dimensions


class Sampler:
    """``batches`` = B splits a pixel's samples into B interleaved sequences (sample s belongs to batch s mod B, at
    index s // B), each with its own scramble: B independent randomized-QMC estimates of the pixel, whose spread
    gives an honest standard error (one scramble's samples are not independent, so their sample variance
    overstates the error of a stratified mean)."""

    def __init__(self, stratified=True, stratified_dims=14, batches=1):
        self.stratified = bool(stratified)
        self.stratified_dims = int(stratified_dims) if stratified else 0   # dims [0, n) come from Sobol
        self.batches = max(1, int(batches))

    def keys(self, seed, pixel, sample):
        sample = np.asarray(sample, np.uint64)
        batch = sample % np.uint64(self.batches)
        index = sample // np.uint64(self.batches)
        hi = (index >> np.uint64(32)).astype(np.uint32)
        pixel_key = rng.pcg(rng.pcg(np.uint32(seed & 0xFFFFFFFF) ^ np.uint32(0x2545F491))
                            ^ np.asarray(pixel, np.uint32)) ^ rng.pcg(hi)
        if self.batches > 1:
            pixel_key = rng.pcg(pixel_key ^ rng.pcg(batch.astype(np.uint32) + np.uint32(0x51ED27)))
        return SampleKeys(pixel_key, (index & np.uint64(0xFFFFFFFF)).astype(np.uint32),
                          rng.path_keys(seed, pixel, sample))

    def get1d(self, keys, dim):
        if dim < self.stratified_dims:
            return sobol.sample_1d(keys.pixel_key, keys.index, dim)
        return rng.uniform(keys.path_key, dim)

    def get2d(self, keys, dim):
        # The lens pair is stratified like the film position it is paired with (Cycles does the same).
        if dim + 1 < self.stratified_dims or (dim == DIM_LENS and self.stratified_dims > 0):
            return sobol.sample_2d(keys.pixel_key, keys.index, dim)
        return rng.uniform2(keys.path_key, dim)
