"""Shared fixtures. Core tests use plain NumPy scenes; add-on tests run through the bpy module in this process
(one bpy per process), with the repository loaded as the extension by tools/addon_loader.py."""
import pathlib
import sys

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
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
