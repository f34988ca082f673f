"""Load this repository as the Kajiya extension inside a bpy process, under any package name.

Used by tools/render.py and the tests: the repository root is the extension package, so it is imported from its
folder with importlib (Blender itself would load it as bl_ext.<repo>.kajiya).
"""
import importlib.util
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


def register(name="kajiya"):
    module = load(name)
    import bpy
    if not hasattr(bpy.types.Scene, "kajiya"):
        module.register()
    return module
