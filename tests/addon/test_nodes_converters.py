"""Converter and colour nodes against Cycles: each node's output drives an Emission shader (strength 1) on a grid
of unit planes under an orthographic camera (nodes_rig), one node setting per plane, inputs swept over the plane
by its UV; the Cycles render of the same bpy is the independent reference.

Per-pixel rule: |Kajiya - Cycles| <= 1 % of the value + 2e-3 + 0.3 x the largest difference to a neighbouring
pixel of the Cycles tile. At 128 spp the box filter's footprint noise of the difference of the two renders is about
0.036 x that neighbour difference on a gradient and below 0.0625 x the jump on a discontinuity (binomial
coverage), so 0.3 is ~5 sigma; a wrong node semantic moves whole regions by far more (negative controls below).
Kajiya's emission clamps negative colours at 0 per sample, Cycles' does not, so a signed output is shown twice,
as max(v, 0) and max(-v, 0), clamped in the node graph (per sample in both renderers). Inputs avoid the poles of
1/x-like operations (a pixel straddling one has unbounded variance); their safe values at the poles are checked
analytically in tests/core/test_node_converters.py.
"""
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import nodes_rig  # noqa: E402

pytestmark = pytest.mark.bpy

TILE = 24          # pixels per plane side
SPP = 128
DEBUG = __import__("os").environ.get("KAJIYA_NODES_DEBUG")       # a path: failing grids are saved there (.npy)


# --- the grid rig --------------------------------------------------------------------------------------------------

def sock(node, key):
    """A node's input by identifier (names differ between Blender versions), or by index."""
    if isinstance(key, int):
        return node.inputs[key]
    return next(s for s in node.inputs if s.identifier == key)


def out_sock(node, key):
    if isinstance(key, int):
        return node.outputs[key]
    return next(s for s in node.outputs if s.identifier == key)


class Tree:
    """Builds one plane's node graph; ``x``, ``y`` are the plane's UV coordinates (float sockets)."""

    def __init__(self, tree):
        self.tree = tree
        coords = self.node("ShaderNodeTexCoord")
        sep = self.node("ShaderNodeSeparateXYZ")
        tree.links.new(coords.outputs["UV"], sep.inputs[0])
        self.x, self.y = sep.outputs[0], sep.outputs[1]

    def node(self, idname, inputs=None, **props):
        """A new node with ``props`` set and ``inputs`` ({identifier or index: socket or constant}) fed."""
        n = self.tree.nodes.new(idname)
        for key, value in props.items():
            setattr(n, key, value)
        for key, value in (inputs or {}).items():
            s = sock(n, key)
            if isinstance(value, bpy.types.NodeSocket):
                self.tree.links.new(value, s)
            elif s.type == 'RGBA' and len(value) == 3:
                s.default_value = (*value, 1.0)
            else:
                s.default_value = value
        return n

    def math(self, operation, a, b=0.0, c=0.0, **props):
        return self.node("ShaderNodeMath", {0: a, 1: b, 2: c}, operation=operation, **props).outputs[0]

    def lin(self, s, lo, hi):
        """lo + s (hi - lo)."""
        return self.math('MULTIPLY_ADD', s, hi - lo, lo)

    def vec(self, x, y, z):
        return self.node("ShaderNodeCombineXYZ", {0: x, 1: y, 2: z}).outputs[0]

    def color(self, r, g, b):
        n = self.node("ShaderNodeCombineColor", {0: r, 1: g, 2: b})
        return n.outputs[0]


def render_grid(builders, tmp_path, spp=SPP, tile=TILE):
    """One unit plane per builder (function(Tree) -> the socket shown); returns [(kajiya tile, cycles tile)]."""
    n = len(builders)
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    sc, plane = nodes_rig.scene()
    sc.render.resolution_x, sc.render.resolution_y = cols * tile, rows * tile
    cam = sc.camera
    cam.data.ortho_scale = max(cols, rows)
    cam.location = (cols / 2.0, rows / 2.0, 2.0)
    planes = [plane]
    for i in range(1, n):
        bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.5, 0.5, 0.0))
        planes.append(bpy.context.active_object)
    for i, (obj, build) in enumerate(zip(planes, builders)):
        obj.location = (i % cols + 0.5, i // cols + 0.5, 0.0)
        obj.data = obj.data.copy()
        tree, emission = nodes_rig.emission_material(obj, name=f"tile{i}")
        shown = build(Tree(tree))
        tree.links.new(shown, emission.inputs["Color"])
    kajiya, cycles = nodes_rig.render_both(sc, tmp_path, samples=spp)
    h = rows * tile
    tiles = []
    for i in range(n):
        c, r = i % cols, i // cols
        top = h - (r + 1) * tile
        # the outermost ring of pixels is left out: Cycles' box filter lets a few samples of a corner pixel land
        # on the neighbouring plane (measured: 4 of 128 at one corner)
        window = (slice(top + 1, top + tile - 1), slice(c * tile + 1, (c + 1) * tile - 1))
        tiles.append((kajiya[window], cycles[window]))
    return tiles


def tolerance(reference):
    """Per-pixel allowance (see the module docstring): 1 % + 2e-3 + 0.3 x the largest neighbour difference."""
    pad = np.pad(reference, ((1, 1), (1, 1), (0, 0)), mode="edge")
    h, w = reference.shape[:2]
    step = np.zeros_like(reference)
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):
        step = np.maximum(step, np.abs(pad[dy:dy + h, dx:dx + w] - reference))
    return 0.01 * np.abs(reference) + 2e-3 + 0.3 * step


def compare(kajiya, cycles):
    """(fraction of pixel channels within tolerance, max |difference|, mean |difference|)."""
    diff = np.abs(kajiya - cycles)
    return float(np.mean(diff <= tolerance(cycles))), float(diff.max()), float(diff.mean())


def check(tiles, labels, controls=None):
    """Every tile agrees with Cycles; each negative control {i: j} (tile i a deliberately wrong setting of tile j)
    must fail when Kajiya's tile i is compared with Cycles' tile j. Prints the measured agreement."""
    bad = []
    for (k, c), label in zip(tiles, labels):
        ok, dmax, dmean = compare(k, c)
        print(f"{label:34s} pass {ok:.4f}  max {dmax:.2e}  mean {dmean:.2e}  (range {c.min():.3g}..{c.max():.3g})")
        if ok < 1.0:
            bad.append(f"{label}: {ok:.4f} of pixels within tolerance, max |diff| {dmax:.3g}")
    for i, j in (controls or {}).items():
        ok, dmax, _ = compare(tiles[i][0], tiles[j][1])
        print(f"control {labels[i]} vs {labels[j]}: pass {ok:.4f} max {dmax:.2e}")
        if ok > 0.9:
            bad.append(f"negative control: {labels[i]} passed as {labels[j]} ({ok:.3f})")
    if bad and DEBUG:
        np.save(DEBUG, np.array([np.stack(t) for t in tiles]))
    assert not bad, "\n".join(bad)


def signed(build):
    """Two builders showing max(v, 0) and max(-v, 0) of a float or vector builder."""
    def part(sign):
        def show(t):
            v = build(t)
            if v.type == 'VALUE':
                return t.math('MAXIMUM', t.math('MULTIPLY', v, sign), 0.0)
            v = t.node("ShaderNodeVectorMath", {0: v, "Scale": sign}, operation='SCALE').outputs[0]
            return t.node("ShaderNodeVectorMath", {0: v, 1: (0.0, 0.0, 0.0)}, operation='MAXIMUM').outputs[0]
        return show
    return [part(1.0), part(-1.0)]


# --- Math --------------------------------------------------------------------------------------------------------

MATH_OPS = [e.identifier for e in bpy.types.ShaderNodeMath.bl_rna.properties["operation"].enum_items]
# (a range, b range) where the default (-2..2, -2..2) would cross a pole
_MATH_RANGE = {'TANGENT': ((-1.3, 1.3), (-2, 2)), 'DIVIDE': ((-2, 2), (0.25, 2)), 'POWER': ((-2, 2), (0, 3)),
               'LOGARITHM': ((0.25, 4), (1.5, 4)), 'INVERSE_SQRT': ((0.1, 2), (-2, 2)),
               'ARCSINE': ((-1.1, 1.1), (-2, 2)), 'ARCCOSINE': ((-1.1, 1.1), (-2, 2)),
               'WRAP': ((-2, 2), (0.6, 2))}


def _math_builder(operation, use_clamp=False, c=0.3, ranges=None):
    def build(t):
        (alo, ahi), (blo, bhi) = ranges or _MATH_RANGE.get(operation, ((-2, 2), (-2, 2)))
        a, b = t.lin(t.x, alo, ahi), t.lin(t.y, blo, bhi)
        return t.math(operation, a, b, c, use_clamp=use_clamp)
    return build


def test_math_every_operation(kajiya, tmp_path):
    builders, labels = [], []
    for op in MATH_OPS:
        for sign, b in zip("+-", signed(_math_builder(op))):
            builders.append(b)
            labels.append(f"math {op} {sign}")
    extra = [("POWER 1/a^b", _math_builder('POWER', ranges=((0.25, 2), (-2, 2)))),
             ("WRAP max<min", _math_builder('WRAP', ranges=((-2, 2), (-2, 0.0)))),
             ("ADD clamp", _math_builder('ADD', use_clamp=True)), ("SINE clamp", _math_builder('SINE', use_clamp=True)),
             ("POWER clamp", _math_builder('POWER', use_clamp=True)),
             # negative control: Multiply Add with c = 0.4 instead of 0.3
             ("MULTIPLY_ADD c=0.4", _math_builder('MULTIPLY_ADD', c=0.4))]
    for label, b in extra:
        builders += signed(b)
        labels += [f"math {label} +", f"math {label} -"]
    ref = labels.index("math MULTIPLY_ADD +")
    tiles = render_grid(builders, tmp_path)
    check(tiles, labels, controls={len(builders) - 2: ref})


# --- Vector Math ---------------------------------------------------------------------------------------------------

VECTOR_OPS = [e.identifier for e in bpy.types.ShaderNodeVectorMath.bl_rna.properties["operation"].enum_items]
VALUE_OPS = ('DOT_PRODUCT', 'DISTANCE', 'LENGTH')


def _vector_builder(operation, output=0, c=(0.3, -0.2, 0.8)):
    def build(t):
        if operation == 'POWER':               # positive bases: a negative one to a fractional power is 0 (a jump)
            a = t.vec(t.lin(t.x, 0.1, 2.0), t.lin(t.y, 0.1, 2.0), t.lin(t.x, 0.5, 1.5))
        elif operation == 'TANGENT':           # away from the poles at +-pi/2
            a = t.vec(t.lin(t.x, -1.3, 1.3), t.lin(t.y, -1.3, 1.3), t.lin(t.x, 0.5, -1.0))
        else:
            a = t.vec(t.lin(t.x, -2.0, 2.0), t.lin(t.y, -2.0, 2.0), t.lin(t.x, 0.5, -1.5))
        if operation in {'DIVIDE', 'POWER'}:    # divisors / exponents that do not cross 0
            b = t.vec(t.lin(t.y, 0.4, 1.6), t.lin(t.x, -1.2, -0.3), t.lin(t.y, 0.3, 1.7))
        else:
            b = t.vec(t.lin(t.y, 0.4, 1.6), t.lin(t.x, -1.2, 0.8), t.lin(t.y, 0.3, -1.7))
        n = t.node("ShaderNodeVectorMath", {0: a, 1: b, 2: c, "Scale": t.lin(t.x, 0.5, 1.8)}, operation=operation)
        return n.outputs[output]
    return build


def test_vector_math_every_operation(kajiya, tmp_path):
    builders, labels = [], []
    for op in VECTOR_OPS:
        for sign, b in zip("+-", signed(_vector_builder(op))):
            builders.append(b)
            labels.append(f"vector {op} {sign}")
        if op in VALUE_OPS:
            for sign, b in zip("+-", signed(_vector_builder(op, output=1))):
                builders.append(b)
                labels.append(f"vector {op} value {sign}")
    # the Value output of an operation without one is 0; negative control: Multiply Add with another c
    builders.append(_vector_builder('ADD', output=1))
    labels.append("vector ADD value")
    builders += signed(_vector_builder('MULTIPLY_ADD', c=(0.4, -0.1, 0.9)))
    labels += ["vector MULTIPLY_ADD c' +", "vector MULTIPLY_ADD c' -"]
    tiles = render_grid(builders, tmp_path)
    check(tiles, labels, controls={len(builders) - 2: labels.index("vector MULTIPLY_ADD +")})


# --- Mix, MixRGB ---------------------------------------------------------------------------------------------------

BLEND_TYPES = [e.identifier for e in bpy.types.ShaderNodeMix.bl_rna.properties["blend_type"].enum_items]


def _colors(t):
    a = t.color(t.x, t.y, t.lin(t.x, 0.9, 0.1))
    b = t.color(t.lin(t.y, 0.2, 1.0), 0.35, t.lin(t.x, 1.0, 0.0))
    return a, b


def _mix_builder(blend, clamp_factor=True, clamp_result=False, legacy=False):
    def build(t):
        a, b = _colors(t)
        fac = t.lin(t.x, -0.2, 1.2)
        if legacy:
            n = t.node("ShaderNodeMixRGB", {"Fac": fac, "Color1": a, "Color2": b}, blend_type=blend,
                       use_clamp=clamp_result)
            return n.outputs[0]
        n = t.node("ShaderNodeMix", {"Factor_Float": fac, "A_Color": a, "B_Color": b}, data_type='RGBA',
                   blend_type=blend, clamp_factor=clamp_factor, clamp_result=clamp_result)
        return out_sock(n, "Result_Color")
    return build


def test_mix_every_blend_type(kajiya, tmp_path):
    builders, labels = [], []
    for blend in BLEND_TYPES:
        builders += signed(_mix_builder(blend))
        labels += [f"mix {blend} +", f"mix {blend} -"]
        builders.append(_mix_builder(blend, clamp_factor=False, clamp_result=True))
        labels.append(f"mix {blend} unclamped fac, clamped result")
    for blend in ('MIX', 'LIGHTEN', 'OVERLAY', 'HUE', 'DODGE'):
        builders += signed(_mix_builder(blend, legacy=True))
        labels += [f"MixRGB {blend} +", f"MixRGB {blend} -"]

    def mix_float(t):
        n = t.node("ShaderNodeMix", {"Factor_Float": t.lin(t.x, -0.5, 1.5), "A_Float": t.y, "B_Float": 0.8},
                   data_type='FLOAT', clamp_factor=False)
        return out_sock(n, "Result_Float")

    def mix_vector(uniform):
        def build(t):
            inputs = {"A_Vector": t.vec(t.x, t.y, 0.2), "B_Vector": (0.9, 0.1, 1.0)}
            if uniform:
                inputs["Factor_Float"] = t.y
            else:
                inputs["Factor_Vector"] = t.vec(t.x, t.y, 0.7)
            n = t.node("ShaderNodeMix", inputs, data_type='VECTOR',
                       factor_mode='UNIFORM' if uniform else 'NON_UNIFORM')
            return out_sock(n, "Result_Vector")
        return build

    for label, build in (("float", mix_float), ("vector uniform", mix_vector(True)),
                         ("vector non-uniform", mix_vector(False))):
        builders += signed(build)
        labels += [f"mix {label} +", f"mix {label} -"]
    tiles = render_grid(builders, tmp_path)
    # negative control: Screen shown as Cycles' Overlay
    check(tiles, labels, controls={labels.index("mix SCREEN +"): labels.index("mix OVERLAY +")})


# --- Map Range, Clamp ----------------------------------------------------------------------------------------------

def _map_range_builder(interpolation, clamp=True, vector=False, reverse=False, to=(0.1, 0.9), steps=4.0):
    def build(t):
        lo, hi = (0.8, 0.2) if reverse else (0.2, 0.8)
        if vector:
            n = t.node("ShaderNodeMapRange", {"Vector": t.vec(t.x, t.y, t.lin(t.x, 1.0, 0.0)),
                                              "From_Min_FLOAT3": (lo, 0.1, 0.0), "From_Max_FLOAT3": (hi, 0.7, 1.0),
                                              "To_Min_FLOAT3": (to[0], 0.0, 1.0), "To_Max_FLOAT3": (to[1], 1.0, 0.2),
                                              "Steps_FLOAT3": (steps, 2.0, 3.0)},
                       data_type='FLOAT_VECTOR', interpolation_type=interpolation, clamp=clamp)
            return out_sock(n, "Vector")
        n = t.node("ShaderNodeMapRange", {"Value": t.lin(t.x, -0.2, 1.2), "From Min": lo, "From Max": hi,
                                          "To Min": t.lin(t.y, to[0], 0.0), "To Max": to[1], "Steps": steps},
                   data_type='FLOAT', interpolation_type=interpolation, clamp=clamp)
        return out_sock(n, "Result")
    return build


def test_map_range_and_clamp(kajiya, tmp_path):
    builders, labels = [], []
    for interp in ('LINEAR', 'STEPPED', 'SMOOTHSTEP', 'SMOOTHERSTEP'):
        for clamp in (True, False):
            for reverse in (False, True):
                builders += signed(_map_range_builder(interp, clamp=clamp, reverse=reverse))
                labels += [f"map range {interp} clamp={clamp} reverse={reverse} {s}" for s in "+-"]
            builders += signed(_map_range_builder(interp, clamp=clamp, vector=True))
            labels += [f"map range vector {interp} clamp={clamp} {s}" for s in "+-"]
    builders.append(_map_range_builder('LINEAR', to=(0.9, 0.1)))
    labels.append("map range to_min > to_max")
    builders.append(_map_range_builder('STEPPED', steps=0.0))
    labels.append("map range 0 steps")
    builders.append(_map_range_builder('STEPPED', steps=5.0))          # negative control of 4 steps
    labels.append("map range 5 steps")
    for clamp_type in ('MINMAX', 'RANGE'):
        for lo, hi in ((0.2, 0.7), (0.7, 0.2)):
            def build(t, clamp_type=clamp_type, lo=lo, hi=hi):
                n = t.node("ShaderNodeClamp", {"Value": t.lin(t.x, -0.2, 1.2), "Min": lo, "Max": t.lin(t.y, hi, 1.0)},
                           clamp_type=clamp_type)
                return n.outputs[0]
            builders.append(build)
            labels.append(f"clamp {clamp_type} {lo}..{hi}")
    tiles = render_grid(builders, tmp_path)
    check(tiles, labels, controls={len(labels) - 5: labels.index("map range STEPPED clamp=True reverse=False +")})


# --- Color Ramp, curves --------------------------------------------------------------------------------------------

RAMP_STOPS = ((0.15, (0.9, 0.1, 0.2, 1.0)), (0.45, (0.1, 0.8, 0.3, 0.4)), (0.6, (0.2, 0.3, 1.0, 0.9)),
              (0.85, (1.0, 0.9, 0.1, 0.2)))


def _ramp_builder(interpolation, output="Color", color_mode='RGB', stops=RAMP_STOPS):
    def build(t):
        n = t.node("ShaderNodeValToRGB", {"Fac": t.lin(t.x, -0.1, 1.1)})
        ramp = n.color_ramp
        ramp.color_mode = color_mode
        if color_mode == 'RGB':
            ramp.interpolation = interpolation
        else:
            ramp.hue_interpolation = interpolation
        elements = ramp.elements
        while len(elements) < len(stops):
            elements.new(0.5)
        for element, (position, color) in zip(elements, stops):
            element.position, element.color = position, color
        return out_sock(n, output)
    return build


def _set_curve(curve, points):
    while len(curve.points) < len(points):
        curve.points.new(0.5, 0.5)
    for point, (x, y) in zip(curve.points, points):
        point.location = (x, y)


def _rgb_curves_builder(extend='EXTRAPOLATED', vector=False, combined=((0.0, 0.1), (0.5, 0.7), (1.0, 0.9))):
    def build(t):
        if vector:
            n = t.node("ShaderNodeVectorCurve", {"Fac": 0.9, "Vector": t.vec(t.lin(t.x, -1.2, 1.2), t.y, 0.3)})
        else:
            n = t.node("ShaderNodeRGBCurve", {"Fac": t.lin(t.y, 0.3, 1.0),
                                              "Color": t.color(t.lin(t.x, -0.2, 1.3), t.y, 0.6)})
        mapping = n.mapping
        mapping.extend = extend
        pts = [((0.0, 0.2), (0.3, 0.6), (1.0, 0.4)), ((0.0, 0.0), (0.6, 0.2), (1.0, 1.0)),
               ((0.0, 1.0), (0.5, 0.5), (1.0, 0.0))]
        if vector:
            pts = [((-1.0, -0.5), (0.0, 0.4), (1.0, 0.8)), ((-1.0, 0.0), (1.0, 1.0)), ((-1.0, 1.0), (1.0, 0.5))]
        for curve, p in zip(mapping.curves, pts):
            _set_curve(curve, p)
        if not vector:
            _set_curve(mapping.curves[3], combined)
        mapping.update()
        return n.outputs[0]
    return build


def _float_curve_builder(extend='EXTRAPOLATED', points=((0.0, 0.2), (0.4, 0.9), (1.0, 0.3))):
    def build(t):
        n = t.node("ShaderNodeFloatCurve", {"Factor": t.lin(t.y, 0.2, 1.0), "Value": t.lin(t.x, -0.3, 1.3)})
        n.mapping.extend = extend
        _set_curve(n.mapping.curves[0], points)
        n.mapping.update()
        return n.outputs[0]
    return build


def test_color_ramp_and_curves(kajiya, tmp_path):
    builders, labels = [], []
    for interp in ('CONSTANT', 'LINEAR', 'EASE', 'CARDINAL', 'B_SPLINE'):
        for output in ("Color", "Alpha"):
            builders.append(_ramp_builder(interp, output))
            labels.append(f"ramp {interp} {output}")
    for mode, hue in (('HSV', 'NEAR'), ('HSL', 'FAR')):
        builders.append(_ramp_builder(hue, color_mode=mode))
        labels.append(f"ramp {mode} {hue}")
    wrong = tuple((p + 0.03, c) for p, c in RAMP_STOPS)                 # negative control: stops moved by 0.03
    builders.append(_ramp_builder('LINEAR', stops=wrong))
    labels.append("ramp LINEAR stops +0.03")
    for extend in ('EXTRAPOLATED', 'HORIZONTAL'):
        builders += signed(_rgb_curves_builder(extend))
        labels += [f"RGB curves {extend} {s}" for s in "+-"]
        builders += signed(_rgb_curves_builder(extend, vector=True))
        labels += [f"vector curves {extend} {s}" for s in "+-"]
        builders += signed(_float_curve_builder(extend))
        labels += [f"float curve {extend} {s}" for s in "+-"]
    builders += signed(_float_curve_builder(points=((-0.5, 1.0), (0.2, 0.1), (1.5, 0.8))))
    labels += [f"float curve wide range {s}" for s in "+-"]
    builders += signed(_rgb_curves_builder(combined=((0.0, 0.0), (1.0, 1.0))))  # negative control: no combined curve
    labels += [f"RGB curves identity C {s}" for s in "+-"]
    tiles = render_grid(builders, tmp_path)
    check(tiles, labels, controls={labels.index("ramp LINEAR stops +0.03"): labels.index("ramp LINEAR Color"),
                                   labels.index("RGB curves identity C +"): labels.index("RGB curves EXTRAPOLATED +")})


# --- colour adjustments, Separate/Combine, Invert, RGB to BW, Mapping ----------------------------------------------

def _sweep_color(t):
    """A colour sweeping hue over x and saturation/value over y (some channels above 1)."""
    hsv = t.node("ShaderNodeCombineColor", {0: t.x, 1: t.y, 2: t.lin(t.y, 1.2, 0.3)}, mode='HSV')
    return hsv.outputs[0]


def test_colour_nodes(kajiya, tmp_path):
    builders, labels = [], []

    def add(label, build, signed_=False):
        if signed_:
            builders.extend(signed(build))
            labels.extend([f"{label} +", f"{label} -"])
        else:
            builders.append(build)
            labels.append(label)

    for hue, sat, val, fac in ((0.3, 1.0, 1.0, 1.0), (0.5, 1.6, 0.7, 1.0), (0.8, 0.4, 1.3, 0.6)):
        add(f"HSV hue={hue} sat={sat} val={val} fac={fac}",
            lambda t, hue=hue, sat=sat, val=val, fac=fac: t.node(
                "ShaderNodeHueSaturation", {"Hue": hue, "Saturation": sat, "Value": val, "Fac": fac,
                                            "Color": _sweep_color(t)}).outputs[0])
    add("HSV hue=0.35 (control of 0.3)", lambda t: t.node(
        "ShaderNodeHueSaturation", {"Hue": 0.35, "Color": _sweep_color(t)}).outputs[0])
    for g in (0.45, 2.2, 0.0):
        add(f"gamma {g}", lambda t, g=g: t.node("ShaderNodeGamma", {"Color": _sweep_color(t), "Gamma": g}).outputs[0])
    add("gamma swept", lambda t: t.node("ShaderNodeGamma", {"Color": t.color(t.x, 0.5, 1.5),
                                                            "Gamma": t.lin(t.y, 0.2, 3.0)}).outputs[0])
    for bright, contrast in ((0.1, 0.5), (-0.2, -0.4)):
        add(f"bright/contrast {bright} {contrast}", lambda t, b=bright, c=contrast: t.node(
            "ShaderNodeBrightContrast", {"Color": _sweep_color(t), "Bright": b, "Contrast": c}).outputs[0])
    add("invert", lambda t: t.node("ShaderNodeInvert", {"Fac": t.lin(t.y, 0.0, 1.0),
                                                        "Color": _sweep_color(t)}).outputs[0], signed_=True)
    add("RGB to BW", lambda t: t.node("ShaderNodeRGBToBW", {"Color": _sweep_color(t)}).outputs[0])
    for mode in ('RGB', 'HSV', 'HSL'):
        for i in range(3):
            add(f"separate {mode} {i}", lambda t, mode=mode, i=i: t.node(
                "ShaderNodeSeparateColor", {"Color": t.color(t.x, t.y, t.lin(t.x, 0.8, 0.2))}, mode=mode).outputs[i])
        add(f"combine {mode}", lambda t, mode=mode: t.node(
            "ShaderNodeCombineColor", {0: t.x, 1: t.y, 2: t.lin(t.x, 0.9, 0.3)}, mode=mode).outputs[0])
    add("HSL round trip", lambda t: t.node("ShaderNodeCombineColor", {
        i: out_sock(t.node("ShaderNodeSeparateColor", {"Color": _sweep_color(t)}, mode='HSL'), i) for i in range(3)},
        mode='HSL').outputs[0])
    for vector_type in ('POINT', 'TEXTURE', 'VECTOR', 'NORMAL'):
        add(f"mapping {vector_type}", lambda t, vt=vector_type: t.node(
            "ShaderNodeMapping", {"Vector": t.vec(t.x, t.y, 0.5), "Location": (0.2, -0.1, 0.3),
                                  "Rotation": (0.3, -0.5, 0.9), "Scale": (1.2, 0.8, 1.5)},
            vector_type=vt).outputs[0], signed_=True)
    tiles = render_grid(builders, tmp_path)
    check(tiles, labels, controls={labels.index("HSV hue=0.35 (control of 0.3)"):
                                   labels.index("HSV hue=0.3 sat=1.0 val=1.0 fac=1.0")})


# --- Blackbody, Wavelength -----------------------------------------------------------------------------------------

def test_blackbody_and_wavelength(kajiya, tmp_path):
    builders, labels = [], []
    for lo, hi in ((600.0, 2000.0), (2000.0, 5000.0), (5000.0, 13000.0)):
        builders.append(lambda t, lo=lo, hi=hi: t.node("ShaderNodeBlackbody",
                                                       {"Temperature": t.lin(t.x, lo, hi)}).outputs[0])
        labels.append(f"blackbody {lo:.0f}..{hi:.0f} K")
    for lo, hi in ((370.0, 500.0), (500.0, 650.0), (650.0, 790.0)):
        builders.append(lambda t, lo=lo, hi=hi: t.node("ShaderNodeWavelength",
                                                       {"Wavelength": t.lin(t.x, lo, hi)}).outputs[0])
        labels.append(f"wavelength {lo:.0f}..{hi:.0f} nm")
    builders.append(lambda t: t.node("ShaderNodeBlackbody", {"Temperature": t.lin(t.x, 2100.0, 5100.0)}).outputs[0])
    labels.append("blackbody +100 K (control)")
    tiles = render_grid(builders, tmp_path)
    check(tiles, labels, controls={len(labels) - 1: 1})
