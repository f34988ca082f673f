"""Normal and view-dependent nodes: Fresnel, Layer Weight, Normal Map, Bump, Displacement, Vector Displacement
(kernels: engine_core/nodes/vectors.py; the displacement nodes are built from the vector-math kernels).

A Normal input left unlinked is the hit's shading normal (Cycles' sd->N). Normal Map in tangent space reads the
corner data "tangent:<uv map>" (MikkTSpace tangent and bitangent sign, export/attributes.py; "" is the
render-active map). Bump compiles its Height input into a sub-program of its own, which the kernel runs at the hit
and at two positions shifted in the surface's plane: the facility that stands in for Cycles' ray differentials
(every input kernel reads the shifted position and barycentrics, so UV, Generated, Object and attribute inputs
shift consistently).

Displacement and Vector Displacement give Cycles' displacement vector (world space, meters; Vector Displacement
only where it feeds the Material Output, vector_displacement); the material's Output turns it into a bump of the
shading normal (materials.py, displacement_bump below). ``compiler.surface_normal``, when a material sets it, is
that bumped normal: what an unlinked Normal input reads (Cycles' sd->N, which the bump from displacement
overwrites before the surface shader runs).
"""
from ....engine_core import compile_program, expr as E
from . import handler


def _normal_in(compiler, ref, name="Normal"):
    """The value feeding a node's Normal input: the shading normal when unlinked."""
    sock = ref.inputs.get(name)
    if sock is None or not sock.is_linked:
        surface = getattr(compiler, "surface_normal", None)
        return E.apply("input.normal", width=3) if surface is None else surface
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


# -- Displacement ---------------------------------------------------------------------------------------------------

def _vm(operation, a, b=(0.0, 0.0, 0.0)):
    return E.apply("vector_math", a, b, (0.0, 0.0, 0.0), 1.0, operation=operation, width=3)


def _dot(a, b):
    return E.apply("vector_math.value", a, b, operation='DOT_PRODUCT')


def _combo(vectors, v):
    """v_x vectors[0] + v_y vectors[1] + v_z vectors[2]."""
    terms = [E.mul(vectors[i], E.channel(v, i)) for i in range(3)]
    return E.add(E.add(terms[0], terms[1]), terms[2])


class _ObjectSpace:
    """Direction and normal transforms of the hit's instance, from object_from_world's linear part L (columns a, b,
    c; Object Info's per-instance field read whole and split by the channel kernel, since the core has no
    transform kernel yet): L v = a v_x + b v_y + c v_z; world_from_object M = L^-1 has the rows
    (b x c, c x a, a x b) / det L, so M u = (b x c . u, c x a . u, a x b . u) / det and
    M^T v = (v_x b x c + v_y c x a + v_z a x b) / det (the normal transform of Cycles'
    object_inverse_normal_transform). A zero scale (det 0) gives 0 offsets."""

    def __init__(self, compiler):
        compiler.need("instances")
        m = E.apply("input.object_info", field="object_from_world", width=3)          # (N, 3, 4)
        self.columns = tuple(E.apply("channel", m, index=i, width=3) for i in range(3))
        a, b, c = self.columns
        self.cofactors = (_vm('CROSS_PRODUCT', b, c), _vm('CROSS_PRODUCT', c, a), _vm('CROSS_PRODUCT', a, b))
        det = _dot(a, self.cofactors[0])
        self.inv_det = E.apply("math", 1.0, det, 0.0, operation='DIVIDE', use_clamp=False)

    def to_object(self, v):
        """A world direction in object space: L v."""
        return _combo(self.columns, v)

    def to_world(self, u):
        """An object direction in world space: M u."""
        return E.mul(E.combine(*(_dot(r, u) for r in self.cofactors)), self.inv_det)

    def normal_to_object(self, n):
        """A world normal in object space, unit: normalize(M^T n) (0 for a zero normal)."""
        return _vm('NORMALIZE', E.mul(_combo(self.cofactors, n), self.inv_det))


def _object_space(compiler):
    key = ("object_space",)                     # one set of transform steps per material
    if key not in compiler.memo:
        compiler.memo[key] = _ObjectSpace(compiler)
    return compiler.memo[key]


@handler('DISPLACEMENT')
def displacement(compiler, ref, out):
    """Displacement node (Cycles' svm_node_displacement): (Height - Midlevel) Scale along Normal (the shading
    normal when unlinked) in world space; in object space along the normal taken to object space
    (normalize(M^T n)) and the offset brought back by M, so the object's scale scales it. (N, 3) meters, world."""
    amount = E.mul(E.sub(compiler.input(ref, "Height", 'VALUE'), compiler.input(ref, "Midlevel", 'VALUE')),
                   compiler.input(ref, "Scale", 'VALUE'))
    sock = ref.inputs["Normal"]
    normal = compiler.input(ref, "Normal", 'VECTOR') if sock.is_linked else E.apply("input.normal", width=3)
    if ref.node.space == 'WORLD':
        return E.mul(normal, amount)
    space = _object_space(compiler)
    return space.to_world(E.mul(space.normal_to_object(normal), amount))


def vector_displacement(compiler, ref):
    """Vector Displacement node feeding the Material Output's Displacement (materials.py calls it there only: it is
    not a registered handler, so the node anywhere else stays unsupported and warned, as its offset is no value
    another node takes). Cycles' svm_node_vector_displacement: d = (Vector - Midlevel) Scale, in world
    space as is; in object space brought to world by M; in tangent space d_x T + d_y n + d_z B in object space
    (n = normalize(M^T N), T the render-active UV map's MikkTSpace tangent (unit, object space), B = sign
    normalize(n x T)), then by M. (N, 3) meters, world."""
    vector = compiler.input(ref, "Vector", 'VECTOR')
    d = E.mul(E.sub(vector, compiler.input(ref, "Midlevel", 'VALUE')), compiler.input(ref, "Scale", 'VALUE'))
    space = ref.node.space
    if space == 'WORLD':
        return d
    frame = _object_space(compiler)
    if space == 'TANGENT':
        compiler.need("tangent:")
        # the mesh export's tangents are world space, renormalised, their sign times sign(det): undone here
        world_tangent = E.apply("input.attribute", name="tangent:", channels=3, width=3)
        tangent = _vm('NORMALIZE', frame.to_object(world_tangent))
        n = frame.normal_to_object(E.apply("input.normal", width=3))
        handedness = E.apply("math", frame.inv_det, 0.0, 0.0, operation='SIGN', use_clamp=False)
        sign = E.mul(E.apply("input.attribute_alpha", name="tangent:"), handedness)
        bitangent = E.mul(_vm('NORMALIZE', _vm('CROSS_PRODUCT', n, tangent)), sign)
        d = _combo((tangent, n, bitangent), d)
    return frame.to_world(d)


def displacement_bump(compiler, vector, filter_width):
    """Cycles' bump from displacement (ShaderGraph::bump_from_displacement): a Bump node of Strength 1, Distance 1
    and the default Filter Width (0.1; Blender 4.2 has none: 1, the whole footprint) whose height is the
    displacement ``vector`` (meters, world) projected on the shading normal, evaluated at the hit and at the two
    shifted positions (the normal stays the hit's in all three, as in Cycles' copies of the subgraph). (N, 3) unit
    world-space normal, or None for a constant displacement (no bump)."""
    if E.is_const(vector):
        return None
    height = _dot(vector, E.apply("input.normal", width=3))
    return E.apply("bump", 1.0, 1.0, E.apply("input.normal", width=3), filter_width,
                   height=compile_program({"h": height}), invert=False, width=3)
