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


SCENES = ROOT / "blend_scenes"


def load_sidecar(name):
    """blend_scenes/<name>.json as a dict."""
    import json
    with open(SCENES / f"{name}.json") as fh:
        return json.load(fh)


def open_scene(name, engine=None, name_as="kajiya"):
    """Open blend_scenes/<name>.blend with the extension registered: (bpy scene, sidecar dict). ``engine``: set the
    scene's render engine (e.g. 'KAJIYA'). The one open-a-scene helper of tests, benchmarks and reference scripts."""
    import bpy
    register(name_as)
    bpy.ops.wm.open_mainfile(filepath=str(SCENES / f"{name}.blend"))
    scene = bpy.context.scene
    if engine is not None:
        scene.render.engine = engine
    return scene, load_sidecar(name)


def export_open_scene(width=None, height=None, b_scene=None):
    """Export the open scene to the core through the add-on: (core Scene, core Camera, export seconds) at
    ``width`` x ``height``, by default the render size (resolution x percentage)."""
    import importlib
    import time
    import bpy
    export_scene = importlib.import_module(load().__name__ + ".addon.export").export_scene
    b_scene = b_scene or bpy.context.scene
    r = b_scene.render
    w = width or int(r.resolution_x * r.resolution_percentage / 100)
    h = height or int(r.resolution_y * r.resolution_percentage / 100)
    t0 = time.perf_counter()
    scene, camera, _ = export_scene(bpy.context.evaluated_depsgraph_get(), w, h)
    return scene, camera, time.perf_counter() - t0


def exit_process(code):
    """End this bpy process now with exit status ``code``, skipping the interpreter's finalisation.

    Why: once any class is registered, bpy 4.2 segfaults at interpreter exit (Blender frees the Python classes
    after the interpreter is gone; unregistering first does not help) and bpy 4.5 can deadlock there, so a script
    that succeeded would exit 139 or hang. Nothing here needs the finaliser: output files are closed by then, and
    stdio is flushed below."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
