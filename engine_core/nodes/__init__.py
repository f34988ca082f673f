"""Shader programs: Blender's shader nodes evaluated per hit over arrays (the idea of Cycles' SVM, in NumPy).

At export, a material's node tree becomes expressions (expr.py) whose constant parts fold away; what is left is
compiled into a Program (program.py), run once per wave over the hits of that material (context.py gives what a
hit offers). Kernels, one module per node family, implement Cycles' semantics on (N,) and (N, 3) arrays:

    inputs.py      Geometry, Texture Coordinate, UV Map, Attribute / Color Attribute, Object Info
    textures.py    Image Texture
    converters.py  Math, Vector Math, Mix, Map Range, Clamp, Color Ramp, curves, colour conversions

Adding a node: its kernel here, its handler in addon/export/nodes/, a test against a Cycles render of its output.
"""
from . import closures, converters, inputs, procedural, textures, vectors  # noqa: F401  (register the kernels)
from .context import HitContext
from .expr import KERNELS, Expr, apply, const, is_const
from .program import Program, compile_program

__all__ = ["Expr", "HitContext", "KERNELS", "Program", "apply", "compile_program", "const", "is_const"]
