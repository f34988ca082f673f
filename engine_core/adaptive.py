"""Adaptive sampling: the next samples go to the pixels whose relative standard error is worst.

The estimator of a pixel does not change: its value is the plain mean of its own samples, divided by its own count
(Film.mean). What adapts is how many samples each pixel gets, as in Cycles' adaptive sampling:

    1. pilot    every pixel gets n0 samples (a power of two >= 4; the film keeps B = 2 independently scrambled
                batches, so the spread of the batch means is an honest standard error for Sobol samples)
    2. measure  the relative standard error of each pixel's luminance Y, r_q^2 = se_q^2 / (min(Y_q, Ybar_q)^2 +
                (f Ymean)^2), and r_p^2 = max(r_p^2, mean of r_q^2 over the (2k+1)^2 window, k = ``radius`` = 1):
                the window pools nine pixels' one-degree-of-freedom estimates, so one pixel's lucky (quiet) batches
                cannot stop it alone, and the max keeps a lone noisy pixel (an edge, a spark) sampling. The level
                min(Y_q, Ybar_q) (Ybar = the window's mean) judges a pixel darker than its neighbours (one beside a
                lamp, or one that missed their bright paths) on its own level, a brighter one not on its own luck;
                f Ymean (f = DARK_FLOOR = 0.5 of the image's mean luminance) measures near-black pixels in absolute
                terms, as relMSE's + 0.01 does, and keeps r scale invariant
    3. round    every pixel with r_p > threshold and fewer than ``samples`` gets the next samples of its own
                consecutive sequence (so Sobol stratification holds), about n_p ((r_p / t)^2 - 1) more
                (error ~ 1/sqrt(n)), at least n_p / 2 and at most n_p (doubling): the estimate is noisy, the next
                round corrects it. Worst first: a time limit or a cancel cuts the least noisy pixels' samples.
    4. repeat 2-3 until every pixel meets the threshold or holds ``samples`` (the cap).

Decisions are taken at round ends, after every wave of the round has been accumulated (render.py drains the wave
pipeline at a BARRIER), and a pixel's samples of one round sit in one wave: the image is the same bit for bit for
the same seed whatever the thread count.

Bias. Stopping on an error estimated from the same samples is biased in principle: a pixel whose pilot missed a
rare bright path looks converged and stops low. Measured (tests/core/test_adaptive.py, K = 32 seeds, a floor lit
only by BSDF-sampled hits of a lamp, the skewed worst case, threshold 0.1, cap 256): image-mean bias -0.50 % +- 0.14 %
with the default 16-sample pilot (-0.98 % with 4, -0.18 % with 64), the summed per-pixel bias^2 only 0.001 of the
variance; judging each pixel alone (k = 0) gives -9.5 %, which the test's tolerance catches (its negative control).
On the Cornell box (NEE + MIS, Production's threshold 0.03, K = 8 seeds at 64 x 64) the image mean is 0.99887 +-
0.00024 of uniform sampling's: -0.11 % (docs/benchmarks/presets.md, tools/bench/presets.py).

Gain. Equalising the relative error is Cycles' aim (no pixel noisier than the threshold), not the least mean error:
at an equal sample budget relMSE is 1.45-1.47x lower (two runs) on the spheres scene (caustics, glass: noise very uneven; the 99th
percentile pixel error 0.43 against 0.54) and 3.5x lower on Veach's MIS scene (tests/core/test_adaptive.py), but 1.2x higher on
the Cornell box (noise even there, so the pilot and the early stops of unlucky pixels cost more than they save).
"""
from dataclasses import dataclass

import numpy as np

from .vec import LUMINANCE

DARK_FLOOR = 0.5          # fraction of the image's mean luminance below which relative error is measured in absolute
MIN_WAVE = 4096           # paths: smaller rounds go in one wave (a wave's fixed cost is a few ms of NumPy calls)
BARRIER = "barrier"       # yielded by the planner: accumulate every pending wave before asking for more


@dataclass
class Wave:
    """Samples first[i] .. first[i] + count[i] - 1 of pixel pixels[i], for every i (each pixel once)."""
    pixels: np.ndarray   # (n,) int64 pixel index, row-major from the top-left
    first: np.ndarray    # (n,) int64 first sample index of each pixel's run
    count: np.ndarray    # (n,) int64 samples in the run, >= 1

    @property
    def paths(self):
        return int(self.count.sum())


def pilot_samples(samples, min_samples=0):
    """The pilot's spp: ``min_samples`` rounded up to a power of two, at least 4; 0 picks about sqrt(samples)
    (8 for 64, 32 for 1024); never above the cap ``samples``."""
    want = int(min_samples) if min_samples > 0 else int(np.ceil(np.sqrt(max(samples, 1))))
    return int(min(max(samples, 1), 1 << int(np.ceil(np.log2(max(want, 4))))))


def box_mean(img, radius):
    """(H, W) mean over the (2 radius + 1)^2 window of each pixel, over the pixels inside the image."""
    if radius <= 0:
        return img
    h, w = img.shape
    pad_v = np.pad(img, radius)
    pad_n = np.pad(np.ones_like(img), radius)
    total, n = np.zeros_like(img), np.zeros_like(img)
    for dy in range(2 * radius + 1):          # (2r+1)^2 shifted views: a loop over offsets, not pixels
        for dx in range(2 * radius + 1):
            total += pad_v[dy:dy + h, dx:dx + w]
            n += pad_n[dy:dy + h, dx:dx + w]
    return total / n


def relative_error(film, radius=1, floor=None):
    """(P,) float64 r_p: the windowed relative standard error of each pixel's luminance (module docstring, step 2).

    Needs a film with B >= 2 batches; pixels without samples in every batch get 0 (never chosen).
    """
    b = film.batches
    counts = film.batch_count
    y_b = (film.batch_sum @ LUMINANCE) / np.maximum(counts, 1)                 # (P, B) batch means of Y
    se2 = np.sum((y_b - y_b.mean(axis=1, keepdims=True)) ** 2, axis=1) / (b * (b - 1))
    se2 = np.where(np.all(counts > 0, axis=1), se2, 0.0)
    y = (film.sum @ LUMINANCE) / np.maximum(film.count, 1)
    shape = (film.height, film.width)
    se2, y = se2.reshape(shape), y.reshape(shape)
    dark = (DARK_FLOOR if floor is None else floor) * max(float(np.mean(y)), 0.0)
    # the lower of the pixel's and its window's brightness: a pixel darker than its neighbours (one that missed
    # their bright paths, or sits beside a lamp) is judged on its own level, a brighter one not on its own luck
    level = np.minimum(y, box_mean(y, radius))
    r2 = se2 / np.maximum(level ** 2 + dark ** 2, 1e-300)
    r2 = np.maximum(r2, box_mean(r2, radius))   # the window's mean, or the pixel's own if worse (an edge, a spark)
    return np.sqrt(r2).ravel()


def split_waves(pixels, first, count, target):
    """Cut runs listed in priority order into waves of about ``target`` paths, never splitting a pixel's run;
    each wave lists its pixels in raster order (coherent rays)."""
    ends = np.cumsum(count)
    total = int(ends[-1]) if len(ends) else 0
    n_waves = max(1, int(np.ceil(total / max(target, 1))))
    cuts = np.unique(np.searchsorted(ends, np.arange(1, n_waves) * total / n_waves, side="left") + 1)
    for idx in np.split(np.arange(len(pixels)), cuts[cuts < len(pixels)]):
        if len(idx):
            order = idx[np.argsort(pixels[idx], kind="stable")]
            yield Wave(pixels[order], first[order], count[order])


class Planner:
    """Plans the adaptive render for one Film: a generator of Waves and BARRIERs (render.py consumes it) plus the
    progress it reports (active pixels, rounds, fraction done)."""

    def __init__(self, film, samples, threshold, min_samples=0, radius=1, wave_size=1 << 16):
        self.film = film
        self.cap = max(1, int(samples))
        self.threshold = float(threshold)
        self.radius = int(radius)
        self.wave_size = int(wave_size)
        self.n0 = pilot_samples(self.cap, min_samples)
        self.next = np.zeros(film.width * film.height, np.int64)   # (P,) next sample index of each pixel
        self.rounds = 0                # decisions taken after the pilot
        self.active = len(self.next)   # pixels still sampling after the last decision
        self.capped = 0                # pixels above the threshold that hold ``samples`` already
        self.converged = False         # every pixel met the threshold (rather than the cap)
        self.fraction = 0.0            # progress estimate in [0, 1], never decreasing

    def waves(self, pilot_waves):
        """Yield ``pilot_waves`` (uniform, samples 0 .. n0-1), then round after round of adaptive waves."""
        yield from pilot_waves
        self.next[:] = self.n0
        while True:
            yield BARRIER
            pixels, inc = self.decide()
            if not len(pixels):
                return
            runs = split_waves(pixels, self.next[pixels], inc, self._wave_target(int(inc.sum())))
            self.next[pixels] += inc
            yield from runs

    def decide(self):
        """(pixels worst first, their sample increments) for the next round; empty when done."""
        r = relative_error(self.film, self.radius)
        n = self.next
        room = self.cap - n
        need = r > self.threshold
        idx = np.flatnonzero(need & (room > 0))
        self.rounds += 1
        self.active = len(idx)
        self.capped = int(np.count_nonzero(need & (room <= 0)))
        self.converged = not np.any(need)
        self.fraction = max(self.fraction, float(np.mean(np.where(need & (room > 0), n / self.cap, 1.0))))
        if not len(idx):
            return idx, idx
        idx = idx[np.argsort(-r[idx], kind="stable")]
        n_i = n[idx].astype(np.float64)
        t = max(self.threshold, 1e-12)
        inc = np.clip(n_i * ((r[idx] / t) ** 2 - 1.0), n_i / 2.0, n_i)      # error ~ 1/sqrt(n), at most doubling
        b = self.film.batches
        inc = np.minimum(np.ceil(inc / b) * b, room[idx]).astype(np.int64)  # whole batches: equal batch counts
        return idx, np.maximum(inc, 1)

    def _wave_target(self, total):
        # eight waves per round when there is enough work, so the round's last wave leaves a thread idle for a
        # short while only; independent of the thread count, so the image does not depend on it
        return min(self.wave_size, max(MIN_WAVE, int(np.ceil(total / 8))))

    @property
    def samples_mean(self):
        return float(self.film.count.mean()) if len(self.film.count) else 0.0
