"""Converter nodes: Math, Mix, MixRGB, Separate/Combine Color and XYZ, Invert, RGB to BW, Mapping."""
from ....engine_core.nodes import expr as E
from . import handler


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
    fac = compiler.input(ref, "Fac", 'VALUE')
    a, b = compiler.input(ref, "Color1", 'RGBA'), compiler.input(ref, "Color2", 'RGBA')
    return E.apply("mix.color", fac, a, b, blend_type=node.blend_type, clamp_factor=True,
                   clamp_result=bool(node.use_clamp), width=3)


@handler('SEPARATE_COLOR', 'SEPRGB', 'SEPXYZ')
def separate(compiler, ref, out):
    node = ref.node
    value = compiler.input(ref, 0, 'VECTOR' if node.type == 'SEPXYZ' else 'RGBA')
    mode = getattr(node, "mode", 'RGB')
    if mode == 'HSV':
        value = E.apply("separate_hsv", value, width=3)
    elif mode == 'HSL':
        compiler.warn("Separate Color in HSL mode is not supported yet: HSV is used")
        value = E.apply("separate_hsv", value, width=3)
    index = [o.identifier for o in node.outputs].index(out.identifier)
    return E.channel(value, index)


@handler('COMBINE_COLOR', 'COMBRGB', 'COMBXYZ')
def combine(compiler, ref, out):
    node = ref.node
    value = E.combine(*(compiler.input(ref, i, 'VALUE') for i in range(3)))
    mode = getattr(node, "mode", 'RGB')
    if mode in {'HSV', 'HSL'}:
        if mode == 'HSL':
            compiler.warn("Combine Color in HSL mode is not supported yet: HSV is used")
        value = E.apply("combine_hsv", value, width=3)
    return value


@handler('INVERT')
def invert(compiler, ref, out):
    return E.apply("invert", compiler.input(ref, "Fac", 'VALUE'), compiler.input(ref, "Color", 'RGBA'), width=3)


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
