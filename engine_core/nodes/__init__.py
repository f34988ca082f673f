"""Shader programs: Blender's shader nodes evaluated per hit over arrays (the idea of Cycles' SVM, in NumPy).

At export, a material's node tree becomes expressions (expr.py) whose constant parts fold away; what is left is
compiled into a Program (program.py), run once per wave over the hits of that material (context.py gives what a
hit offers). Kernels, one module per node family, implement Cycles' semantics on (N,) and (N, 3) arrays:

    inputs.py      Geometry, Texture Coordinate, UV Map, Attribute / Color Attribute, Object Info
    textures.py    Image Texture
    hashes.py      Cycles' lookup3 and PCG hashes (shared by the procedural textures)
    noise.py       Perlin noise and its fractals (Noise Texture), White Noise
    voronoi.py     Voronoi Texture
    patterns.py    Checker, Gradient, Wave, Magic, Brick
    maths.py       Math, Vector Math, Mapping, Map Range, Clamp
    colour.py      Mix, HSV / HSL, Invert, RGB to BW, Hue/Saturation/Value, Gamma, Bright/Contrast, Color Ramp,
                   curves
    spectral.py    Blackbody, Wavelength (the CIE 1931 table)
    vectors.py     Fresnel, Layer Weight, Normal Map, Bump
    closures.py    the Principled BSDF's textured specular layer

Importing a kernel module registers its kernels (expr.kernel). Adding a node: its kernel here, its handler in
addon/export/nodes/, a test against a Cycles render of its output.
"""
from . import closures, colour, hashes, inputs, maths, noise, patterns, spectral, textures, vectors, voronoi  # noqa
from .context import HitContext
from .expr import KERNELS, Expr, apply, const, is_const
from .program import Program, compile_program

__all__ = ["Expr", "HitContext", "KERNELS", "Program", "apply", "compile_program", "const", "is_const"]
