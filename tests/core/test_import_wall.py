"""The wall: engine_core never imports bpy, mathutils, bl_* or the add-on, and never climbs out of its package."""
import ast
import pathlib

CORE = pathlib.Path(__file__).resolve().parents[2] / "engine_core"
FORBIDDEN = ("bpy", "mathutils", "bl_", "addon", "gpu", "bmesh")


def violations(source, depth):
    """Forbidden imports in ``source`` of a module ``depth`` packages below engine_core's root (0 = top level)."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            bad += [a.name for a in node.names if a.name.split(".")[0].startswith(FORBIDDEN)]
        elif isinstance(node, ast.ImportFrom):
            if node.level > depth + 1:                       # relative import reaching above engine_core
                bad.append("." * node.level + (node.module or ""))
            elif node.level == 0 and (node.module or "").split(".")[0].startswith(FORBIDDEN):
                bad.append(node.module)
        elif isinstance(node, ast.Call) and getattr(node.func, "id", "") == "__import__":
            bad.append("__import__(...)")
    return bad


def test_engine_core_imports_no_blender_module():
    files = sorted(CORE.rglob("*.py"))
    assert len(files) > 10
    found = {}
    for f in files:
        depth = len(f.relative_to(CORE).parts) - 1
        if f.name == "__init__.py":
            depth -= 0
        bad = violations(f.read_text(), depth)
        if bad:
            found[str(f.relative_to(CORE))] = bad
    assert not found, f"engine_core must stay Blender-free: {found}"


def test_checker_catches_each_kind_of_violation():
    # negative controls: the checker must flag every way of reaching Blender
    assert violations("import bpy", 0) == ["bpy"]
    assert violations("from mathutils import Vector", 0) == ["mathutils"]
    assert violations("import bl_math", 0) == ["bl_math"]
    assert violations("from ..addon import engine", 0) == ["..addon"]
    assert violations("from ...addon import engine", 1) == ["...addon"]
    assert violations("m = __import__('bpy')", 0) == ["__import__(...)"]
    assert violations("from ..vec import dot", 1) == []
    assert violations("import numpy as np", 0) == []


# The add-on's side of the wall: addon/ reaches the core only through engine_core's public names (its __all__), so
# the core's modules may move without touching the add-on (issue 13).
ROOT = CORE.parent
ADDON = ROOT / "addon"


def public_names():
    """engine_core.__all__, read from the source (no import of the core needed)."""
    for node in ast.parse((CORE / "__init__.py").read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in node.targets):
            return frozenset(ast.literal_eval(node.value))
    raise AssertionError("engine_core/__init__.py defines no __all__")


def deep_core_imports(source, depth, public):
    """Imports in ``source`` of an add-on module ``depth`` packages below the repository root (addon/x.py = 1) that
    reach the core other than by a public name: a submodule, a name outside ``public``, or an absolute import (the
    add-on is loaded as bl_ext.<repo>.kajiya: only relative imports find the core)."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            bad += [a.name for a in node.names if "engine_core" in a.name.split(".")]
        elif isinstance(node, ast.ImportFrom):
            module = (node.module or "").split(".")
            spelled = "." * node.level + (node.module or "")
            if node.level == 0 and "engine_core" in module:
                bad.append(spelled)
            elif node.level == depth + 1 and module[0] == "engine_core":     # the repository's root package
                if len(module) > 1:
                    bad.append(spelled)
                else:
                    bad += [f"{spelled}.{a.name}" for a in node.names if a.name not in public]
            elif node.level == depth + 1 and any(a.name == "engine_core" for a in node.names):
                bad.append(spelled + " import engine_core")                 # the package itself: names unchecked
        elif isinstance(node, ast.Call) and any(isinstance(a, ast.Constant) and "engine_core" in str(a.value)
                                                for a in node.args):
            bad.append("import by name")          # __import__ / importlib.import_module("...engine_core...")
    return bad


def test_addon_imports_only_public_core_names():
    public = public_names()
    files = sorted(ADDON.rglob("*.py"))
    assert len(files) > 10
    found = {}
    for f in files:
        bad = deep_core_imports(f.read_text(), len(f.relative_to(ROOT).parts) - 1, public)
        if bad:
            found[str(f.relative_to(ROOT))] = bad
    assert not found, f"addon/ must import only engine_core's public names (engine_core/__init__.py): {found}"


def test_public_names_exist():
    import engine_core
    assert sorted(engine_core.__all__) == sorted(public_names())
    missing = [n for n in engine_core.__all__ if not hasattr(engine_core, n)]
    assert not missing, missing


def test_addon_checker_catches_each_deep_import():
    # negative controls: every way past the public names is flagged; the public ones are not
    public = frozenset({"Scene", "expr"})
    assert deep_core_imports("from ...engine_core.lights.light_set import LightSet", 2, public) == \
        ["...engine_core.lights.light_set"]
    assert deep_core_imports("from ....engine_core.nodes import expr as E", 3, public) == ["....engine_core.nodes"]
    assert deep_core_imports("from ..engine_core import Scene, lights", 1, public) == ["..engine_core.lights"]
    assert deep_core_imports("import engine_core.lights", 1, public) == ["engine_core.lights"]
    assert deep_core_imports("from engine_core import Scene", 1, public) == ["engine_core"]
    assert deep_core_imports("from .. import engine_core", 1, public) == [".. import engine_core"]
    assert deep_core_imports("import importlib\nimportlib.import_module('..engine_core.lights', 'x')", 1,
                             public) == ["import by name"]
    assert deep_core_imports("from ...engine_core import Scene, expr as E", 2, public) == []
    assert deep_core_imports("from ..passes import enabled_passes\nfrom . import compat", 1, public) == []
