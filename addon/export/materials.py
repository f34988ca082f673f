"""Blender materials -> rows of Lambertian albedo and emitted radiance (core.Materials).

Modelled (v0): Diffuse BSDF (color), Emission (color x strength), Principled BSDF (base color as a Lambertian lobe,
emission color x strength), Add Shader, Mix Shader, with socket values taken from the socket itself or from an RGB
or Value node linked into it. Everything else falls back, with one warning per material:
  - no material / empty slot: Lambertian grey 0.8 (Blender's default surface is a Principled BSDF of base 0.8)
  - a material without nodes: its viewport Diffuse Color as a Lambertian albedo
  - a Principled BSDF's specular layer, metallic, transmission, coat, sheen or subsurface: dropped, base color kept
  - any other shader node: Lambertian grey 0.8
  - a texture or other node linked into a socket: the socket's own default value
"""
import math

import numpy as np

DEFAULT_ALBEDO = (0.8, 0.8, 0.8)


class MaterialTable:
    """Collects each distinct Blender material once and hands out its row."""

    def __init__(self, report):
        self.report = report
        self.rows = {}        # material name (None for "no material") -> row
        self.albedo, self.emission, self.names = [], [], []

    def row(self, b_mat):
        key = None if b_mat is None else b_mat.name_full
        if key not in self.rows:
            albedo, emission = convert_material(b_mat, self.report)
            self.rows[key] = len(self.albedo)
            self.albedo.append(albedo)
            self.emission.append(emission)
            self.names.append(key or "<none>")
        return self.rows[key]

    def to_core(self):
        from ...engine_core import Materials
        if not self.albedo:
            return Materials(albedo=np.zeros((0, 3)), emission=np.zeros((0, 3)))
        return Materials(albedo=np.array(self.albedo), emission=np.array(self.emission), names=list(self.names))


def _finite_rgb(value, fallback=(0.0, 0.0, 0.0)):
    rgb = np.array(tuple(value)[:3], np.float64)
    return rgb if np.all(np.isfinite(rgb)) else np.array(fallback, np.float64)


def _shader_tree(b_mat):
    """The material's node tree, node groups inlined on Blender 5.x; (tree, keepalive) or (None, None)."""
    if hasattr(b_mat, "inline_shader_nodes"):
        inlined = b_mat.inline_shader_nodes()
        return inlined.node_tree, inlined
    return b_mat.node_tree, None


def convert_material(b_mat, report):
    """(albedo (3,), emission (3,)) float64 for one material; problems go to report.warn()."""
    if b_mat is None:
        report.warn("Object without material: rendered as Lambertian grey 0.8")
        return np.array(DEFAULT_ALBEDO), np.zeros(3)
    name = b_mat.name_full
    tree, _keep = _shader_tree(b_mat)
    if tree is None:
        report.warn(f"Material '{name}' has no node tree: rendered with its viewport color as Lambertian albedo")
        return np.clip(_finite_rgb(b_mat.diffuse_color, DEFAULT_ALBEDO), 0, 1), np.zeros(3)
    output = tree.get_output_node('CYCLES') or tree.get_output_node('ALL')
    surface = output.inputs.get("Surface") if output is not None else None
    if surface is None or not surface.is_linked:
        return np.zeros(3), np.zeros(3)           # Blender renders an unconnected surface black
    problems = []
    albedo, emission = _closure(surface.links[0].from_node, problems, depth=0)
    for p in dict.fromkeys(problems):
        report.warn(f"Material '{name}': {p}")
    return np.clip(albedo, 0.0, 1.0), np.maximum(emission, 0.0)


def _socket(node, name, problems):
    """A socket's value, following an RGB or Value node; a texture or other link falls back to the default."""
    sock = node.inputs[name]
    if sock.is_linked:
        src = sock.links[0].from_node
        if src.type in {'RGB', 'VALUE'}:
            return src.outputs[0].default_value
        problems.append(f"{src.bl_label} node into '{name}' is not supported yet: its socket value is used")
    return sock.default_value


def _rgb(node, name, problems):
    return _finite_rgb(_socket(node, name, problems))


def _value(node, name, problems, fallback=0.0):
    v = float(_socket(node, name, problems))
    return v if math.isfinite(v) else fallback


def _closure(node, problems, depth):
    """(albedo, emission) of the shader closure produced by ``node``."""
    zero = np.zeros(3)
    if depth > 64:
        problems.append("shader graph too deep: cut")
        return zero, zero
    kind = node.type
    if kind == 'BSDF_DIFFUSE':
        if _value(node, "Roughness", problems) > 0.0:
            problems.append("Diffuse BSDF roughness (Oren-Nayar) not modelled yet: rendered Lambertian")
        return _rgb(node, "Color", problems), zero
    if kind == 'EMISSION':
        return zero, _rgb(node, "Color", problems) * _value(node, "Strength", problems)
    if kind == 'BSDF_PRINCIPLED':
        return _principled(node, problems)
    if kind == 'ADD_SHADER':
        a = _linked_closure(node.inputs[0], problems, depth)
        b = _linked_closure(node.inputs[1], problems, depth)
        return a[0] + b[0], a[1] + b[1]
    if kind == 'MIX_SHADER':
        fac = min(max(_value(node, "Fac", problems), 0.0), 1.0)
        a = _linked_closure(node.inputs[1], problems, depth)
        b = _linked_closure(node.inputs[2], problems, depth)
        return (1 - fac) * a[0] + fac * b[0], (1 - fac) * a[1] + fac * b[1]
    problems.append(f"{node.bl_label} node is not supported yet: rendered as Lambertian grey 0.8")
    return np.array(DEFAULT_ALBEDO), zero


def _linked_closure(sock, problems, depth):
    if not sock.is_linked:
        return np.zeros(3), np.zeros(3)
    return _closure(sock.links[0].from_node, problems, depth + 1)


def _principled(node, problems):
    albedo = _rgb(node, "Base Color", problems)
    emission = _rgb(node, "Emission Color", problems) * _value(node, "Emission Strength", problems)
    dropped = [label for label, sock in (("specular layer", "Specular IOR Level"), ("metallic", "Metallic"),
                                         ("transmission", "Transmission Weight"), ("coat", "Coat Weight"),
                                         ("sheen", "Sheen Weight"), ("subsurface", "Subsurface Weight"))
               if sock in node.inputs and _value(node, sock, problems) > 0.0]
    if dropped:
        problems.append(f"Principled BSDF {', '.join(dropped)} not modelled yet: rendered as Lambertian base color")
    return albedo, emission
