"""Where waves run: a pool of threads, or of forked processes that inherit the prepared scene.

NumPy releases the GIL inside its kernels, but a wave makes thousands of calls whose Python-side work holds it.
Measured on the Cornell box (256², 8 spp, this 2-core machine): two threads trace 1.4-1.5x the paths of one, two
processes 2.0x. A forked worker inherits the accelerator and every array copy-on-write, so nothing is pickled but
the wave (pixel indices) and its per-pixel sums; it needs the 'fork' start method, which only Linux offers safely.
``kind``: 'THREADS', 'PROCESSES' or 'AUTO' (processes on Linux when more than one worker is asked for).

Forking a process that runs other threads (bpy starts five on import) copies locks those threads may hold; the
child can deadlock on one. Python 3.12 warns about exactly this. So processes are used only on Python 3.11 (Blender
4.2 to 5.0), where the measured gain was taken and the child runs nothing but NumPy and Embree (glibc's malloc and
OpenBLAS reset their locks at fork); from Python 3.12 (Blender 5.1 and later) a multi-threaded process always uses
threads, even when processes are asked for. Both kinds give the same image, bit for bit.
"""
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

KINDS = ("AUTO", "THREADS", "PROCESSES")
_SHARED = None          # (function, prepared, camera, settings), set before the fork and inherited by the workers


def resolve(kind, n):
    """The kind of pool that will run: 'THREADS' or 'PROCESSES'."""
    if kind not in KINDS:
        raise ValueError(f"unknown worker kind {kind!r}: expected one of {KINDS}")
    can_fork = fork_is_safe()
    if kind == "PROCESSES" and not can_fork:
        return "THREADS"
    if kind == "AUTO":
        return "PROCESSES" if can_fork and n > 1 else "THREADS"
    return kind


def _thread_count():
    """OS threads in this process (Linux), or None where it cannot be read."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return None


def fork_is_safe():
    """Whether waves may run on forked processes here: Linux with 'fork', and Python < 3.12 or one thread only."""
    if not sys.platform.startswith("linux") or "fork" not in multiprocessing.get_all_start_methods():
        return False
    return sys.version_info < (3, 12) or _thread_count() == 1


class Pool:
    """``submit(wave)`` runs ``function(prepared, camera, settings, wave)`` on one of ``n`` workers; a future."""

    def __init__(self, kind, n, function, prepared, camera, settings):
        self.kind = resolve(kind, n)
        self._args = (function, prepared, camera, settings)
        if self.kind == "PROCESSES":
            global _SHARED
            _SHARED = self._args
            self._pool = ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("fork"))
            # fork every worker now, while _SHARED holds this render's prepared
            for f in [self._pool.submit(_ready) for _ in range(n)]:
                f.result()
        else:
            self._pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="kajiya")

    def submit(self, wave):
        if self.kind == "PROCESSES":
            return self._pool.submit(_run_forked, wave)
        function, prepared, camera, settings = self._args
        return self._pool.submit(function, prepared, camera, settings, wave)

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
    function, prepared, camera, settings = _SHARED
    accel = prepared.accel
    before = (accel.rays, accel.seconds, accel.bad_rays)
    result = function(prepared, camera, settings, wave)
    result.counters = (accel.rays - before[0], accel.seconds - before[1], accel.bad_rays - before[2])
    return result
