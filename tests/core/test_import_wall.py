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
