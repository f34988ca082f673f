"""Where waves run: a pool of threads, or of forked processes that inherit the prepared scene.

NumPy releases the GIL inside its kernels, but a wave makes thousands of calls whose Python-side work holds it.
Measured on the Cornell box (256², 8 spp, this 2-core machine): two threads trace 1.4-1.5x the paths of one, two
processes 2.0x. A forked worker inherits the accelerator and every array copy-on-write, so nothing is pickled but
the wave (pixel indices) and its per-pixel sums; it needs the 'fork' start method, which only Linux offers safely.
``kind``: 'THREADS', 'PROCESSES' or 'AUTO' (processes on Linux when more than one worker is asked for).
"""
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

KINDS = ("AUTO", "THREADS", "PROCESSES")
_SHARED = None          # (function, data, camera, settings), set before the fork and inherited by the workers


def resolve(kind, n):
    """The kind of pool that will run: 'THREADS' or 'PROCESSES'."""
    if kind not in KINDS:
        raise ValueError(f"unknown worker kind {kind!r}: expected one of {KINDS}")
    can_fork = sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()
    if kind == "PROCESSES" and not can_fork:
        return "THREADS"
    if kind == "AUTO":
        return "PROCESSES" if can_fork and n > 1 else "THREADS"
    return kind


class Pool:
    """``submit(wave)`` runs ``function(data, camera, settings, wave)`` on one of ``n`` workers; a future."""

    def __init__(self, kind, n, function, data, camera, settings):
        self.kind = resolve(kind, n)
        self._args = (function, data, camera, settings)
        if self.kind == "PROCESSES":
            global _SHARED
            _SHARED = self._args
            self._pool = ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("fork"))
            # fork every worker now, while _SHARED holds this render's data
            for f in [self._pool.submit(_ready) for _ in range(n)]:
                f.result()
        else:
            self._pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="kajiya")

    def submit(self, wave):
        if self.kind == "PROCESSES":
            return self._pool.submit(_run_forked, wave)
        function, data, camera, settings = self._args
        return self._pool.submit(function, data, camera, settings, wave)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        global _SHARED
        self._pool.shutdown(wait=True, cancel_futures=True)
        _SHARED = None
        return False


def _ready():
    return True


def _run_forked(wave):
    """In a forked worker: trace the wave and return its result with this worker's Embree counters for it (the
    parent's accelerator never sees the child's queries)."""
    function, data, camera, settings = _SHARED
    accel = data.accel
    before = (accel.rays, accel.seconds, accel.bad_rays)
    result = function(data, camera, settings, wave)
    result.counters = (accel.rays - before[0], accel.seconds - before[1], accel.bad_rays - before[2])
    return result
