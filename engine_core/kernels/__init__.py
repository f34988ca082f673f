"""The compiled backend: the integrator's stages as Numba-compiled loops over the same SoA arrays as the NumPy core.

The NumPy core (integrators/, bsdfs/, lights/, sampling/) is the reference and the fallback; the modules here
compile the same physics per row (``@kernel`` functions that take scalars and 3-tuples) and loop over a wave's
rows in nogil machine code, so a wave makes two or three compiled calls per bounce instead of hundreds of NumPy
passes over memory. Tests hold every per-row function here to its NumPy twin on the same inputs and the same
random numbers (tests/core/test_kernels_*.py).

    jit.py        the decorators: ``kernel`` (nopython, nogil, cached, no reference counting), ``step`` (inlined)
    vec3.py       3-vectors as tuples of float64 (no allocation per row)
    sampler.py    the counter-based sampler (rng.py, sobol.py) per row, bit for bit
    geometry.py   hit points, normals, spawned origins (geometry.py) per row
    bsdf.py       the Principled BSDF (bsdfs/principled.py): sample, evaluate; bsdf_layers.py its setup per vertex,
                  bsdf_record.py the per-row record and the material matrix, bsdf_microfacet.py, bsdf_dielectric.py
                  the lobes, bsdf_tables.py the Multiscatter GGX and sheen tables
    lights.py     the light table (lights/selection.py): light samples, pdfs, escaped and crossed light per row;
                  lights_layout.py its matrix of Blender lights, lights_mesh/point/area/sun/world.py one per kind
    stages.py     the estimator's stages between two Embree queries, fused into two compiled loops
    path.py       the wave loop: Embree queries between the stages, with path regeneration; what it does not model
    warmup.py     a tiny scene that compiles every kernel ahead of the first render

Scenes the kernels do not model render on the NumPy core, and the render says which feature (path.unsupported):
shader programs setting outputs the compiled stages do not take. Shader programs, transparent shadows and textured
emitters are covered by running the NumPy core's own code between the compiled stages (path.py's array route).

Nothing here is imported until a render asks for the compiled backend (``load``): importing numba costs about half
a second, and a Blender without a numba wheel for its Python or numpy must still render, with the NumPy core.
"""
import hashlib
import os
import pathlib
from collections import Counter

BACKENDS = ("AUTO", "COMPILED", "NUMPY")
RENDERS = Counter()     # renders per backend in this process (the test suite checks what its backend fixture ran)
_STATE = {}     # "module": the loaded kernels.path module, or "reason": why it could not be loaded


def load():
    """(kernels.path module, None) when numba imports and the kernels compile or load from cache, else
    (None, reason): one line naming what failed. Tried once per process."""
    if "module" not in _STATE and "reason" not in _STATE:
        if os.environ.get("KAJIYA_DISABLE_NUMBA"):
            _STATE["reason"] = "KAJIYA_DISABLE_NUMBA is set"
        else:
            try:
                from . import path
                _STATE["module"] = path
            except Exception as exc:     # ImportError, numba's own errors on an unsupported numpy or platform
                _STATE["reason"] = f"{type(exc).__name__}: {exc}".splitlines()[0][:200]
    return _STATE.get("module"), _STATE.get("reason")


def release():
    """Let go of the compiled backend's idle wave memory (path.trim_idle(0): the workspaces a finished render
    keeps for the next); nothing when the kernels never loaded in this process."""
    module = _STATE.get("module")
    if module is not None:
        module.trim_idle(0)


def _source_key():
    """A digest of the core's sources and tables: numba's cache checks only the file of each cached function, not
    the functions and constants it compiled in, so every version of the core gets a cache folder of its own."""
    root = pathlib.Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if path.suffix in (".py", ".npz") and "__pycache__" not in path.parts:
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _configure_cache():
    """Cache this copy's kernels under <base>/<package name>-<source key>, through a cache locator of its own that
    numba asks first: the package name too, because the cache index records the kernels' argument types by module,
    and the same sources load as ``engine_core`` (the core's tests) and as ``bl_ext.<repo>.kajiya.engine_core``
    (Blender), sometimes both in one process, where numba's one global CACHE_DIR would mix the two. Numba's own
    setting is left alone for other code in the process. Base: set_cache_dir's, else $NUMBA_CACHE_DIR, else a
    folder beside these sources."""
    base = _STATE.get("cache_base") or os.environ.get("NUMBA_CACHE_DIR") or \
        str(pathlib.Path(__file__).resolve().parent / "__pycache__" / "numba")
    _STATE["cache_base"] = base
    _STATE["cache"] = os.path.join(base, f"{__name__.rsplit('.kernels', 1)[0]}-{_source_key()}")
    from numba.core import caching
    if not any(getattr(c, "package", None) == __name__ for c in caching.CacheImpl._locator_classes):

        class KernelCacheLocator(caching.UserProvidedCacheLocator):
            """Numba's user-folder locator, for the functions of this package only, in this copy's folder."""
            package = __name__

            def __init__(self, py_func, py_file):
                super().__init__(py_func, py_file)
                self._cache_path = os.path.join(_STATE["cache"], self.get_suitable_cache_subpath(py_file))

            @classmethod
            def from_function(cls, py_func, py_file):
                if not py_func.__module__.startswith(cls.package + "."):
                    return None
                return caching._SourceFileBackedLocatorMixin.from_function.__func__(cls, py_func, py_file)

        caching.CacheImpl._locator_classes.insert(0, KernelCacheLocator)


def resolve(backend):
    """(the backend a render uses, 'COMPILED' or 'NUMPY'; the reason it is not the compiled one, or None).
    AUTO: compiled when it loads. COMPILED: an error when it does not (a test or a user asked for it)."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}: expected one of {BACKENDS}")
    if backend == "NUMPY":
        return "NUMPY", "the NumPy backend was chosen"
    module, reason = load()
    if module is not None:
        return "COMPILED", None
    if backend == "COMPILED":
        raise RuntimeError(f"compiled kernels unavailable: {reason}")
    return "NUMPY", reason


def set_cache_dir(path):
    """The folder compiled kernels are cached under (a subfolder per version of the core, see _configure_cache):
    call before the first render of the process."""
    _STATE["cache_base"] = str(path)
    if "cache" in _STATE:                       # numba already imported: point it at the new folder now
        _configure_cache()


def warm():
    """Load (or compile, the first time on this machine) every kernel a render calls, by rendering a tiny scene:
    a render started afterwards pays no compile time. Returns the reason the kernels are unavailable, or None.
    Safe to call from a background thread (numba compiles under its own lock)."""
    module, reason = load()
    if module is None:
        return reason
    module.warm()
    return None


def is_warm():
    """Whether ``warm`` has finished in this process (the status bar says "Compiling kernels" until then)."""
    module = _STATE.get("module")
    return module is not None and getattr(module, "WARM", False)
