"""Texture nodes: Image Texture (flat projection), its image read once per image and frame (ImageCache).

Texels come from ``image.pixels.foreach_get`` (rows bottom to top, as the core reads them). An 8-bit sRGB image
is kept sRGB-encoded and decoded after interpolation, as Cycles does; 8-bit images in Linear Rec.709 or Non-Color
are used as they are; 8-bit images in any other colour space of Blender's OCIO config (ACEScg, Linear Rec.2020,
AgX Log, Filmic Log, camera log curves...) are converted to scene linear at export by Blender's own OCIO
(``to_scene_linear``). Float images need nothing: Blender converts a float image to scene linear when it loads it,
so ``image.pixels`` already holds what Cycles renders (measured for ACEScg, Linear Rec.2020, AgX Log, Filmic Log,
Linear CIE-XYZ D65, Non-Color: identical to Cycles' texel values). Straight alpha is premultiplied
in the stored space (Cycles associates alpha at load); Non-Color, Channel Packed and None are never associated
(None reads alpha 1). A missing or unreadable image reads magenta with one warning naming the file.
"""
import numpy as np

from ....engine_core.nodes import expr as E
from ....engine_core.nodes.textures import Image
from . import handler
from .inputs import uv

LINEAR_SPACES = {"Linear Rec.709", "Linear", "Linear BT.709", "scene_linear", "Linear Rec.709 (sRGB)"}
SRGB_SPACES = {"sRGB", "sRGB EOTF"}
SCENE_LINEAR = "Linear Rec.709"          # the scene_linear role of Blender's config (4.x and 5.x)


def to_scene_linear(rgb, space):
    """Colours ``rgb`` (..., 3) encoded in colour space ``space`` -> scene linear, by Blender's own OCIO, or None
    when Blender cannot convert them.

    How: the values are stored in a packed float image tagged scene linear; re-tagging it ``space`` makes Blender
    reload the packed pixels as ``space`` and convert them to scene linear with the OCIO processor of its config,
    the one Cycles applies to byte images at load. Exact for any transform of the config (matrices, log curves,
    LUTs), no dependency; costs one in-memory EXR of the values."""
    import bpy

    rgb = np.asarray(rgb, np.float32)
    flat = rgb.reshape(-1, 3)
    n = len(flat)
    if n == 0:
        return rgb.astype(np.float64)
    w = min(n, 4096)
    h = -(-n // w)
    px = np.ones((h * w, 4), np.float32)
    px[:n, :3] = flat
    img = bpy.data.images.new("kajiya_colorspace", w, h, alpha=True, float_buffer=True)
    try:
        img.colorspace_settings.name = SCENE_LINEAR
        img.pixels.foreach_set(px.ravel())
        img.pack()
        img.colorspace_settings.name = space
        if img.colorspace_settings.name != space:
            return None
        out = np.empty(h * w * 4, np.float32)
        img.pixels.foreach_get(out)
    except (RuntimeError, TypeError, ValueError):
        return None
    finally:
        bpy.data.images.remove(img)
    return out.reshape(-1, 4)[:n, :3].astype(np.float64).reshape(rgb.shape)


class ImageCache:
    """Core Images of the Blender images the materials use, read once each (keyed by image and frame)."""

    def __init__(self, report):
        self.report = report
        self.images = {}

    def get(self, b_image, problems):
        if b_image is None:
            return None
        key = b_image.as_pointer()
        if key not in self.images:
            self.images[key] = self._read(b_image, problems)
        image = self.images[key]
        if image is None:
            problems.append(f"image '{b_image.name}' ({b_image.filepath or 'no file'}) is missing or unreadable: "
                            "magenta is rendered, as Cycles does")
        return image

    def _read(self, b_image, problems):
        if b_image.source not in {'FILE', 'GENERATED'}:
            problems.append(f"image '{b_image.name}': source {b_image.source} is not supported yet: its first "
                            "frame or tile is read")
        try:
            w, h = b_image.size
            channels = b_image.channels
            if w == 0 or h == 0 or not b_image.has_data and not _load(b_image):
                return None
            w, h = b_image.size
            channels = b_image.channels
            flat = np.empty(w * h * channels, np.float32)
            b_image.pixels.foreach_get(flat)
        except (RuntimeError, ValueError):
            return None
        px = flat.reshape(h, w, channels)
        texels = np.empty((h, w, 4), np.float32)
        if channels >= 3:
            texels[..., :3] = px[..., :3]
        else:
            texels[..., :3] = px[..., :1]
        texels[..., 3] = px[..., 3] if channels == 4 else (px[..., 1] if channels == 2 else 1.0)
        space = b_image.colorspace_settings.name
        is_data = bool(b_image.colorspace_settings.is_data) or space == "Non-Color"
        alpha_mode = b_image.alpha_mode
        srgb = False
        if not is_data and not b_image.is_float:        # float images are scene linear already (module doc)
            if space in SRGB_SPACES:
                srgb = True
            elif space not in LINEAR_SPACES:
                linear = to_scene_linear(texels[..., :3], space)
                if linear is None:
                    problems.append(f"image '{b_image.name}': colour space '{space}' could not be converted: "
                                    "read as sRGB")
                    srgb = True
                else:
                    texels[..., :3] = np.nan_to_num(linear, nan=0.0, posinf=0.0, neginf=0.0)
        if alpha_mode == 'NONE':
            texels[..., 3] = 1.0
        packed = is_data or alpha_mode in {'CHANNEL_PACKED', 'NONE'}
        if alpha_mode == 'STRAIGHT' and not packed:
            texels[..., :3] *= texels[..., 3:4]
        return Image(name=b_image.name, texels=texels, srgb=srgb, is_data=packed)


def _load(b_image):
    """Ask Blender to load a file image's pixels (``has_data`` is False until something reads them)."""
    try:
        b_image.pixels[0]
    except (IndexError, RuntimeError):
        return False
    return bool(b_image.has_data) and b_image.size[0] > 0


@handler('TEX_IMAGE')
def image_texture(compiler, ref, out):
    node = ref.node
    vector_sock = node.inputs["Vector"]
    vector = compiler.input(ref, "Vector", 'VECTOR') if vector_sock.is_linked else uv(compiler)
    if node.projection != 'FLAT':
        compiler.warn(f"Image Texture projection {node.projection} is not supported yet: Flat is used")
    image = compiler.images.get(node.image, compiler.problems) if compiler.images is not None else None
    if node.image is None:                  # Cycles renders a node without an image magenta, alpha 1 (measured)
        compiler.warn(f"Image Texture node '{node.name}' has no image: magenta is rendered, as Cycles does")
        return E.const((1.0, 0.0, 1.0) if out.name == "Color" else 1.0, 3 if out.name == "Color" else 1)
    unassociate = node.outputs["Alpha"].is_linked
    rgba = E.apply("tex.image", vector, image=image, interpolation=node.interpolation, extension=node.extension,
                   unassociate=unassociate, width=4)
    return E.rgb_of(rgba) if out.name == "Color" else E.channel(rgba, 3)
