"""The world -> a core World: a Background node's color x strength, or an Environment Texture (equirectangular
image) x strength, which the core importance-samples by luminance.

The Environment Texture's Vector input may be Texture Coordinate (Generated or Object: the ray direction, as
Cycles reads them in the world) through any chain of Mapping nodes (Point, Texture, Vector, Normal; rotation and
scale with unlinked inputs): a linear map of the lookup direction, which the core's importance sampling follows
(engine_core/lights/world.py). Mapping's Location is no direction transform: ignored with a warning.

Fallbacks, one warning each: another node than Background: black; a node other than RGB or Environment Texture
into the color: the socket's color; any other Vector input into the Environment Texture: ignored; a mirror-ball
projection: not supported, the socket's color; no image: the socket's color; an image without pixels (missing
file): magenta (1, 0, 1), as Cycles renders it. Colour spaces as for Image Textures (nodes/textures.py).
"""
import numpy as np

MAGENTA = (1.0, 0.0, 1.0)
LINEAR_SPACES = {"Linear Rec.709", "Linear", "Scene Linear", "Non-Color"}     # byte values used as they are


def export_world(b_world, report):
    """(radiance (3,) float64, image (H, W, 3) float64 or None) for the core's world light."""
    from ...engine_core import build_world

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
                return build_world(np.zeros(3), image * strength, _vector_map(b_world, src, report))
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
    if b_image.is_float or b_image.colorspace_settings.is_data or space in LINEAR_SPACES:
        return rgb                                # float images are scene linear once Blender has loaded them
    if space == "sRGB":
        return srgb_to_linear(rgb)                # byte images hand out encoded values
    from .nodes.textures import to_scene_linear
    linear = to_scene_linear(rgb, space)
    if linear is None:
        report.warn(f"World '{name}': image color space '{space}' could not be converted: used as linear")
        return rgb
    return np.nan_to_num(linear, nan=0.0, posinf=0.0, neginf=0.0)


def _linked(sock):
    """The (node, output socket) feeding input ``sock`` through reroutes, or None (unlinked or muted link)."""
    while sock.is_linked:
        link = sock.links[0]
        if getattr(link, "is_muted", False) or not getattr(link, "is_valid", True):
            return None
        node = link.from_node
        if node.type != 'REROUTE':
            return node, link.from_socket
        sock = node.inputs[0]
    return None


def euler_xyz(angles):
    """Blender's XYZ Euler rotation matrix (x applied first): Rz Ry Rx."""
    (cx, cy, cz), (sx, sy, sz) = np.cos(angles), np.sin(angles)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def mapping_linear(vector_type, location, rotation, scale):
    """(A (3, 3), t (3,)): Blender's Mapping node as out = A v + t (Point: R S v + L; Texture: S^-1 R^T (v - L);
    Vector: R S v; Normal: R S^-1 v, normalised afterwards, which a direction lookup ignores)."""
    r = euler_xyz(np.asarray(rotation, np.float64))
    s = np.asarray(scale, np.float64)
    inv_s = np.where(s != 0.0, 1.0 / np.where(s != 0.0, s, 1.0), 0.0)     # Cycles' safe division: 0
    location = np.asarray(location, np.float64)
    if vector_type == 'TEXTURE':
        a = inv_s[:, None] * r.T
        return a, -(a @ location)
    if vector_type == 'NORMAL':
        return r * inv_s[None, :], np.zeros(3)
    if vector_type == 'VECTOR':
        return r * s[None, :], np.zeros(3)
    return r * s[None, :], location


def _vector_map(b_world, env_node, report):
    """The linear map of lookup directions that the Environment Texture's Vector input applies, or None."""
    name = b_world.name
    a = np.eye(3)
    hop = _linked(env_node.inputs["Vector"])
    while hop is not None:
        node, out = hop
        if node.type == 'MAPPING' and getattr(node, "mute", False):     # muted: passes its Vector through
            hop = _linked(node.inputs["Vector"])
            continue
        if node.type == 'MAPPING':
            settings = {}
            for key in ("Location", "Rotation", "Scale"):
                sock = node.inputs.get(key)
                if sock is None:                               # Vector/Normal types hide Location
                    settings[key] = (0.0, 0.0, 0.0) if key != "Scale" else (1.0, 1.0, 1.0)
                    continue
                if sock.is_linked:
                    report.warn(f"World '{name}': a linked {key} input of the Mapping node is not supported yet: "
                                "its own value is used")
                settings[key] = tuple(sock.default_value)
            linear, offset = mapping_linear(node.vector_type, settings["Location"], settings["Rotation"],
                                            settings["Scale"])
            if np.any(np.abs(offset) > 1e-12):
                report.warn(f"World '{name}': the Mapping node's Location moves the world's lookup point, which is "
                            "no direction transform: ignored")
            a = a @ linear
            hop = _linked(node.inputs["Vector"])
            continue
        if node.type == 'TEX_COORD' and out.name in {"Generated", "Object"}:
            if out.name == "Object" and getattr(node, "object", None) is not None:
                report.warn(f"World '{name}': Texture Coordinate's Object field is not supported in the world yet: "
                            "the direction itself is used")
            break
        report.warn(f"World '{name}': {node.bl_label} ({out.name}) into the Environment Texture's Vector is not "
                    "supported yet: the ray direction is used")
        return None
    if abs(np.linalg.det(a)) < 1e-12 or not np.all(np.isfinite(a)):
        report.warn(f"World '{name}': the Mapping before the Environment Texture is singular: ignored")
        return None
    return a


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
