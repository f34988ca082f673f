"""The film: per-pixel float64 sums of the radiance estimates, their squares and sample counts.

A float32 running sum of 2^25 samples of 0.1 reaches only 0.0625; float64 keeps ~1e-16 relative error. The pixel
value under the box filter is sum / count, and the standard error of that mean is sqrt(var / count).

The order of the additions. Uniform sampling adds its samples along one fixed binary tree over the sample index
(``add_node``): the sum of samples [0, n) of a pixel is the left-to-right sum of the maximal aligned power-of-two
blocks of [0, n), each block the pairwise sum of its halves, down to the samples themselves. That sum is a function
of the samples alone, not of how they were cut into waves or spread over machines, so a farm (engine_core/farm.py)
that renders blocks [s0, s1) on K machines and adds them here in sample order gets the film of one machine rendering
every sample, bit for bit. The tree costs at most log2(n) partial sums beside the film (one per set bit of n, the
oldest kept in the film's own arrays); adaptive sampling, whose pixels take different sample runs, adds in wave order
(``add``).
"""
import numpy as np

FLOAT_FIELDS = ("sum", "sum_sq", "batch_sum")    # the float64 sums the tree adds (and every pass)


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
        self.taken = np.zeros(n, np.int64)  # (P,) sample indices the tree (add_node) holds of each pixel
        self._closed = False
        self._levels = {}                 # tree level -> {field: (P, ...) partial sums} (not the oldest: the film's)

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

    def add_node(self, pixels, level, L_sum, L_sq_sum, n_samples, passes=None, batch_sum=None, batch_count=None):
        """Add the sums of samples [j 2^level, (j+1) 2^level) of ``pixels`` (a slice or index array; every pixel of
        it holds the same samples so far, j 2^level of them from the film's first), each the pairwise sum of its halves, along
        the tree (module docstring). Counts are integers and add directly."""
        if self._closed:
            raise ValueError("add_node after finish()")
        t = self._common_taken(pixels)
        size = 1 << int(level)
        if t % size:
            raise ValueError(f"samples [{t}, {t + size}) past the film's origin are not an aligned tree block")
        self.count[pixels] += n_samples
        if batch_count is not None:
            self.batch_count[pixels] += batch_count
        x = {"sum": L_sum, "sum_sq": L_sq_sum}
        if batch_sum is not None:
            x["batch_sum"] = batch_sum
        for name, value in (passes or {}).items():
            if name not in self.passes:
                self.passes[name] = np.zeros((len(self.count), value.shape[1]))
            x["pass:" + name] = value
        k = int(level)
        oldest = t.bit_length() - 1         # the level of the node kept in the film's arrays
        while (t >> k) & 1:                 # the left sibling of the block is in: add it on the left and go up
            left = self._film_fields(pixels) if k == oldest else self._take(k, pixels)
            x = {f: left[f] + v for f, v in x.items()}
            k += 1
        t_new = t + size
        if t_new >> (k + 1) == 0:           # nothing older remains: the node is the film's own
            self._store_film(pixels, x)
        else:
            level_buf = self._levels.setdefault(k, {})
            for f, v in x.items():
                if f not in level_buf:
                    level_buf[f] = np.zeros((len(self.count),) + v.shape[1:])
                level_buf[f][pixels] = v
        self.taken[pixels] = t_new

    def _common_taken(self, pixels):
        taken = self.taken[pixels]
        t = int(taken.flat[0]) if taken.size else 0
        if taken.size and np.any(taken != t):
            raise ValueError("add_node: the pixels hold different numbers of samples")
        return t

    def _take(self, level, pixels):
        return {f: v[pixels] for f, v in self._levels[level].items()}

    def _fields(self):
        out = {"sum": self.sum, "sum_sq": self.sum_sq, "batch_sum": self.batch_sum}
        out.update({"pass:" + n: v for n, v in self.passes.items()})
        return out

    def _film_fields(self, pixels):
        return {f: v[pixels] for f, v in self._fields().items()}

    def _store_film(self, pixels, x):
        fields = self._fields()
        for f, v in x.items():
            fields[f][pixels] = v

    def _totals(self):
        """{field: (P, ...)} the film's sums with the tree's pending nodes added (oldest first), or the film's own
        arrays when none is pending."""
        fields = self._fields()
        if not self._levels:
            return fields
        out = {f: v.copy() for f, v in fields.items()}
        for t in np.unique(self.taken):
            t = int(t)
            rows = np.flatnonzero(self.taken == t)
            for k in range(t.bit_length() - 2, -1, -1):      # set bits below the oldest, high to low
                if (t >> k) & 1:
                    for f, v in self._levels[k].items():
                        out[f][rows] += v[rows]
        return out

    def finish(self):
        """Add the tree's pending nodes into the film's arrays (oldest first) and free them: after a render."""
        if self._levels:
            for f, v in self._totals().items():
                self._fields()[f][...] = v
            self._levels = {}
        self._closed = True                  # a later add_node would add out of the tree's order

    def pass_mean(self, name):
        """(H, W, C) per-pixel mean of a named pass (top row first)."""
        c = np.maximum(self.count, 1)[:, None]
        value = self._totals()["pass:" + name]
        return (value / c).reshape(self.height, self.width, value.shape[1])

    def pass_pixels(self, name):
        """(H, W, C) float64 pixels of a named pass as the passes are written (top row first): Std Error, Sample
        Count, or the pass's per-pixel mean."""
        if name == "Std Error":
            return self.std_error()
        if name == "Sample Count":
            return self.sample_count()[..., None]
        return self.pass_mean(name)

    def combined_rgba(self):
        """(H, W, 4) float32 Combined, top row first: the mean, alpha 1 or the Alpha pass (a transparent film)."""
        rgba = np.ones((self.height, self.width, 4), np.float32)
        rgba[..., :3] = self.mean()
        if "Alpha" in self.passes:
            rgba[..., 3] = self.pass_mean("Alpha")[..., 0]
        return rgba

    def sample_count(self):
        """(H, W) samples per pixel."""
        return self.count.reshape(self.height, self.width).astype(np.float64)

    def mean(self):
        """(H, W, 3) float64 pixel estimates, top row first; pixels without samples are 0."""
        c = np.maximum(self.count, 1)[:, None]
        return (self._totals()["sum"] / c).reshape(self.height, self.width, 3)

    def std_error(self):
        """(H, W, 3) float64 standard error of each pixel mean.

        With B > 1 independent batches: the spread of the batch means, sqrt(sum_b (m_b - m)^2 / (B (B - 1))),
        honest for stratified samples. With one batch: the iid formula sqrt(s^2 / n), which overstates the error of
        a stratified estimate (and is exact for independent sampling).
        """
        totals = self._totals()
        if self.batches > 1 and np.all(self.batch_count > 0):
            m_b = totals["batch_sum"] / self.batch_count[:, :, None]
            m = m_b.mean(axis=1, keepdims=True)
            var = np.sum((m_b - m) ** 2, axis=1) / (self.batches * (self.batches - 1))
            return np.sqrt(var).reshape(self.height, self.width, 3)
        c = self.count[:, None].astype(np.float64)
        mean = totals["sum"] / np.maximum(c, 1.0)
        var = np.maximum(totals["sum_sq"] - c * mean * mean, 0.0) / np.maximum(c - 1.0, 1.0)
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
