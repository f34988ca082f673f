"""Procedural texture nodes: Checker, Gradient, White Noise, Noise, Voronoi, Wave, Magic, Brick (kernels:
engine_core/nodes/noise.py, voronoi.py, patterns.py). An unlinked Vector input reads Generated coordinates, as in
Blender. Every socket may be linked: Detail (the octave count of Noise, Voronoi and Wave) varies per hit as in
Cycles, the kernels looping to the largest detail among a material's hits."""
import bpy

from ....engine_core import expr as E
from . import handler

PCG_VORONOI = (5, 0, 0)     # the first Blender whose Cycles hashes Voronoi cells by PCG (4.5 still by lookup3)


def vector_input(compiler, ref):
    """The node's Vector input, or Generated coordinates when nothing is linked (Blender's default)."""
    if ref.node.inputs["Vector"].is_linked:
        return compiler.input(ref, "Vector", 'VECTOR')
    compiler.need("instances")
    return E.apply("input.generated", width=3)


def _find(ref, identifier):
    """The input socket ``identifier``, or None (an older Blender, or a socket the node's mode makes unavailable,
    which the render depsgraph's copy may not list)."""
    return next((s for s in ref.node.inputs if s.identifier == identifier), None)


def _value(compiler, ref, name, default=0.0):
    """A float input, or ``default`` when the node has no such socket."""
    if _find(ref, name) is None:
        return E.const(default, 1)
    return compiler.input_id(ref, name, 'VALUE')


@handler('TEX_CHECKER')
def checker(compiler, ref, out):
    vector = vector_input(compiler, ref)
    args = (vector, compiler.input(ref, "Color1", 'RGBA'), compiler.input(ref, "Color2", 'RGBA'),
            compiler.input(ref, "Scale", 'VALUE'))
    if out.identifier == "Fac":
        return E.apply("tex.checker", *args, output='fac')
    return E.apply("tex.checker", *args, output='color', width=3)


@handler('TEX_GRADIENT')
def gradient(compiler, ref, out):
    fac = E.apply("tex.gradient", vector_input(compiler, ref), gradient_type=ref.node.gradient_type)
    return fac if out.identifier == "Fac" else E.as_color(fac)


@handler('TEX_WHITE_NOISE')
def white_noise(compiler, ref, out):
    dims = ref.node.noise_dimensions
    vector = vector_input(compiler, ref) if dims != '1D' else E.const(0.0, 3)
    w = _value(compiler, ref, "W") if dims in {'1D', '4D'} else E.const(0.0, 1)
    if out.identifier == "Value":
        return E.apply("tex.white_noise", vector, w, dimensions=dims, output='value')
    return E.apply("tex.white_noise", vector, w, dimensions=dims, output='color', width=3)


@handler('TEX_NOISE')
def noise(compiler, ref, out):
    node = ref.node
    dims = node.noise_dimensions
    vector = vector_input(compiler, ref) if dims != '1D' else E.const(0.0, 3)
    w = _value(compiler, ref, "W") if dims in {'1D', '4D'} else E.const(0.0, 1)
    noise_type = getattr(node, "noise_type", 'FBM')
    args = (vector, w, compiler.input(ref, "Scale", 'VALUE'), _value(compiler, ref, "Detail", 2.0),
            compiler.input(ref, "Roughness", 'VALUE'),
            _value(compiler, ref, "Lacunarity", 2.0), _value(compiler, ref, "Offset"),
            _value(compiler, ref, "Gain", 1.0), _value(compiler, ref, "Distortion"))
    attrs = dict(dimensions=dims, noise_type=noise_type, normalize=bool(getattr(node, "normalize", True)))
    if out.identifier == "Fac":
        return E.apply("tex.noise", *args, output='fac', **attrs)
    return E.apply("tex.noise", *args, output='color', width=3, **attrs)


_VORONOI_OUT = {"Distance": ('distance', 1), "Color": ('color', 3), "Position": ('position', 3)}


@handler('TEX_VORONOI')
def voronoi(compiler, ref, out):
    node = ref.node
    dims, feature = node.voronoi_dimensions, node.feature
    if dims not in {'2D', '3D'} or feature not in {'F1', 'F2'} or out.identifier not in _VORONOI_OUT:
        compiler.warn(f"Voronoi Texture {dims} {feature} output '{out.identifier}' is not supported yet (2D/3D F1/F2 "
                      "Distance, Color, Position are): 0 is used")
        return E.const(0.0, 1 if out.type == 'VALUE' else 3)
    output, width = _VORONOI_OUT[out.identifier]
    args = (vector_input(compiler, ref), compiler.input(ref, "Scale", 'VALUE'), _value(compiler, ref, "Detail", 0.0),
            _value(compiler, ref, "Roughness", 0.5), _value(compiler, ref, "Lacunarity", 2.0),
            _value(compiler, ref, "Exponent", 0.5), _value(compiler, ref, "Randomness", 1.0))
    return E.apply("tex.voronoi", *args, dimensions=dims, feature=feature, metric=node.distance,
                   normalize=bool(getattr(node, "normalize", False)), output=output, width=width,
                   cell_hash='pcg' if bpy.app.version >= PCG_VORONOI else 'lookup3')


@handler('TEX_WAVE')
def wave(compiler, ref, out):
    node = ref.node
    direction = node.bands_direction if node.wave_type == 'BANDS' else node.rings_direction
    fac = E.apply("tex.wave", vector_input(compiler, ref), compiler.input(ref, "Scale", 'VALUE'),
                  _value(compiler, ref, "Detail", 2.0), _value(compiler, ref, "Distortion"),
                  _value(compiler, ref, "Detail Scale", 1.0),
                  _value(compiler, ref, "Detail Roughness", 0.5), _value(compiler, ref, "Phase Offset"),
                  wave_type=node.wave_type, direction=direction, profile=node.wave_profile)
    return fac if out.identifier == "Fac" else E.as_color(fac)


@handler('TEX_MAGIC')
def magic(compiler, ref, out):
    args = (vector_input(compiler, ref), compiler.input(ref, "Scale", 'VALUE'), _value(compiler, ref, "Distortion"))
    depth = int(ref.node.turbulence_depth)
    if out.identifier == "Fac":
        return E.apply("tex.magic", *args, depth=depth, output='fac')
    return E.apply("tex.magic", *args, depth=depth, output='color', width=3)


@handler('TEX_BRICK')
def brick(compiler, ref, out):
    node = ref.node
    args = (vector_input(compiler, ref), compiler.input(ref, "Color1", 'RGBA'), compiler.input(ref, "Color2", 'RGBA'),
            compiler.input(ref, "Mortar", 'RGBA'), compiler.input(ref, "Scale", 'VALUE'),
            compiler.input(ref, "Mortar Size", 'VALUE'), compiler.input(ref, "Mortar Smooth", 'VALUE'),
            compiler.input(ref, "Bias", 'VALUE'), compiler.input(ref, "Brick Width", 'VALUE'),
            compiler.input(ref, "Row Height", 'VALUE'))
    attrs = dict(offset_amount=float(node.offset), offset_frequency=int(node.offset_frequency),
                 squash_amount=float(node.squash), squash_frequency=int(node.squash_frequency))
    if out.identifier == "Fac":
        return E.apply("tex.brick", *args, output='fac', **attrs)
    return E.apply("tex.brick", *args, output='color', width=3, **attrs)
