"""Load this repository as the Kajiya extension inside a bpy process, under any package name.

Used by tools/render.py and the tests: the repository root is the extension package, so it is imported from its
folder with importlib (Blender itself would load it as bl_ext.<repo>.kajiya).
"""
import importlib.util
import os
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load(name="kajiya"):
    """Import the repository root as package ``name``; returns the module (not yet registered)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "__init__.py", submodule_search_locations=[str(ROOT)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def compat(name="kajiya"):
    """The add-on's Blender-version helpers (addon/compat.py), for scripts and tests that run on every version."""
    import importlib
    return importlib.import_module(load(name).__name__ + ".addon.compat")


def register(name="kajiya"):
    module = load(name)
    import bpy
    if not hasattr(bpy.types.Scene, "kajiya"):
        module.register()
    return module


def exit_process(code):
    """End this bpy process now with exit status ``code``, skipping the interpreter's finalisation.

    Why: once any class is registered, bpy 4.2 segfaults at interpreter exit (Blender frees the Python classes
    after the interpreter is gone; unregistering first does not help) and bpy 4.5 can deadlock there, so a script
    that succeeded would exit 139 or hang. Nothing here needs the finaliser: output files are closed by then, and
    stdio is flushed below."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
