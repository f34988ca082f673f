"""A wave's rows and their per-pixel sums, without the wave-sized temporaries NumPy would make.

``wave_rows``: the pixel and sample index of each row (NumPy: repeat, arange, add, cast: five arrays per wave).
``tree_sums``: per-pixel sums of the rows' values, added in the film's tree order (render._pairwise), bit for bit.

A uniform wave holds each pixel's aligned run of ``run`` samples (a power of two) in consecutive rows: the sum of a
run is the sum of its two halves' sums, left + right, down to single rows (film.py's summation tree). NumPy's
halving (x[:, 0::2] + x[:, 1::2], repeated) makes half a wave's worth of new arrays at each level, and x * x a wave's
worth more; here one pass over the rows adds the same numbers in the same order, in place of both.
"""
import numpy as np

from .jit import kernel


@kernel
def wave_rows(pixels, first, count, pixel, sample):
    """pixel[r], sample[r] (uint64) of each row r of a wave (adaptive.Wave): pixel p's run of count[p] samples
    from first[p], the pixels in order, as render.trace_wave lays them out."""
    r = 0
    for p in range(len(pixels)):
        for j in range(count[p]):
            pixel[r] = pixels[p]
            sample[r] = np.uint64(first[p] + j)
            r += 1


@kernel
def tree_sums(x, run, square, out, partial):
    """out[p, c] = the pairwise sum of x[p run + j, c] (or of its square, ``square``) over j < run: ((x0 + x1) +
    (x2 + x3)) + ..., as render._pairwise adds them. x (n_pix run, C) float64, out (n_pix, C), partial a scratch of
    at least log2(run) + 1 float64: partial[l] holds the sum of the last complete run of 2^l rows (a binary
    counter: row j closes one run per trailing 1 bit of j)."""
    n_pix, channels = out.shape
    for p in range(n_pix):
        base = p * run
        for c in range(channels):
            level = 0
            for j in range(run):
                v = x[base + j, c]
                if square:
                    v = v * v
                level = 0
                while (j >> level) & 1:
                    v = partial[level] + v
                    level += 1
                partial[level] = v
            out[p, c] = partial[level]
