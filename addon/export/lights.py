"""Light objects of the evaluated depsgraph -> the core's LightSet, in Cycles' units (as blender/light.cpp syncs them).

Blender's power P = color x energy x 2^exposure (x the blackbody color when "Temperature" is on) is converted to
the quantity Cycles renders with (engine_core.blender_light: I = P / 4pi, L = P / (4 pi^2 r^2), sun L = S / (pi
sin^2(angle / 2)), area L = P / (pi A)). Each instance (collection instances, particles) becomes one row with its
own world matrix, in world space (the core's prepare() rebases lights to the camera, as it does geometry).

Skipped, with one warning each: power <= 0 (Cycles disables zero-strength lights; negative light is not
modelled), area lights of zero size, lights whose node tree is not a plain Emission node. Portals emit nothing
and are skipped silently. Not modelled yet: light linking and shadow linking, per-light max bounces, caustics flags,
the diffuse/glossy/volume factors (EEVEE only), IES and textured light nodes. Ray visibility (camera, diffuse,
glossy), "Cast Shadow" and Cycles' per-light "Multiple Importance" are exported as flags for the estimator.
"""
import math

import numpy as np

from .. import compat
from ...engine_core import LIGHT_KINDS, LightSet, blender_light


def _node_factor(b_light, report):
    """(3,) multiplier from the light's node tree: Emission color x strength, or None to skip the light."""
    tree = compat.light_node_tree(b_light)            # no deprecated Light.use_nodes read on 5.2+
    if tree is None:
        return np.ones(3)
    keep = None
    if hasattr(b_light, "inline_shader_nodes"):
        keep = b_light.inline_shader_nodes()          # node groups flattened (5.0); keep the owner alive
        tree = keep.node_tree
    output = tree.get_output_node('CYCLES') or tree.get_output_node('ALL')
    surface = output.inputs.get("Surface") if output is not None else None
    if surface is None or not surface.is_linked:
        report.warn(f"Light '{b_light.name}': its node tree has no Surface output: light skipped")
        return None
    node = surface.links[0].from_node
    if node.type != 'EMISSION' or any(node.inputs[k].is_linked for k in ("Color", "Strength")):
        report.warn(f"Light '{b_light.name}': light nodes other than a plain Emission are not supported yet: "
                    "rendered with its color and power only")
        return np.ones(3)
    return np.array(tuple(node.inputs["Color"].default_value)[:3], np.float64) * \
        float(node.inputs["Strength"].default_value)


def blender_power(b_light):
    """(3,) Blender's color x energy x 2^exposure (x temperature color), in W (the sun: W/m^2)."""
    color = np.array(tuple(b_light.color)[:3], np.float64)
    if getattr(b_light, "use_temperature", False):
        color = color * np.array(tuple(b_light.temperature_color)[:3], np.float64)
    return color * float(b_light.energy) * 2.0 ** float(getattr(b_light, "exposure", 0.0))


def _light_row(b_obj, b_light, matrix, report):
    """One-row LightSet for a light instance, or None (skipped, with a warning where Blender would render it)."""
    name = b_obj.name
    kind = b_light.type
    if kind not in LIGHT_KINDS:
        report.warn(f"Light '{name}': type {b_light.type} is not supported: skipped")
        return None
    cycles = getattr(b_light, "cycles", None)
    if kind == 'AREA' and cycles is not None and getattr(cycles, "is_portal", False):
        return None
    factor = _node_factor(b_light, report)
    if factor is None:
        return None
    power = blender_power(b_light) * factor
    if not (np.all(np.isfinite(power)) and power.max() > 0.0) or float(b_light.energy) <= 0.0:
        report.warn(f"Light '{name}': power {float(b_light.energy):g} (color x strength {power.max():g}) "
                    "is not positive: skipped")
        return None
    m = np.array(matrix, np.float64)
    normalize = bool(getattr(b_light, "normalize", True))
    kw = {}
    if kind in ('POINT', 'SPOT'):
        kw.update(radius=max(float(b_light.shadow_soft_size), 0.0),   # Cycles: not scaled by the object
                  soft_falloff=bool(getattr(b_light, "use_soft_falloff", True)))
        if kind == 'SPOT':
            kw.update(spot_size=float(b_light.spot_size), spot_blend=float(b_light.spot_blend))
    elif kind == 'SUN':
        kw.update(sun_angle=min(max(float(b_light.angle), 0.0), math.pi))
    else:
        kw.update(shape=b_light.shape, size=float(b_light.size), size_y=float(b_light.size_y),
                  spread=float(b_light.spread))
    row = blender_light(kind, power, m, normalize=normalize, name=name, **kw)
    if kind == 'AREA' and not row.area[0] > 0.0:
        report.warn(f"Light '{name}': area light of zero size emits nothing (as in Cycles): skipped")
        return None
    return row


def export_lights(b_depsgraph, report):
    """Every light instance of the evaluated depsgraph as a LightSet in world space (rows in depsgraph order)."""
    rows = []
    for inst in b_depsgraph.object_instances:
        b_obj = inst.object
        if b_obj.type != 'LIGHT' or (not inst.is_instance and not inst.show_self):
            continue
        row = _light_row(b_obj, b_obj.data, inst.matrix_world, report)
        if row is None:
            continue
        row.visible_camera[:] = bool(getattr(b_obj, "visible_camera", True))
        row.visible_diffuse[:] = bool(getattr(b_obj, "visible_diffuse", True))
        row.visible_glossy[:] = bool(getattr(b_obj, "visible_glossy", True))
        row.cast_shadow[:] = bool(getattr(b_obj.data, "use_shadow", True))
        cycles = getattr(b_obj.data, "cycles", None)
        row.use_mis[:] = bool(getattr(cycles, "use_multiple_importance_sampling", True))
        rows.append(row)
    return LightSet.concatenate(rows)
