"""Converter and colour nodes: Math, Vector Math, Mix, MixRGB, Map Range, Clamp, Color Ramp, RGB/Vector/Float Curves,
Separate/Combine Color (RGB, HSV, HSL) and XYZ, Invert, RGB to BW, Hue/Saturation/Value, Gamma, Bright/Contrast,
Mapping, Blackbody, Wavelength (kernels: engine_core/nodes/maths.py, colour.py, spectral.py).

Color Ramp and the curves are baked here into the tables Cycles bakes (RAMP_TABLE_SIZE + 1 = 257 entries, Blender's
own evaluation of the ramp or curve at i / 256 of its x range), so the per-hit lookup (linear between entries) is
Cycles' own approximation of the curve.
"""
import numpy as np

from ....engine_core import expr as E
from . import handler

RAMP_TABLE_SIZE = 256       # Cycles' table size for ramps and curves: entries at i / 256, i = 0..256


@handler('MATH')
def math(compiler, ref, out):
    a, b, c = (compiler.input(ref, i, 'VALUE') for i in range(3))
    node = ref.node
    return E.apply("math", a, b, c, operation=node.operation, use_clamp=bool(node.use_clamp))


@handler('MIX')
def mix(compiler, ref, out):
    node = ref.node
    kind = node.data_type
    if kind == 'RGBA':
        fac = compiler.input_id(ref, "Factor_Float", 'VALUE')
        a, b = compiler.input_id(ref, "A_Color", 'RGBA'), compiler.input_id(ref, "B_Color", 'RGBA')
        return E.apply("mix.color", fac, a, b, blend_type=node.blend_type, clamp_factor=bool(node.clamp_factor),
                       clamp_result=bool(node.clamp_result), width=3)
    if kind == 'VECTOR':
        uniform = node.factor_mode == 'UNIFORM'
        fac = (compiler.input_id(ref, "Factor_Float", 'VALUE') if uniform
               else compiler.input_id(ref, "Factor_Vector", 'VECTOR'))
        a, b = compiler.input_id(ref, "A_Vector", 'VECTOR'), compiler.input_id(ref, "B_Vector", 'VECTOR')
        return E.apply("mix.value", fac, a, b, clamp_factor=bool(node.clamp_factor), wf=1 if uniform else 3, wv=3,
                       width=3)
    if kind == 'FLOAT':
        fac = compiler.input_id(ref, "Factor_Float", 'VALUE')
        a, b = compiler.input_id(ref, "A_Float", 'VALUE'), compiler.input_id(ref, "B_Float", 'VALUE')
        return E.apply("mix.value", fac, a, b, clamp_factor=bool(node.clamp_factor), wf=1, wv=1)
    compiler.warn(f"Mix node of type {kind} is not supported: its A input is used")
    return None


@handler('MIX_RGB')
def mix_rgb(compiler, ref, out):
    node = ref.node
    fac = compiler.input_id(ref, "Fac", 'VALUE')
    a, b = compiler.input_id(ref, "Color1", 'RGBA'), compiler.input_id(ref, "Color2", 'RGBA')
    return E.apply("mix.color", fac, a, b, blend_type=node.blend_type, clamp_factor=True,
                   clamp_result=bool(node.use_clamp), width=3)


@handler('SEPARATE_COLOR', 'SEPRGB', 'SEPXYZ')
def separate(compiler, ref, out):
    node = ref.node
    value = compiler.input(ref, 0, 'VECTOR' if node.type == 'SEPXYZ' else 'RGBA')
    mode = getattr(node, "mode", 'RGB')
    if mode in {'HSV', 'HSL'}:
        value = E.apply("separate_hsv" if mode == 'HSV' else "separate_hsl", value, width=3)
    index = [o.identifier for o in node.outputs].index(out.identifier)
    return E.channel(value, index)


@handler('COMBINE_COLOR', 'COMBRGB', 'COMBXYZ')
def combine(compiler, ref, out):
    node = ref.node
    value = E.combine(*(compiler.input(ref, i, 'VALUE') for i in range(3)))
    mode = getattr(node, "mode", 'RGB')
    if mode in {'HSV', 'HSL'}:
        value = E.apply("combine_hsv" if mode == 'HSV' else "combine_hsl", value, width=3)
    return value


@handler('INVERT')
def invert(compiler, ref, out):
    return E.apply("invert", compiler.input_id(ref, "Fac", 'VALUE'), compiler.input_id(ref, "Color", 'RGBA'), width=3)


@handler('RGBTOBW')
def rgb_to_bw(compiler, ref, out):
    return E.apply("rgb_to_bw", compiler.input(ref, "Color", 'RGBA'))


@handler('MAPPING')
def mapping(compiler, ref, out):
    node = ref.node
    vector_type = node.vector_type
    location = (compiler.input(ref, "Location", 'VECTOR') if vector_type in {'POINT', 'TEXTURE'}
                else E.const(0.0, 3))
    return E.apply("mapping", compiler.input(ref, "Vector", 'VECTOR'), location,
                   compiler.input(ref, "Rotation", 'VECTOR'), compiler.input(ref, "Scale", 'VECTOR'),
                   vector_type=vector_type, width=3)


@handler('VECT_MATH')
def vector_math(compiler, ref, out):
    node = ref.node
    a, b, c = (compiler.input(ref, i, 'VECTOR') for i in range(3))
    if out.identifier == "Value":
        return E.apply("vector_math.value", a, b, operation=node.operation)
    scale = compiler.input_id(ref, "Scale", 'VALUE')
    return E.apply("vector_math", a, b, c, scale, operation=node.operation, width=3)


_MAP_RANGE_FLOAT = ("Value", "From Min", "From Max", "To Min", "To Max", "Steps")
_MAP_RANGE_VECTOR = ("Vector", "From_Min_FLOAT3", "From_Max_FLOAT3", "To_Min_FLOAT3", "To_Max_FLOAT3", "Steps_FLOAT3")


@handler('MAP_RANGE')
def map_range(compiler, ref, out):
    node = ref.node
    if node.data_type == 'FLOAT_VECTOR':
        args = [compiler.input_id(ref, i, 'VECTOR') for i in _MAP_RANGE_VECTOR]
        width = 3
    else:
        args = [compiler.input_id(ref, i, 'VALUE') for i in _MAP_RANGE_FLOAT]
        width = 1
    return E.apply("map_range", *args, interpolation=node.interpolation_type, clamp=bool(node.clamp), width=width)


@handler('CLAMP')
def clamp(compiler, ref, out):
    args = [compiler.input_id(ref, i, 'VALUE') for i in ("Value", "Min", "Max")]
    return E.apply("clamp", *args, clamp_type=ref.node.clamp_type)


@handler('VALTORGB')
def color_ramp(compiler, ref, out):
    ramp = ref.node.color_ramp
    table = np.array([tuple(ramp.evaluate(i / RAMP_TABLE_SIZE)) for i in range(RAMP_TABLE_SIZE + 1)], np.float64)
    rgba = E.apply("color_ramp", compiler.input_id(ref, "Fac", 'VALUE'), table=table,
                   interpolate=ramp.interpolation != 'CONSTANT', width=4)
    return E.channel(rgba, 3) if out.identifier == "Alpha" else E.rgb_of(rgba)


def _curve_range(curves):
    """Cycles' x range of a curve mapping's table: the smallest first and the largest last point of ``curves``."""
    points = [c.points for c in curves if len(c.points)]
    if not points:
        return 0.0, 1.0
    lo, hi = min(p[0].location[0] for p in points), max(p[-1].location[0] for p in points)
    return (lo, hi) if hi > lo else (0.0, 1.0)


def _curve_table(mapping, channels, combined=None):
    """(257, len(channels)) samples of the curves over their x range (the combined curve applied first), and the
    range, as Cycles bakes them."""
    mapping.initialize()
    mapping.update()
    lo, hi = _curve_range(list(channels) + ([combined] if combined is not None else []))
    xs = lo + np.arange(RAMP_TABLE_SIZE + 1) / RAMP_TABLE_SIZE * (hi - lo)
    table = np.empty((RAMP_TABLE_SIZE + 1, len(channels)))
    for i, x in enumerate(xs):
        x_in = mapping.evaluate(combined, float(x)) if combined is not None else float(x)
        for j, curve in enumerate(channels):
            table[i, j] = mapping.evaluate(curve, x_in)
    return table, lo, hi


@handler('CURVE_RGB', 'CURVE_VEC')
def curves(compiler, ref, out):
    node = ref.node
    mapping = node.mapping
    if node.type == 'CURVE_RGB':
        table, lo, hi = _curve_table(mapping, mapping.curves[:3], combined=mapping.curves[3])
        value = compiler.input_id(ref, "Color", 'RGBA')
    else:
        table, lo, hi = _curve_table(mapping, mapping.curves[:3])
        value = compiler.input_id(ref, "Vector", 'VECTOR')
    return E.apply("curves.rgb", compiler.input_id(ref, "Fac", 'VALUE'), value, table=table, min_x=lo, max_x=hi,
                   extrapolate=mapping.extend == 'EXTRAPOLATED', width=3)


@handler('CURVE_FLOAT')
def float_curve(compiler, ref, out):
    mapping = ref.node.mapping
    table, lo, hi = _curve_table(mapping, mapping.curves[:1])
    return E.apply("curves.float", compiler.input_id(ref, "Factor", 'VALUE'), compiler.input_id(ref, "Value", 'VALUE'),
                   table=table[:, 0], min_x=lo, max_x=hi, extrapolate=mapping.extend == 'EXTRAPOLATED')


@handler('HUE_SAT')
def hue_saturation(compiler, ref, out):
    args = [compiler.input_id(ref, i, 'VALUE') for i in ("Hue", "Saturation", "Value", "Fac")]
    return E.apply("hue_sat", *args, compiler.input_id(ref, "Color", 'RGBA'), width=3)


@handler('GAMMA')
def gamma(compiler, ref, out):
    return E.apply("gamma", compiler.input_id(ref, "Color", 'RGBA'), compiler.input_id(ref, "Gamma", 'VALUE'),
                   width=3)


@handler('BRIGHTCONTRAST')
def bright_contrast(compiler, ref, out):
    return E.apply("bright_contrast", compiler.input_id(ref, "Color", 'RGBA'),
                   compiler.input_id(ref, "Bright", 'VALUE'), compiler.input_id(ref, "Contrast", 'VALUE'), width=3)


@handler('BLACKBODY')
def blackbody(compiler, ref, out):
    return E.apply("blackbody", compiler.input_id(ref, "Temperature", 'VALUE'), width=3)


@handler('WAVELENGTH')
def wavelength(compiler, ref, out):
    return E.apply("wavelength", compiler.input_id(ref, "Wavelength", 'VALUE'), width=3)
