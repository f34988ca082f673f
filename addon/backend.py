# SPDX-License-Identifier: GPL-3.0-or-later
"""The compiled backend seen from Blender: where its kernel cache lives, compiling it ahead at registration, and
telling the artist once when a render falls back to the NumPy core.

The kernel cache (numba's NUMBA_CACHE_DIR), chosen at registration:

1. Kajiya installed as an extension (``bl_ext.<repo>.kajiya``): the extension's own user folder,
   ``bpy.utils.extension_path_user(__package__, path="kernels", create=True)``, i.e.
   ``<user extensions>/.user/<repo>/kajiya/kernels``, which upgrades keep (the extension's folder is replaced).
2. Otherwise (the repository loaded as a legacy add-on by tools/addon_loader.py: the tests, ``./kajiya render``):
   NUMBA_CACHE_DIR when it is set (tests/conftest.py points it into the venv), else the core's default,
   ``engine_core/kernels/__pycache__/numba`` (git-ignored, never packaged).
The core keeps a subfolder per package name and version of its sources under that folder (kernels/__init__.py).

At registration a daemon thread sets the cache folder and calls the core's ``warm_kernels`` (it renders a tiny
scene, so every kernel is compiled, or loaded from the cache, before the first real render asks for it): the
registration itself returns at once. A render that needs the kernels waits for that thread, the status bar saying
``COMPILING``. Nothing here touches bpy off the main thread.
"""
import os
import threading
import time
import traceback

import bpy

COMPILING = "Compiling kernels (first render only)\u2026"
FALLBACK_TAIL = "; rendering with the NumPy core"      # the core's RenderStats.backend_note may end with it already
ITEMS = (
    ('AUTO', "Automatic",
     "Compiled kernels when they can be loaded on this computer (fastest), otherwise the NumPy core, with one "
     "warning saying why"),
    ('COMPILED', "Compiled",
     "Always the compiled kernels (Numba); a render stops with an error when they cannot be loaded. For testing"),
    ('NUMPY', "NumPy",
     "Always the NumPy core: slower, the reference the compiled kernels are tested against. For debugging"),
)

_WARM = {"thread": None, "cache": None, "reason": None, "error": None, "seconds": None}
_said = set()       # fallback messages already reported in this session (each is said once)


def cache_dir(package):
    """Where the kernel cache goes for an add-on loaded as ``package`` (see the module's docstring); None leaves
    numba's default."""
    if package.startswith("bl_ext."):
        try:
            path = bpy.utils.extension_path_user(package, path="kernels", create=True)
        except (ValueError, AttributeError):       # not an extension after all; Blender before 4.2
            path = ""
        if path:
            return path
    return os.environ.get("NUMBA_CACHE_DIR") or None


def start_warm(package):
    """Compile (or load from the cache) the kernels on a daemon thread, once per process; returns at once."""
    if _WARM["thread"] is not None:
        return _WARM["thread"]
    _WARM["cache"] = cache_dir(package)
    thread = threading.Thread(target=_warm, args=(_WARM["cache"],), name="kajiya-warm-kernels", daemon=True)
    _WARM["thread"] = thread
    thread.start()
    return thread


def _warm(cache):
    start = time.perf_counter()
    try:
        from ..engine_core import set_kernel_cache_dir, warm_kernels
        if cache:
            set_kernel_cache_dir(cache)
        _WARM["reason"] = warm_kernels()
    except Exception as exc:       # the core itself cannot load (a missing wheel: the render says so) or a bug
        _WARM["error"] = f"{type(exc).__name__}: {exc}"
        if not isinstance(exc, ImportError):
            traceback.print_exc()
    _WARM["seconds"] = time.perf_counter() - start


def warming():
    """Whether the background compile is still running."""
    thread = _WARM["thread"]
    return thread is not None and thread.is_alive()


def wait_warm(status, should_stop, poll=0.1):
    """Before a render that may use the kernels: wait for the background compile, saying ``COMPILING`` through
    ``status`` while it runs; or, when no compile ran in this process (or it failed), compile here. False when
    ``should_stop()`` asked to stop while waiting."""
    thread = _WARM["thread"]
    if thread is not None and thread.is_alive():
        status(COMPILING)
        while thread.is_alive():
            thread.join(poll)
            if should_stop():
                return False
        return True
    from ..engine_core import kernels_warm, warm_kernels
    if not kernels_warm():
        status(COMPILING)
        warm_kernels()           # a no-op returning the reason when the kernels cannot load
    return True


def fallback_message(chosen, backend, note):
    """The warning for a render that used the NumPy core for a reason (``note``, the core's
    RenderStats.backend_note: "compiled kernels unavailable: <reason>[; rendering with the NumPy core]") other than
    the artist choosing it, or None: each message once per session."""
    if chosen == 'NUMPY' or backend != 'NUMPY' or not note:
        return None
    message = note if note.endswith(FALLBACK_TAIL) else note + FALLBACK_TAIL
    if message in _said:
        return None
    _said.add(message)
    return message


def stats_text(backend):
    """The stats line's word for the backend that rendered ("" until the core says)."""
    return {"COMPILED": "compiled", "NUMPY": "NumPy core"}.get(backend, "")


def register():
    start_warm(__package__.rpartition(".")[0] or __package__)


def unregister():
    # a compile in progress finishes on its daemon thread; registering again does not start another
    from ..engine_core import release_kernel_memory
    release_kernel_memory()     # the idle wave memory renders keep for the next render
