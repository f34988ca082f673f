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
    Emission           emission color x strength (two-sided)
    Principled BSDF    metallic m, transmission t: conductor (F0 = base color, F90 = specular tint) x m; glass
                       (tint = base color) x (1-m) t; diffuse base color x (1-m)(1-t) under a dielectric
                       specular layer (tint = specular tint, IOR scaled by Specular IOR Level as Cycles does);
                       Multiscatter GGX (the default) compensates the metal and the specular layer; a clear coat
                       (weight, roughness, IOR, tint) over all of it;
                       emission color x strength; alpha < 1 adds a transparent lobe x (1 - alpha)
    Add / Mix Shader   sum / (1-fac) a + fac b of the lobes
Socket values come from the socket or from an RGB/Value node linked into it. Everything else falls back, with one
warning per material: no material: the default surface (Principled, base 0.8); a material without nodes: its
viewport color as diffuse; sheen, subsurface, thin film, the coat's own normal: dropped; any other shader node
(Toon, Hair, Subsurface Scattering, Volume, Script...): diffuse grey 0.8; a texture into a socket: the socket's own
value; two lobes of one kind with different parameters: their weight-averaged parameters.
"""
import math

import numpy as np

DEFAULT_ALBEDO = (0.8, 0.8, 0.8)
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
_RGB = ("albedo", "emission", "specular_tint", "metal_f0", "metal_f90", "glass_tint", "transparent", "coat",
        "coat_tint")
# scalar parameter -> the lobe weight it is averaged with
_PARAM_OF = {"specular_alpha": "specular_tint", "specular_eta": "specular_tint", "metal_alpha": "metal_f0",
             "glass_alpha": "glass_tint", "glass_eta": "glass_tint", "specular_multiscatter": "specular_tint",
             "metal_multiscatter": "metal_f0", "glass_multiscatter": "glass_tint", "coat_alpha": "coat",
             "coat_eta": "coat", "coat_multiscatter": "coat"}


class Closure:
    """A weighted sum of lobes: RGB weights plus each lobe's parameters (averaged when two lobes merge)."""

    def __init__(self, **kw):
        self.rgb = {k: np.asarray(kw.get(k, (0.0, 0.0, 0.0)), np.float64) for k in _RGB}
        self.par = {k: float(kw.get(k, 0.0)) for k in _PARAM_OF}

    def scaled(self, k):
        out = Closure()
        out.rgb = {name: v * k for name, v in self.rgb.items()}
        out.par = dict(self.par)
        return out

    def plus(self, other, problems):
        out = Closure()
        out.rgb = {k: self.rgb[k] + other.rgb[k] for k in _RGB}
        for name, lobe in _PARAM_OF.items():
            wa, wb = float(self.rgb[lobe] @ LUMINANCE), float(other.rgb[lobe] @ LUMINANCE)
            a, b = self.par[name], other.par[name]
            if wa > 0 and wb > 0 and abs(a - b) > 1e-6:
                problems.append(f"two {lobe.split('_')[0]} lobes with different parameters: averaged")
            out.par[name] = (wa * a + wb * b) / (wa + wb) if wa + wb > 0 else max(a, b)
        return out


class MaterialTable:
    """Collects each distinct Blender material once and hands out its row."""

    def __init__(self, report):
        self.report = report
        self.rows = {}        # material name (None for "no material") -> row
        self.closures, self.names, self.pass_index = [], [], []

    def row(self, b_mat):
        key = None if b_mat is None else b_mat.name_full
        if key not in self.rows:
            self.rows[key] = len(self.closures)
            self.closures.append(convert_material(b_mat, self.report))
            self.names.append(key or "<none>")
            self.pass_index.append(0.0 if b_mat is None else float(b_mat.pass_index))
        return self.rows[key]

    def to_core(self):
        from ...engine_core import Materials
        if not self.closures:
            return Materials(albedo=np.zeros((0, 3)), emission=np.zeros((0, 3)))
        kw = {k: np.array([c.rgb[k] for c in self.closures]) for k in _RGB}
        kw.update({k: np.array([c.par[k] for c in self.closures]) for k in _PARAM_OF})
        return Materials(names=list(self.names), pass_index=np.array(self.pass_index), **kw)


def _finite_rgb(value, fallback=(0.0, 0.0, 0.0)):
    rgb = np.array(tuple(value)[:3], np.float64)
    return rgb if np.all(np.isfinite(rgb)) else np.array(fallback, np.float64)


def _shader_tree(b_mat):
    """The material's node tree, node groups inlined on Blender 5.x; (tree, keepalive) or (None, None)."""
    if hasattr(b_mat, "inline_shader_nodes"):
        inlined = b_mat.inline_shader_nodes()
        return inlined.node_tree, inlined
    return (b_mat.node_tree if b_mat.use_nodes else None), None


def convert_material(b_mat, report):
    """The Closure of one material; problems go to report.warn() once per material."""
    if b_mat is None:
        report.warn("Object without material: rendered as Blender's default surface (Principled, base 0.8)")
        return _principled_closure(base=DEFAULT_ALBEDO, metallic=0.0, roughness=0.5, ior=1.5, level=0.5,
                                   tint=(1, 1, 1), transmission=0.0, alpha=1.0, emission=(0, 0, 0),
                                   multiscatter=1.0)
    name = b_mat.name_full
    tree, _keep = _shader_tree(b_mat)
    if tree is None:
        report.warn(f"Material '{name}' has no node tree: rendered with its viewport color as a diffuse surface")
        return Closure(albedo=np.clip(_finite_rgb(b_mat.diffuse_color, DEFAULT_ALBEDO), 0, 1))
    output = tree.get_output_node('CYCLES') or tree.get_output_node('ALL')
    surface = output.inputs.get("Surface") if output is not None else None
    if surface is None or not surface.is_linked:
        return Closure()                            # Blender renders an unconnected surface black
    problems = []
    source = _follow(surface, ())
    if source is None:
        return Closure()
    closure = _closure(source, problems, depth=0)
    for p in dict.fromkeys(problems):
        report.warn(f"Material '{name}': {p}")
    return closure


class _Ref:
    """A node seen through the node groups that contain it (outermost first)."""
    __slots__ = ("node", "groups")

    def __init__(self, node, groups):
        self.node, self.groups = node, groups

    @property
    def type(self):
        return self.node.type

    @property
    def inputs(self):
        return self.node.inputs


def _group_output(tree):
    outs = [n for n in tree.nodes if n.type == 'GROUP_OUTPUT']
    return next((n for n in outs if n.is_active_output), outs[0] if outs else None)


def _step(sock, groups):
    """One hop up a link from input socket ``sock``: (node, output socket, groups), the next input socket to
    follow (through reroutes and into or out of node groups), or None when unlinked."""
    if not sock.is_linked:
        return None
    link = sock.links[0]
    node, out = link.from_node, link.from_socket
    if node.type == 'REROUTE':
        return ("socket", node.inputs[0], groups)
    if node.type == 'GROUP' and node.node_tree is not None:
        inner = _group_output(node.node_tree)
        if inner is None:
            return None
        return ("socket", inner.inputs[list(node.outputs).index(out)], groups + (node,))
    if node.type == 'GROUP_INPUT':
        if not groups:
            return None
        outer = groups[-1]
        return ("socket", outer.inputs[list(node.outputs).index(out)], groups[:-1])
    return ("node", node, out, groups)


def _follow(sock, groups):
    """The node (a _Ref) whose output feeds input ``sock``, through reroutes and node groups (Blender 4.x has no
    inline_shader_nodes()); None if nothing does."""
    hop = _step(sock, groups)
    while hop is not None and hop[0] == "socket":
        hop = _step(hop[1], hop[2])
    return None if hop is None else _Ref(hop[1], hop[3])


def _socket(ref, name, problems):
    """A socket's value, through groups and reroutes, following an RGB or Value node; a texture or other node
    linked in falls back to the default of the socket it feeds."""
    sock, groups = ref.inputs[name], ref.groups
    while True:
        hop = _step(sock, groups)
        if hop is None:
            return sock.default_value
        if hop[0] == "socket":
            sock, groups = hop[1], hop[2]
            continue
        src = hop[1]
        if src.type in {'RGB', 'VALUE'}:
            return src.outputs[0].default_value
        problems.append(f"{src.bl_label} node into '{name}' is not supported yet: its socket value is used")
        return ref.inputs[name].default_value


def _rgb(node, name, problems):
    return np.clip(_finite_rgb(_socket(node, name, problems)), 0.0, None)


def _value(node, name, problems, fallback=0.0):
    v = float(_socket(node, name, problems))
    if not math.isfinite(v):
        problems.append(f"'{name}' is not a finite number: {fallback} is used")
        return fallback
    return v


def _closure(ref, problems, depth):
    if depth > 64:
        problems.append("shader graph too deep: cut")
        return Closure()
    node, kind = ref.node, ref.type
    if kind == 'BSDF_DIFFUSE':
        if _value(ref, "Roughness", problems) > 0.0:
            problems.append("Diffuse BSDF roughness (Oren-Nayar) not modelled yet: rendered Lambertian")
        return Closure(albedo=np.clip(_rgb(ref, "Color", problems), 0, 1))
    if kind == 'EMISSION':
        return Closure(emission=_rgb(ref, "Color", problems) * max(_value(ref, "Strength", problems), 0.0))
    if kind == 'BSDF_GLOSSY':
        color = np.clip(_rgb(ref, "Color", problems), 0, 1)
        _warn_anisotropy(ref, problems)
        return Closure(metal_f0=color, metal_f90=color, metal_alpha=_alpha(ref, problems),
                       metal_multiscatter=_multiscatter(node))
    if kind in {'BSDF_GLASS', 'BSDF_REFRACTION'}:
        if kind == 'BSDF_REFRACTION':
            problems.append("Refraction BSDF rendered as Glass (its reflection is kept)")
        return Closure(glass_tint=np.clip(_rgb(ref, "Color", problems), 0, 1), glass_alpha=_alpha(ref, problems),
                       glass_eta=_ior(ref, "IOR", problems), glass_multiscatter=_multiscatter(node))
    if kind == 'BSDF_TRANSPARENT':
        return Closure(transparent=np.clip(_rgb(ref, "Color", problems), 0, 1))
    if kind == 'BSDF_PRINCIPLED':
        return _principled(ref, problems)
    if kind == 'ADD_SHADER':
        return _linked(ref, 0, problems, depth).plus(_linked(ref, 1, problems, depth), problems)
    if kind == 'MIX_SHADER':
        fac = min(max(_value(ref, "Fac", problems), 0.0), 1.0)
        a = _linked(ref, 1, problems, depth).scaled(1.0 - fac)
        return a.plus(_linked(ref, 2, problems, depth).scaled(fac), problems)
    problems.append(f"{node.bl_label} node is not supported yet: rendered as diffuse grey 0.8")
    return Closure(albedo=np.array(DEFAULT_ALBEDO))


def _linked(ref, index, problems, depth):
    source = _follow(ref.inputs[index], ref.groups)
    if source is None:
        return Closure()
    return _closure(source, problems, depth + 1)


def _alpha(node, problems):
    r = min(max(_value(node, "Roughness", problems), 0.0), 1.0)
    return r * r


def _ior(node, name, problems):
    ior = _value(node, name, problems, fallback=1.5)
    if ior <= 0.0:
        problems.append(f"IOR {ior} is not positive: 1.5 is used")
        return 1.5
    return ior


def _multiscatter(node):
    """1.0 for Multiscatter GGX (the default of the Glossy and Principled BSDFs since Blender 4.0), 0.0 for GGX;
    Beckmann and Ashikhmin-Shirley render as GGX of the same roughness."""
    return 1.0 if getattr(node, "distribution", "MULTI_GGX") == 'MULTI_GGX' else 0.0


def _warn_anisotropy(node, problems):
    if "Anisotropy" in node.inputs and abs(_value(node, "Anisotropy", problems)) > 0.0:
        problems.append("anisotropic roughness not modelled yet: rendered isotropic")


def _principled(node, problems):
    dropped = [label for label, sock in (("sheen", "Sheen Weight"), ("subsurface", "Subsurface Weight"),
                                         ("thin film", "Thin Film Thickness"))
               if sock in node.inputs and _value(node, sock, problems) > 0.0]
    if dropped:
        problems.append(f"Principled BSDF {', '.join(dropped)} not modelled yet: dropped")
    _warn_anisotropy(node, problems)
    coat = min(max(_value(node, "Coat Weight", problems), 0.0), 1.0) if "Coat Weight" in node.inputs else 0.0
    if "Normal" in node.inputs and node.inputs["Normal"].is_linked:
        problems.append("Principled BSDF normal input (normal or bump map) not modelled yet: the mesh's shading "
                        "normal is used")
    if coat > 0.0 and node.inputs["Coat Normal"].is_linked:
        problems.append("Principled BSDF coat normal not modelled yet: the surface's normal is used")
    return _principled_closure(
        coat=coat, coat_roughness=min(max(_value(node, "Coat Roughness", problems), 0.0), 1.0) if coat else 0.03,
        coat_ior=_ior(node, "Coat IOR", problems) if coat else 1.5,
        coat_tint=np.clip(_rgb(node, "Coat Tint", problems), 0, 1) if coat else np.ones(3),
        multiscatter=_multiscatter(node.node),
        base=np.clip(_rgb(node, "Base Color", problems), 0, 1),
        metallic=min(max(_value(node, "Metallic", problems), 0.0), 1.0),
        roughness=min(max(_value(node, "Roughness", problems), 0.0), 1.0),
        ior=_ior(node, "IOR", problems),
        level=max(_value(node, "Specular IOR Level", problems), 0.0),
        tint=np.clip(_rgb(node, "Specular Tint", problems), 0, 1),
        transmission=min(max(_value(node, "Transmission Weight", problems), 0.0), 1.0),
        alpha=min(max(_value(node, "Alpha", problems, fallback=1.0), 0.0), 1.0),
        emission=_rgb(node, "Emission Color", problems) * max(_value(node, "Emission Strength", problems), 0.0))


def _principled_closure(base, metallic, roughness, ior, level, tint, transmission, alpha, emission,
                        multiscatter=0.0, coat=0.0, coat_roughness=0.03, coat_ior=1.5, coat_tint=(1.0, 1.0, 1.0)):
    """Cycles' Principled v2 split into lobes. Specular IOR Level l scales the normal-incidence reflectance
    F0 = ((ior - 1) / (ior + 1))^2 by 2 l, and the layer's IOR is the one with that F0 (l = 0.5: the IOR itself).
    The base keeps its IOR under a coat (taking it relative to the coat made the coated sphere 1-3 % off Cycles;
    kept as is, 0.5 %: measured in tests/addon/test_principled_cycles.py)."""
    base, tint = np.asarray(base, np.float64), np.asarray(tint, np.float64)
    a = roughness * roughness
    f0 = ((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * level
    f0 = min(f0, 0.999)
    sqrt_f0 = math.sqrt(f0)
    layer_eta = (1.0 + sqrt_f0) / (1.0 - sqrt_f0) if f0 > 0 else 1.0
    if ior < 1.0 and f0 > 0:
        layer_eta = 1.0 / layer_eta
    w_base = (1.0 - metallic) * (1.0 - transmission)
    return Closure(
        albedo=base * w_base * alpha,
        specular_tint=(tint * w_base * alpha) if f0 > 0 else np.zeros(3), specular_alpha=a, specular_eta=layer_eta,
        specular_multiscatter=multiscatter, metal_multiscatter=multiscatter,
        metal_f0=base * metallic * alpha, metal_f90=tint * metallic * alpha, metal_alpha=a,
        glass_tint=base * (1.0 - metallic) * transmission * alpha, glass_alpha=a, glass_eta=ior,
        glass_multiscatter=multiscatter,
        transparent=np.full(3, 1.0 - alpha), emission=np.asarray(emission, np.float64),
        coat=np.full(3, coat * alpha), coat_tint=np.asarray(coat_tint, np.float64) * coat * alpha,
        coat_alpha=coat_roughness * coat_roughness, coat_eta=coat_ior, coat_multiscatter=multiscatter)
