"""The world -> a core World: a Background node's color x strength, or an Environment Texture (equirectangular
image) x strength, which the core importance-samples by luminance.

Fallbacks, one warning each: another node than Background: black; a node other than RGB or Environment Texture
into the color: the socket's color; a Vector input into the Environment Texture (mapping): ignored; a mirror-ball
projection: not supported, the socket's color; no image: the socket's color; an image without pixels (missing
file): magenta (1, 0, 1), as Cycles renders it; a color space other than sRGB or linear: the values as they are.
"""
import numpy as np

MAGENTA = (1.0, 0.0, 1.0)
LINEAR_SPACES = {"Linear Rec.709", "Linear", "Linear CIE-XYZ E", "Scene Linear", "Linear Rec.2020", "Non-Color"}


def export_world(b_world, report):
    """(radiance (3,) float64, image (H, W, 3) float64 or None) for the core's world light."""
    from ...engine_core.lights.world import build_world

    if b_world is None:
        return build_world(np.zeros(3))
    if hasattr(b_world, "inline_shader_nodes"):
        keep = b_world.inline_shader_nodes()
        tree = keep.node_tree
    else:
        tree = b_world.node_tree if b_world.use_nodes else None
    if tree is None:
        return build_world(_finite(b_world.color))
    output = tree.get_output_node('CYCLES') or tree.get_output_node('ALL')
    surface = output.inputs.get("Surface") if output is not None else None
    if surface is None or not surface.is_linked:
        return build_world(np.zeros(3))
    node = surface.links[0].from_node
    if node.type != 'BACKGROUND':
        report.warn(f"World '{b_world.name}': {node.bl_label} node is not supported yet: world rendered black")
        return build_world(np.zeros(3))
    strength = float(node.inputs["Strength"].default_value)
    strength = strength if np.isfinite(strength) else 0.0
    color = node.inputs["Color"]
    if color.is_linked:
        src = color.links[0].from_node
        if src.type == 'RGB':
            return build_world(_finite(src.outputs[0].default_value) * strength)
        if src.type == 'TEX_ENVIRONMENT':
            image = _environment_image(b_world, src, color, report)
            if image is not None:
                return build_world(np.zeros(3), image * strength)
        else:
            report.warn(f"World '{b_world.name}': {src.bl_label} into Background Color is not supported yet: "
                        "the socket's color is used")
    return build_world(_finite(color.default_value) * strength)


def _finite(rgb):
    value = np.array(tuple(rgb)[:3], np.float64)
    return np.maximum(np.nan_to_num(value, nan=0.0, posinf=0.0, neginf=0.0), 0.0)


def _environment_image(b_world, node, color_socket, report):
    """Linear RGB texels (H, W, 3), row 0 at the top, or None to fall back to the socket color."""
    name = b_world.name
    if node.projection != 'EQUIRECTANGULAR':
        report.warn(f"World '{name}': {node.projection} projection is not supported yet: the socket's color is used")
        return None
    if node.inputs["Vector"].is_linked:
        report.warn(f"World '{name}': a Vector (mapping) into the Environment Texture is not supported yet: ignored")
    b_image = node.image
    if b_image is None:
        report.warn(f"World '{name}': Environment Texture without an image: the socket's color is used")
        return None
    w, h = b_image.size
    if w * h == 0 or not b_image.has_data and not _try_load(b_image):
        report.warn(f"World '{name}': image '{b_image.name}' has no pixels (missing file?): rendered magenta")
        return np.broadcast_to(np.array(MAGENTA), (1, 2, 3)).copy()
    w, h = b_image.size
    pixels = np.empty(w * h * b_image.channels, np.float32)
    b_image.pixels.foreach_get(pixels)
    rgba = pixels.reshape(h, w, b_image.channels)[::-1].astype(np.float64)   # Blender's rows run bottom up
    rgb = rgba[..., :3] if b_image.channels >= 3 else np.repeat(rgba[..., :1], 3, axis=2)
    space = b_image.colorspace_settings.name
    if space == "sRGB" and not b_image.is_float:
        rgb = srgb_to_linear(rgb)                 # byte images hand out encoded values
    elif space not in LINEAR_SPACES and space != "sRGB":
        report.warn(f"World '{name}': image color space '{space}' is not converted yet: used as linear")
    return rgb


def _try_load(b_image):
    try:
        b_image.reload()
        return b_image.has_data and b_image.size[0] * b_image.size[1] > 0
    except RuntimeError:
        return False


def srgb_to_linear(c):
    """The sRGB transfer function inverted (IEC 61966-2-1)."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((np.maximum(c, 0.0) + 0.055) / 1.055) ** 2.4)
