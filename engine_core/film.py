"""The film: per-pixel float64 sums of the radiance estimates, their squares and sample counts.

A float32 running sum of 2^25 samples of 0.1 reaches only 0.0625; float64 keeps ~1e-16 relative error. The pixel
value under the box filter is sum / count, and the standard error of that mean is sqrt(var / count).
"""
import numpy as np


class Film:
    def __init__(self, width, height):
        self.width, self.height = int(width), int(height)
        n = self.width * self.height
        self.sum = np.zeros((n, 3))       # (P, 3) float64, sum of L over samples
        self.sum_sq = np.zeros((n, 3))    # (P, 3) float64, sum of L^2
        self.count = np.zeros(n, np.int64)  # (P,) samples taken per pixel

    def add(self, pixels, L_sum, L_sq_sum, n_samples):
        """Accumulate per-pixel sums over ``n_samples`` samples for the contiguous pixel range/index ``pixels``."""
        self.sum[pixels] += L_sum
        self.sum_sq[pixels] += L_sq_sum
        self.count[pixels] += n_samples

    def mean(self):
        """(H, W, 3) float64 pixel estimates, top row first; pixels without samples are 0."""
        c = np.maximum(self.count, 1)[:, None]
        return (self.sum / c).reshape(self.height, self.width, 3)

    def std_error(self):
        """(H, W, 3) float64 standard error of each pixel mean (unbiased sample variance / count)."""
        c = self.count[:, None].astype(np.float64)
        mean = self.sum / np.maximum(c, 1.0)
        var = np.maximum(self.sum_sq - c * mean * mean, 0.0) / np.maximum(c - 1.0, 1.0)
        return np.sqrt(var / np.maximum(c, 1.0)).reshape(self.height, self.width, 3)

    @property
    def samples_min(self):
        return int(self.count.min()) if len(self.count) else 0
