"""The film: per-pixel float64 sums of the radiance estimates, their squares and sample counts.

A float32 running sum of 2^25 samples of 0.1 reaches only 0.0625; float64 keeps ~1e-16 relative error. The pixel
value under the box filter is sum / count, and the standard error of that mean is sqrt(var / count).
"""
import numpy as np


class Film:
    def __init__(self, width, height, batches=1):
        self.width, self.height = int(width), int(height)
        self.batches = max(1, int(batches))
        n = self.width * self.height
        self.sum = np.zeros((n, 3))       # (P, 3) float64, sum of L over samples
        self.sum_sq = np.zeros((n, 3))    # (P, 3) float64, sum of L^2
        self.count = np.zeros(n, np.int64)  # (P,) samples taken per pixel
        self.passes = {}                  # name -> (P, C) float64 sums of other passes (bounce terms, AOVs)
        self.batch_sum = np.zeros((n, self.batches, 3))      # (P, B, 3) sums per independent sample batch
        self.batch_count = np.zeros((n, self.batches), np.int64)

    def add(self, pixels, L_sum, L_sq_sum, n_samples, passes=None, batch_sum=None, batch_count=None):
        """Accumulate per-pixel sums over ``n_samples`` samples for ``pixels`` (a slice, or an index array with
        each pixel at most once);
        ``passes``: name -> (n_pixels, C) sums of other passes; batch_sum (n_pixels, B, 3) and batch_count (B,)
        the same samples split by batch (sampler.Sampler)."""
        if batch_sum is not None:
            self.batch_sum[pixels] += batch_sum
            self.batch_count[pixels] += batch_count
        self.sum[pixels] += L_sum
        self.sum_sq[pixels] += L_sq_sum
        self.count[pixels] += n_samples          # a scalar, or (n_pixels,) per-pixel counts
        for name, value in (passes or {}).items():
            if name not in self.passes:
                self.passes[name] = np.zeros((len(self.count), value.shape[1]))
            self.passes[name][pixels] += value

    def pass_mean(self, name):
        """(H, W, C) per-pixel mean of a named pass (top row first)."""
        c = np.maximum(self.count, 1)[:, None]
        value = self.passes[name]
        return (value / c).reshape(self.height, self.width, value.shape[1])

    def sample_count(self):
        """(H, W) samples per pixel."""
        return self.count.reshape(self.height, self.width).astype(np.float64)

    def mean(self):
        """(H, W, 3) float64 pixel estimates, top row first; pixels without samples are 0."""
        c = np.maximum(self.count, 1)[:, None]
        return (self.sum / c).reshape(self.height, self.width, 3)

    def std_error(self):
        """(H, W, 3) float64 standard error of each pixel mean.

        With B > 1 independent batches: the spread of the batch means, sqrt(sum_b (m_b - m)^2 / (B (B - 1))),
        honest for stratified samples. With one batch: the iid formula sqrt(s^2 / n), which overstates the error of
        a stratified estimate (and is exact for independent sampling).
        """
        if self.batches > 1 and np.all(self.batch_count > 0):
            m_b = self.batch_sum / self.batch_count[:, :, None]
            m = m_b.mean(axis=1, keepdims=True)
            var = np.sum((m_b - m) ** 2, axis=1) / (self.batches * (self.batches - 1))
            return np.sqrt(var).reshape(self.height, self.width, 3)
        c = self.count[:, None].astype(np.float64)
        mean = self.sum / np.maximum(c, 1.0)
        var = np.maximum(self.sum_sq - c * mean * mean, 0.0) / np.maximum(c - 1.0, 1.0)
        return np.sqrt(var / np.maximum(c, 1.0)).reshape(self.height, self.width, 3)

    @property
    def samples_min(self):
        return int(self.count.min()) if len(self.count) else 0

    def relative_error(self):
        """(relative RMS error of the image, its standard error): sqrt(mean(se^2)) / mean(|L|) over pixels and
        channels, the uncertainty from the spread of se^2 across pixels (delta method)."""
        se2 = self.std_error() ** 2
        mean_l = float(np.mean(np.abs(self.mean())))
        if mean_l <= 0.0 or se2.size == 0:
            return 0.0, 0.0
        ms = float(se2.mean())
        rel = np.sqrt(ms) / mean_l
        ms_se = float(se2.std() / np.sqrt(se2.size))
        return rel, 0.5 * rel * ms_se / ms if ms > 0 else 0.0
