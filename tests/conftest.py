"""Shared fixtures. Core tests use plain NumPy scenes; add-on tests run through the bpy module in this process
(one bpy per process), with the repository loaded as the extension by tools/addon_loader.py."""
import os
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]


def _kernel_cache_dir():
    """.venv/numba-cache/<Python, numpy, numba, llvmlite>: the compiled kernels depend on nothing else, so the
    Blender lines whose locks pin the same four (4.2, 4.5 and 5.0; 5.2 and 5.3) share one cache and compile once.
    Numba's index also checks its own version, each kernel's source and the CPU, and misses when they differ."""
    from importlib import metadata
    key = [f"py{sys.version_info[0]}.{sys.version_info[1]}"]
    for name in ("numpy", "numba", "llvmlite"):
        try:
            key.append(f"{name}{metadata.version(name)}")
        except metadata.PackageNotFoundError:
            key.append(f"no-{name}")
    return str(REPO / ".venv" / "numba-cache" / "-".join(key))


# The cache is shared by every test process and its subprocesses (they inherit the variable), and set before
# anything imports numba, which reads it once. A value already set wins.
os.environ.setdefault("NUMBA_CACHE_DIR", _kernel_cache_dir())

import numpy as np  # noqa: E402
import pytest
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "tests" / "core"))
sys.path.insert(0, str(REPO / "tests" / "addon"))              # nodes_rig, the flat-lit shader-node rig


@pytest.fixture(scope="session")
def kajiya():
    """The extension, imported from this repository and registered in this process's bpy."""
    import addon_loader
    return addon_loader.register("kajiya")


@pytest.fixture
def open_scene(kajiya):
    """Open blend_scenes/<name>.blend; returns (bpy scene, sidecar dict)."""
    import bpy

    import addon_loader
    return addon_loader.open_scene


# --- Exit ---------------------------------------------------------------------------------------------------------
# bpy 4.2 segfaults at interpreter exit once a class is registered (Blender frees the Python classes after the
# interpreter is finalised) and bpy 4.5 deadlocked there after the full suite: a passing run would exit 139 or hang.
# So once pytest has finished everything it does (summary printed, cache written), a process that imported bpy
# leaves with pytest's own exit status through os._exit, skipping only the interpreter's finalisation.
_exit_status = None


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    global _exit_status
    _exit_status = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if "bpy" in sys.modules and _exit_status is not None:
        import addon_loader
        addon_loader.exit_process(_exit_status)


# --- Backends -----------------------------------------------------------------------------------------------------
# The backends the fixtures below run a test on: both, unless $KAJIYA_TEST_BACKENDS names fewer. `./kajiya test
# --blender all` runs the add-on's tests on COMPILED alone on a line whose core is the same as an earlier line's
# (the same Python and packages but bpy): there the backends would only replay that line's core bits.
BACKENDS = [b for b in os.environ.get("KAJIYA_TEST_BACKENDS", "NUMPY,COMPILED").replace(" ", "").split(",") if b]
if not BACKENDS or set(BACKENDS) - {"NUMPY", "COMPILED"}:
    raise pytest.UsageError(f"KAJIYA_TEST_BACKENDS: NUMPY, COMPILED or both, comma-separated, not {BACKENDS}")


@pytest.fixture(params=BACKENDS)
def backend(request, monkeypatch):
    """Run a test on each of BACKENDS (both by default): the NumPy core and the compiled kernels
    (engine_core/kernels/), through $KAJIYA_BACKEND, which every RenderSettings(backend="AUTO") and the add-on's AUTO
    follow. A COMPILED run whose renders all fell back to NumPy (a scene feature the kernels do not model) fails: it
    would test nothing new.
    Renders that ask for NUMPY themselves (negative controls that patch the NumPy core) are not fallbacks."""
    if request.param == "COMPILED":
        pytest.importorskip("numba")
    monkeypatch.setenv("KAJIYA_BACKEND", request.param)
    before = _renders()
    yield request.param
    _check_backend_ran(request.param, before)


def _renders():
    """Renders per backend so far, over every copy of the core in this process (engine_core for the core tests,
    kajiya.engine_core for the add-on's)."""
    import engine_core.kernels  # noqa: F401  (the core tests' copy, so that one is always counted)
    total = {"NUMPY": 0, "COMPILED": 0, "NUMPY chosen": 0}
    for name, module in list(sys.modules.items()):
        if name.endswith("engine_core.kernels") and hasattr(module, "RENDERS"):
            for k in total:
                total[k] += module.RENDERS[k]
    return total


@pytest.fixture(scope="module", params=BACKENDS)
def backend_module(request):
    """``backend`` for a module whose renders are module-scoped fixtures: its tests run once per backend, the
    fixtures rendered anew for each (they take this fixture, so they render after it has set the backend)."""
    if request.param == "COMPILED":
        pytest.importorskip("numba")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("KAJIYA_BACKEND", request.param)
        before = _renders()
        yield request.param
    _check_backend_ran(request.param, before)


def _check_backend_ran(backend, before):
    """Fail a COMPILED run whose renders since ``before`` (_renders) all fell back to the NumPy core."""
    after = _renders()
    ran = {k: after[k] - before[k] for k in after}
    if backend == "COMPILED" and ran["NUMPY"] and not ran["COMPILED"]:
        pytest.fail(f"the COMPILED run rendered on the NumPy core only ({ran['NUMPY']} renders)")


@pytest.fixture(scope="session")
def warm_kernels(kajiya):
    """The add-on's compiled kernels compiled (or loaded) in this process before a test starts renders in
    subprocesses: they share this process's cache folder ($NUMBA_CACHE_DIR), so none of them pays a cold compile
    inside its own time limit."""
    import importlib
    importlib.import_module(kajiya.__name__ + ".engine_core.kernels").warm()
