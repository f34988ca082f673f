"""Normal and view-dependent nodes: Fresnel, Layer Weight, Normal Map, Bump (kernels: engine_core/nodes/vectors.py).

A Normal input left unlinked is the hit's shading normal (Cycles' sd->N). Normal Map in tangent space reads the
corner data "tangent:<uv map>" (MikkTSpace tangent and bitangent sign, export/attributes.py; "" is the
render-active map). Bump compiles its Height input into a sub-program of its own, which the kernel runs at the hit
and at two positions shifted in the surface's plane: the facility that stands in for Cycles' ray differentials
(every input kernel reads the shifted position and barycentrics, so UV, Generated, Object and attribute inputs
shift consistently).
"""
from ....engine_core.nodes import expr as E
from ....engine_core.nodes.program import compile_program
from . import handler


def _normal_in(compiler, ref, name="Normal"):
    """The value feeding a node's Normal input: the shading normal when unlinked."""
    sock = ref.inputs.get(name)
    if sock is None or not sock.is_linked:
        return E.apply("input.normal", width=3)
    return compiler.input(ref, name, 'VECTOR')


@handler('FRESNEL')
def fresnel(compiler, ref, out):
    return E.apply("fresnel", compiler.input(ref, "IOR", 'VALUE'), _normal_in(compiler, ref))


@handler('LAYER_WEIGHT')
def layer_weight(compiler, ref, out):
    output = "Fresnel" if out.name == "Fresnel" else "Facing"
    return E.apply("layer_weight", compiler.input(ref, "Blend", 'VALUE'), _normal_in(compiler, ref), output=output)


@handler('NORMAL_MAP')
def normal_map(compiler, ref, out):
    node = ref.node
    color = compiler.input(ref, "Color", 'RGBA')
    strength = compiler.input(ref, "Strength", 'VALUE')
    if node.space == 'TANGENT':
        name = f"tangent:{node.uv_map}"
        compiler.need(name)
        return E.apply("normal_map.tangent", color, strength, name=name, width=3)
    if node.space in {'OBJECT', 'BLENDER_OBJECT'}:
        compiler.need("instances")
    return E.apply("normal_map.space", color, strength, space=node.space, width=3)


@handler('BUMP')
def bump(compiler, ref, out):
    node = ref.node
    normal = _normal_in(compiler, ref)
    height = compiler.input(ref, "Height", 'VALUE')
    if E.is_const(height):                                # a flat height: the normal passes through
        return normal
    strength = compiler.input(ref, "Strength", 'VALUE')
    distance = compiler.input(ref, "Distance", 'VALUE')
    # Blender 4.2's Bump has no Filter Width: its Cycles differences the height over the whole footprint.
    filter_width = compiler.input(ref, "Filter Width", 'VALUE') if "Filter Width" in ref.inputs else 1.0
    return E.apply("bump", strength, distance, normal, filter_width, height=compile_program({"h": height}),
                   invert=bool(node.invert), width=3)
