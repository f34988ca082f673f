"""The world -> a constant background radiance (3,) float64 (color x strength of its Background node)."""
import numpy as np


def export_world(b_world, report):
    if b_world is None:
        return np.zeros(3)
    tree = None
    keep = None
    if hasattr(b_world, "inline_shader_nodes"):
        keep = b_world.inline_shader_nodes()
        tree = keep.node_tree
    elif b_world.use_nodes:
        tree = b_world.node_tree
    if tree is None:
        return np.maximum(np.nan_to_num(np.array(tuple(b_world.color)[:3], np.float64)), 0.0)
    output = tree.get_output_node('CYCLES') or tree.get_output_node('ALL')
    surface = output.inputs.get("Surface") if output is not None else None
    if surface is None or not surface.is_linked:
        return np.zeros(3)
    node = surface.links[0].from_node
    if node.type != 'BACKGROUND':
        report.warn(f"World '{b_world.name}': {node.bl_label} node is not supported yet: world rendered black")
        return np.zeros(3)
    color = node.inputs["Color"]
    if color.is_linked:
        src = color.links[0].from_node
        if src.type == 'RGB':
            rgb = src.outputs[0].default_value
        else:
            report.warn(f"World '{b_world.name}': {src.bl_label} into Background Color is not supported yet: "
                        "the socket's color is used")
            rgb = color.default_value
    else:
        rgb = color.default_value
    strength = float(node.inputs["Strength"].default_value)
    value = np.array(tuple(rgb)[:3], np.float64) * strength
    return np.maximum(np.nan_to_num(value, nan=0.0, posinf=0.0), 0.0)
