"""Blender materials -> rows of lobe weights and parameters (core.Materials), following Cycles' closures.

Node trees are flattened (Blender 5: Material.inline_shader_nodes(); 4.x: node groups and reroutes are followed
link by link, _follow) and the shader graph from the Material Output's Surface is reduced to a weighted sum of lobes:

    Diffuse BSDF       diffuse lobe, color (roughness > 0, Oren-Nayar: not modelled, rendered Lambertian)
    Glossy BSDF        conductor lobe with reflectance = color at every angle, GGX alpha = roughness^2, Multiscatter
                       GGX (the default) energy-compensated, GGX single-scattering
    Glass BSDF         dielectric lobe (reflection + refraction), tint = color, IOR, alpha = roughness^2 (Multiscatter
                       GGX: R + T = 1 restored by the tabulated albedo)
    Refraction BSDF    as Glass (its reflection is not removed: approximated, one warning)
    Transparent BSDF   straight-through lobe, tint = color
    Sheen BSDF         microfiber sheen lobe, color, roughness, added to the others (Ashikhmin: rendered microfiber)
    Emission           emission color x strength (two-sided)
    Principled BSDF    metallic m, transmission t: conductor (F0 = base color, F90 = specular tint) x m; glass
                       (tint = base color) x (1-m) t; diffuse base color x (1-m)(1-t) under a dielectric
                       specular layer (tint = specular tint, IOR scaled by Specular IOR Level as Cycles does);
                       Multiscatter GGX (the default) compensates the metal and the specular layer; a clear coat
                       (weight, roughness, IOR, tint) over all of it; microfiber sheen (weight, roughness, tint)
                       on top, taking from everything below what it reflects, as Cycles layers it;
                       emission color x strength; alpha < 1 adds a transparent lobe x (1 - alpha)
    Add / Mix Shader   sum / (1-fac) a + fac b of the lobes
    Displacement       (Material Output) Cycles' Bump Only method: the displacement projected on the normal bumps
                       the shading normal of every closure whose Normal is unlinked (and what unlinked Normal inputs
                       of Bump, Fresnel, Layer Weight read); Displacement Only and Displacement and Bump render so
                       too (warned)
Socket values come from the node evaluator (nodes/): a constant where nothing varies over the surface (the
closure's row as it always was), else an expression of the hit (textures, attributes) that becomes the material's
shader program, run per hit by the core; the lobe algebra below works on both. Everything else falls back, with
one warning per material: no material: the default surface (Principled, base 0.8); a material without nodes: its
viewport color as diffuse; subsurface, thin film, the coat's own normal: dropped; any other shader node
(Toon, Hair, Subsurface Scattering, Volume, Script...): diffuse grey 0.8; an unsupported node into a socket: the
socket's own value (the evaluator names it); two lobes of one kind with different parameters: their
weight-averaged parameters (per hit where they are textured).
"""
import math

import numpy as np

from ...engine_core import LOBE_RGB, LOBE_SCALARS, LUMINANCE, compile_program, expr as E
from .nodes import Compiler, follow
from .nodes.textures import ImageCache
from .nodes.vectors import displacement_bump, vector_displacement

DEFAULT_ALBEDO = (0.8, 0.8, 0.8)
_RGB = ("albedo", "emission") + LOBE_RGB[1:]       # the closure's colours: emission and every lobe weight
_PARAM_OF = LOBE_SCALARS                              # scalar parameter -> the lobe weight it is averaged with


def _mul(a, b):
    """a b: the plain product for constants (the same bits as before the node evaluator), else an expression."""
    return a * b if E.is_const(a) and E.is_const(b) else E.mul(a, b)


def _add(a, b):
    return a + b if E.is_const(a) and E.is_const(b) else E.add(a, b)


def _sub(a, b):
    return a - b if E.is_const(a) and E.is_const(b) else E.sub(a, b)


def _grey(x):
    """A float as a grey (3,) weight."""
    return np.full(3, x) if E.is_const(x) else E.as_color(x)


def _present(x):
    """False only for a constant weight of 0 (a textured weight may be anything)."""
    return not E.is_const(x) or float(np.max(x)) > 0.0


class Closure:
    """A weighted sum of lobes: RGB weights plus each lobe's parameters (averaged when two lobes merge), each a
    constant or a per-hit expression; ``normal`` a per-hit world-space shading normal expression or None, and
    ``coat_normal`` the coat lobe's (the Principled BSDF's Coat Normal) where it differs from ``normal``."""

    def __init__(self, **kw):
        self.rgb = {k: (kw[k] if k in kw and not E.is_const(kw[k]) else np.asarray(kw.get(k, (0.0, 0.0, 0.0)),
                                                                                    np.float64)) for k in _RGB}
        self.par = {k: (kw[k] if k in kw and not E.is_const(kw[k]) else float(kw.get(k, 0.0))) for k in _PARAM_OF}
        self.normal = kw.get("normal")
        self.coat_normal = kw.get("coat_normal")

    def scaled(self, k):
        out = Closure()
        out.rgb = {name: _mul(v, k) for name, v in self.rgb.items()}
        out.par = dict(self.par)
        out.normal, out.coat_normal = self.normal, self.coat_normal
        return out

    def plus(self, other, problems):
        out = Closure()
        out.rgb = {k: _add(self.rgb[k], other.rgb[k]) for k in _RGB}
        for name, lobe in _PARAM_OF.items():
            a, b, wa, wb = self.par[name], other.par[name], self.rgb[lobe], other.rgb[lobe]
            if all(E.is_const(x) for x in (a, b, wa, wb)):
                wa, wb = float(wa @ LUMINANCE), float(wb @ LUMINANCE)
                if wa > 0 and wb > 0 and abs(a - b) > 1e-6:
                    problems.append(f"two {lobe.split('_')[0]} lobes with different parameters: averaged")
                out.par[name] = (wa * a + wb * b) / (wa + wb) if wa + wb > 0 else max(a, b)
            elif E.is_const(a) and E.is_const(b) and a == b:
                out.par[name] = a
            else:
                out.par[name] = E.apply("weighted_mean", E.as_float(wa), a, E.as_float(wb), b)
        if self.normal is not None and other.normal is not None and self.normal is not other.normal:
            problems.append("two shaders with different normal inputs mixed: the first one's normal is used")
        out.normal = self.normal if self.normal is not None else other.normal
        out.coat_normal = self.coat_normal if self.coat_normal is not None else other.coat_normal
        return out

    @property
    def textured(self):
        """The per-hit fields {name: expression} (empty: the closure is its constant row)."""
        fields = {k: v for k, v in {**self.rgb, **self.par}.items() if not E.is_const(v)}
        if self.normal is not None:
            fields["normal"] = self.normal
        if self.coat_normal is not None:
            fields["coat_normal"] = self.coat_normal
        return fields


# the row a textured field holds: weights 1 (the lobe is present), emission 0 (its hits carry their own),
# parameters a valid mid value; the program's per-hit values replace them at render time
_PLACEHOLDER_PAR = {"specular_alpha": 0.25, "specular_eta": 1.5, "metal_alpha": 0.25, "glass_alpha": 0.25,
                    "glass_eta": 1.5, "coat_alpha": 0.25, "coat_eta": 1.5, "sheen_roughness": 0.5}


class MaterialTable:
    """Collects each distinct Blender material once and hands out its row; ``needs(rows)`` names the mesh data
    (UV maps, colour attributes, instances) the rows' shader programs read."""

    def __init__(self, report):
        self.report = report
        self.images = ImageCache(report)
        self.rows = {}        # material name (None for "no material") -> row
        self.closures, self.names, self.pass_index, self.row_needs, self.row_nodes = [], [], [], [], []
        self.bump_correction = []

    def row(self, b_mat):
        key = None if b_mat is None else b_mat.name_full
        if key not in self.rows:
            self.rows[key] = len(self.closures)
            closure, compiler = convert_material(b_mat, self.report, self.images, with_compiler=True)
            self.closures.append(closure)
            self.row_needs.append(set() if compiler is None else compiler.needs)
            self.row_nodes.append(set() if compiler is None else compiler.used)
            self.names.append(key or "<none>")
            self.pass_index.append(0.0 if b_mat is None else float(b_mat.pass_index))
            self.bump_correction.append(_bump_correction(b_mat, closure, compiler))
        return self.rows[key]

    def needs(self, rows=None):
        rows = range(len(self.closures)) if rows is None else rows
        return set().union(*(self.row_needs[int(r)] for r in rows)) if len(rows) else set()

    def to_core(self):
        from ...engine_core import Materials
        if not self.closures:
            return Materials(albedo=np.zeros((0, 3)), emission=np.zeros((0, 3)))
        programs = [compile_program(c.textured) if c.textured else None for c in self.closures]
        for program, nodes in zip(programs, self.row_nodes):
            if program is not None:
                program.nodes = sorted(nodes)

        def row_rgb(c, k):
            v = c.rgb[k]
            return v if E.is_const(v) else (np.zeros(3) if k == "emission" else np.ones(3))

        def row_par(c, k):
            v = c.par[k]
            return v if E.is_const(v) else _PLACEHOLDER_PAR.get(k, 0.0)

        kw = {k: np.array([row_rgb(c, k) for c in self.closures]) for k in _RGB}
        kw.update({k: np.array([row_par(c, k) for c in self.closures]) for k in _PARAM_OF})
        return Materials(names=list(self.names), pass_index=np.array(self.pass_index),
                         bump_correction=np.array(self.bump_correction),
                         programs=programs if any(p is not None for p in programs) else None, **kw)


def _bump_correction(b_mat, closure=None, compiler=None):
    """The material's Bump Map Correction as the core's code: 0 off, 1 Cycles 4.5+'s microfacet term, 2 the term
    of Cycles 4.2 (Chiang et al.; measured against each: tests/addon/test_nodes_normals.py). 0 where the closure's
    normal is the bump from displacement: Cycles writes that one into sd->N, against which its term measures a
    closure's normal, so the term is 1 there (measured: its displaced plane equals its Bump node plane with the
    correction off to 1e-6, tests/addon/test_displacement_bump.py)."""
    import bpy
    if closure is not None and closure.normal is not None and \
            closure.normal is getattr(compiler, "surface_normal", None):
        return 0.0
    on = bool(getattr(getattr(b_mat, "cycles", None), "use_bump_map_correction", True))
    return 0.0 if not on else (2.0 if bpy.app.version < (4, 5, 0) else 1.0)


def _finite_rgb(value, fallback=(0.0, 0.0, 0.0)):
    rgb = np.array(tuple(value)[:3], np.float64)
    return rgb if np.all(np.isfinite(rgb)) else np.array(fallback, np.float64)


def _shader_tree(b_mat):
    """The material's node tree, node groups inlined on Blender 5.x; (tree, keepalive) or (None, None)."""
    if hasattr(b_mat, "inline_shader_nodes"):
        inlined = b_mat.inline_shader_nodes()
        return inlined.node_tree, inlined
    return (b_mat.node_tree if b_mat.use_nodes else None), None


def convert_material(b_mat, report, images=None, with_compiler=False):
    """The Closure of one material (and its node Compiler with ``with_compiler``); problems go to report.warn()
    once per material."""
    closure, compiler = _convert(b_mat, report, images)
    return (closure, compiler) if with_compiler else closure


def _convert(b_mat, report, images):
    if b_mat is None:
        report.warn("Object without material: rendered as Blender's default surface (Principled, base 0.8)")
        return _principled_closure(base=DEFAULT_ALBEDO, metallic=0.0, roughness=0.5, ior=1.5, level=0.5,
                                   tint=(1, 1, 1), transmission=0.0, alpha=1.0, emission=(0, 0, 0),
                                   multiscatter=1.0), None
    name = b_mat.name_full
    tree, _keep = _shader_tree(b_mat)
    if tree is None:
        report.warn(f"Material '{name}' has no node tree: rendered with its viewport color as a diffuse surface")
        return Closure(albedo=np.clip(_finite_rgb(b_mat.diffuse_color, DEFAULT_ALBEDO), 0, 1)), None
    output = tree.get_output_node('CYCLES') or tree.get_output_node('ALL')
    surface = output.inputs.get("Surface") if output is not None else None
    if surface is None or not surface.is_linked:
        return Closure(), None                      # Blender renders an unconnected surface black
    problems = []
    compiler = Compiler(problems, images if images is not None else ImageCache(report))
    compiler.surface_normal = _displacement_normal(b_mat, output, compiler)
    source, _ = follow(surface, ())
    closure = Closure() if source is None else _closure(source, compiler, depth=0)
    for p in dict.fromkeys(problems):
        report.warn(f"Material '{name}': {p}")
    return closure, compiler


_DISPLACEMENT_METHODS = {      # Blender's label, what Cycles does
    'DISPLACEMENT': ("Displacement Only", "Cycles moves the surface itself (it needs subdivision to show detail)"),
    'BOTH': ("Displacement and Bump", "Cycles moves the surface itself and bumps the detail finer than its "
             "subdivision"),
}


def _displacement_method(b_mat):
    """'BUMP', 'DISPLACEMENT' or 'BOTH': Material.displacement_method on Blender 4.2+ (Cycles' own property on
    older versions)."""
    method = getattr(b_mat, "displacement_method", None)
    return method or getattr(getattr(b_mat, "cycles", None), "displacement_method", 'BUMP')


def _displacement_normal(b_mat, output, c):
    """The shading normal bent by the Material Output's Displacement as Cycles' Bump Only method does (a Bump of
    Strength 1, Distance 1, Filter Width 0.1, whose height is the displacement vector in meters projected on the
    normal, nodes/vectors.py displacement_bump), for every closure whose Normal input is unlinked; None without a
    linked Displacement (the closure exactly as before) or where it is constant. True displacement is not
    modelled: Displacement Only and Displacement and Bump render as Bump Only, with one warning."""
    import bpy
    sock = output.inputs.get("Displacement")
    if sock is None or not sock.is_linked:
        return None
    method = _displacement_method(b_mat)
    if method in _DISPLACEMENT_METHODS:
        label, cycles = _DISPLACEMENT_METHODS[method]
        c.warn(f"displacement method {label}: {cycles}; Kajiya does not move it and renders the displacement as "
               "Bump Only (the shading normal bent)")
    source, _ = follow(sock, ())
    if source is not None and not source.node.mute and _flat_displacement(source, c):
        return None
    if source is not None and source.type == 'VECTOR_DISPLACEMENT' and not source.node.mute:
        vector = vector_displacement(c, source)
    else:
        vector = c.socket(sock, (), 'VECTOR')
    # Blender 4.2's Bump has no Filter Width: its Cycles differences the height over the whole footprint
    normal = displacement_bump(c, vector, 0.1 if bpy.app.version >= (4, 3, 0) else 1.0)
    if normal is not None and any(n.type == 'TEX_COORD' and n.outputs["Normal"].is_linked
                                  for n in output.id_data.nodes):
        c.warn("a Texture Coordinate Normal reads the normal before the displacement's bump (Cycles: after it)")
    return normal


def _flat_displacement(ref, c):
    """True for a (Vector) Displacement node of constant amount along the hit's own normal or frame: its offset
    varies over the surface but is the same at the bump's three taps (the normal and the instance are the hit's),
    so the bump is flat and the closure stays as without it."""
    if ref.type == 'DISPLACEMENT':
        names = ("Height", "Midlevel", "Scale") if not ref.inputs["Normal"].is_linked else None
    elif ref.type == 'VECTOR_DISPLACEMENT':
        names = ("Vector", "Midlevel", "Scale")
    else:
        return False
    return names is not None and all(E.is_const(c.input(ref, n)) for n in names)


def _rgb(ref, name, c):
    value = c.input(ref, name, 'RGBA')
    if E.is_const(value):
        return np.clip(_finite_rgb(value), 0.0, None)
    return E.apply("max0", value, width=3)


def _value(ref, name, c, fallback=0.0):
    value = c.input(ref, name, 'VALUE')
    if not E.is_const(value):
        return value
    v = float(value)
    if not math.isfinite(v):
        c.warn(f"'{name}' is not a finite number: {fallback} is used")
        return fallback
    return v


def _unit(ref, name, c):
    """A value held to [0, 1] (a constant as a float)."""
    v = _value(ref, name, c)
    return min(max(v, 0.0), 1.0) if E.is_const(v) else E.clip(v, 0.0, 1.0)


def _color01(ref, name, c):
    v = _rgb(ref, name, c)
    return np.clip(v, 0, 1) if E.is_const(v) else E.clip(v, 0.0, 1.0)


def _normal(ref, c, name="Normal"):
    """The per-hit normal feeding a BSDF's Normal input, or None (nothing that varies); unlinked: the bump from
    the material's displacement (None without one)."""
    if name not in ref.inputs or not ref.inputs[name].is_linked:
        return getattr(c, "surface_normal", None)   # the bump from displacement, if any (Cycles' sd->N)
    value = c.input(ref, name, 'VECTOR')
    return None if E.is_const(value) else value


def _closure(ref, c, depth):
    if depth > 64:
        c.warn("shader graph too deep: cut")
        return Closure()
    node, kind = ref.node, ref.type
    if kind == 'BSDF_DIFFUSE':
        roughness = _value(ref, "Roughness", c)
        if not E.is_const(roughness) or roughness > 0.0:
            c.warn("Diffuse BSDF roughness (Oren-Nayar) not modelled yet: rendered Lambertian")
        return Closure(albedo=_color01(ref, "Color", c), normal=_normal(ref, c))
    if kind == 'EMISSION':
        strength = _value(ref, "Strength", c)
        strength = max(strength, 0.0) if E.is_const(strength) else E.apply("max0", strength)
        return Closure(emission=_mul(_rgb(ref, "Color", c), strength))
    if kind == 'BSDF_GLOSSY':
        color = _color01(ref, "Color", c)
        _warn_anisotropy(ref, c)
        return Closure(metal_f0=color, metal_f90=color, metal_alpha=_alpha(ref, c),
                       metal_multiscatter=_multiscatter(node), normal=_normal(ref, c))
    if kind in {'BSDF_GLASS', 'BSDF_REFRACTION'}:
        if kind == 'BSDF_REFRACTION':
            c.warn("Refraction BSDF rendered as Glass (its reflection is kept)")
        return Closure(glass_tint=_color01(ref, "Color", c), glass_alpha=_alpha(ref, c),
                       glass_eta=_ior(ref, "IOR", c), glass_multiscatter=_multiscatter(node), normal=_normal(ref, c))
    if kind == 'BSDF_TRANSPARENT':
        return Closure(transparent=_color01(ref, "Color", c))
    if kind == 'BSDF_SHEEN':
        if getattr(node, "distribution", 'MICROFIBER') != 'MICROFIBER':
            c.warn("Sheen BSDF Ashikhmin (velvet) not modelled yet: rendered as Microfiber")
        return Closure(sheen=_color01(ref, "Color", c), sheen_roughness=_unit(ref, "Roughness", c),
                       sheen_layer=0.0, normal=_normal(ref, c))
    if kind == 'BSDF_PRINCIPLED':
        return _principled(ref, c)
    if kind == 'ADD_SHADER':
        return _linked(ref, 0, c, depth).plus(_linked(ref, 1, c, depth), c.problems)
    if kind == 'MIX_SHADER':
        fac = _unit(ref, "Fac", c)
        a = _linked(ref, 1, c, depth).scaled(_sub(1.0, fac))
        return a.plus(_linked(ref, 2, c, depth).scaled(fac), c.problems)
    c.warn(f"{node.bl_label} node is not supported yet: rendered as diffuse grey 0.8")
    return Closure(albedo=np.array(DEFAULT_ALBEDO))


def _linked(ref, index, c, depth):
    source, _ = follow(ref.inputs[index], ref.groups)
    if source is None:
        return Closure()
    return _closure(source, c, depth + 1)


def _alpha(ref, c):
    r = _unit(ref, "Roughness", c)
    return _mul(r, r)


def _ior(ref, name, c):
    ior = _value(ref, name, c, fallback=1.5)
    if not E.is_const(ior):
        return E.apply("positive_or", ior, fallback=1.5)
    if ior <= 0.0:
        c.warn(f"IOR {ior} is not positive: 1.5 is used")
        return 1.5
    return ior


def _multiscatter(node):
    """1.0 for Multiscatter GGX (the default of the Glossy and Principled BSDFs since Blender 4.0), 0.0 for GGX;
    Beckmann and Ashikhmin-Shirley render as GGX of the same roughness."""
    return 1.0 if getattr(node, "distribution", "MULTI_GGX") == 'MULTI_GGX' else 0.0


def _warn_anisotropy(ref, c):
    if "Anisotropy" in ref.inputs:
        v = _value(ref, "Anisotropy", c)
        if not E.is_const(v) or abs(v) > 0.0:
            c.warn("anisotropic roughness not modelled yet: rendered isotropic")


def _principled(ref, c):
    dropped = [label for label, sock in (("subsurface", "Subsurface Weight"),
                                         ("thin film", "Thin Film Thickness"))
               if sock in ref.inputs and _present(_value(ref, sock, c))]
    if dropped:
        c.warn(f"Principled BSDF {', '.join(dropped)} not modelled yet: dropped")
    _warn_anisotropy(ref, c)
    coat = _unit(ref, "Coat Weight", c) if "Coat Weight" in ref.inputs else 0.0
    has_coat = _present(coat)
    normal = _normal(ref, c)
    coat_normal = None
    if has_coat:     # Cycles builds the coat on Coat Normal, unlinked: the surface's (sd->N), not the Normal input
        coat_normal = _normal(ref, c, "Coat Normal")
        if coat_normal is None and normal is not None:
            coat_normal = E.apply("input.normal", width=3)
    sheen = _unit(ref, "Sheen Weight", c) if "Sheen Weight" in ref.inputs else 0.0
    has_sheen = _present(sheen)
    return _principled_closure(
        sheen=sheen, sheen_roughness=_unit(ref, "Sheen Roughness", c) if has_sheen else 0.5,
        sheen_tint=_color01(ref, "Sheen Tint", c) if has_sheen else np.ones(3),
        coat=coat, coat_roughness=_unit(ref, "Coat Roughness", c) if has_coat else 0.03,
        coat_ior=_ior(ref, "Coat IOR", c) if has_coat else 1.5,
        coat_tint=_color01(ref, "Coat Tint", c) if has_coat else np.ones(3),
        multiscatter=_multiscatter(ref.node),
        base=_color01(ref, "Base Color", c),
        metallic=_unit(ref, "Metallic", c),
        roughness=_unit(ref, "Roughness", c),
        ior=_ior(ref, "IOR", c),
        level=_nonnegative(_value(ref, "Specular IOR Level", c)),
        tint=_color01(ref, "Specular Tint", c),
        transmission=_unit(ref, "Transmission Weight", c),
        alpha=_unit_fallback(ref, "Alpha", c),
        emission=_mul(_rgb(ref, "Emission Color", c), _nonnegative(_value(ref, "Emission Strength", c))),
        normal=normal, coat_normal=coat_normal)


def _nonnegative(v):
    return max(v, 0.0) if E.is_const(v) else E.apply("max0", v)


def _unit_fallback(ref, name, c):
    v = _value(ref, name, c, fallback=1.0)
    return min(max(v, 0.0), 1.0) if E.is_const(v) else E.clip(v, 0.0, 1.0)


def _layer_eta(ior, level):
    """(has a specular layer, the layer's IOR) for IOR ``ior`` and Specular IOR Level ``level`` (constants)."""
    f0 = ((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * level
    f0 = min(f0, 0.999)
    sqrt_f0 = math.sqrt(f0)
    layer_eta = (1.0 + sqrt_f0) / (1.0 - sqrt_f0) if f0 > 0 else 1.0
    if ior < 1.0 and f0 > 0:
        layer_eta = 1.0 / layer_eta
    return f0 > 0, layer_eta


def _emission_under_alpha(emission, alpha):
    """Cycles scales the Principled BSDF's emission by its alpha too (a cut-out does not glow)."""
    emission = np.asarray(emission, np.float64) if E.is_const(emission) else emission
    return emission if E.is_const(alpha) and alpha == 1.0 else _mul(emission, alpha)


def _principled_closure(base, metallic, roughness, ior, level, tint, transmission, alpha, emission,
                        multiscatter=0.0, coat=0.0, coat_roughness=0.03, coat_ior=1.5, coat_tint=(1.0, 1.0, 1.0),
                        normal=None, sheen=0.0, sheen_roughness=0.5, sheen_tint=(1.0, 1.0, 1.0), coat_normal=None):
    """Cycles' Principled v2 split into lobes. Specular IOR Level l scales the normal-incidence reflectance
    F0 = ((ior - 1) / (ior + 1))^2 by 2 l, and the layer's IOR is the one with that F0 (l = 0.5: the IOR itself).
    The base keeps its IOR under a coat (taking it relative to the coat made the coated sphere 1-3 % off Cycles;
    kept as is, 0.5 %: measured in tests/addon/test_principled_cycles.py). Every input may be a per-hit
    expression (a texture): the same arithmetic then runs per hit."""
    base = np.asarray(base, np.float64) if E.is_const(base) else base
    tint = np.asarray(tint, np.float64) if E.is_const(tint) else tint
    a = _mul(roughness, roughness)
    if E.is_const(ior) and E.is_const(level):
        has_specular, layer_eta = _layer_eta(ior, level)
        specular_on = 1.0 if has_specular else 0.0
    else:
        layer_eta = E.apply("principled.layer_eta", ior, level)
        specular_on = E.apply("principled.has_specular", ior, level)
    w_base = _mul(_sub(1.0, metallic), _sub(1.0, transmission))
    specular = _mul(_mul(tint, w_base), alpha)
    if E.is_const(specular_on):
        specular = specular if specular_on else np.zeros(3)
    else:
        specular = _mul(specular, specular_on)
    coat_tint = np.asarray(coat_tint, np.float64) if E.is_const(coat_tint) else coat_tint
    sheen_tint = np.asarray(sheen_tint, np.float64) if E.is_const(sheen_tint) else sheen_tint
    return Closure(
        sheen=_mul(_mul(sheen_tint, sheen), alpha), sheen_roughness=sheen_roughness, sheen_layer=1.0,
        albedo=_mul(_mul(base, w_base), alpha),
        specular_tint=specular, specular_alpha=a, specular_eta=layer_eta,
        specular_multiscatter=multiscatter, metal_multiscatter=multiscatter,
        metal_f0=_mul(_mul(base, metallic), alpha), metal_f90=_mul(_mul(tint, metallic), alpha), metal_alpha=a,
        glass_tint=_mul(_mul(_mul(base, _sub(1.0, metallic)), transmission), alpha), glass_alpha=a, glass_eta=ior,
        glass_multiscatter=multiscatter,
        transparent=_grey(_sub(1.0, alpha)),
        emission=_emission_under_alpha(emission, alpha),
        coat=_grey(_mul(coat, alpha)), coat_tint=_mul(_mul(coat_tint, coat), alpha),
        coat_alpha=_mul(coat_roughness, coat_roughness), coat_eta=coat_ior, coat_multiscatter=multiscatter,
        normal=normal, coat_normal=coat_normal)
