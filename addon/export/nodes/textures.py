"""Texture nodes: Image Texture (Flat, Box, Sphere, Tube projections; UDIM tiles; image sequences), each image
read once per image and frame (ImageCache).

Texels come from ``image.pixels.foreach_get`` (rows bottom to top, as the core reads them), and are stored as
Cycles stores them when it loads the image (intern/cycles/scene/image.cpp, blender/image.cpp, colorspace.cpp;
each rule measured bit for bit against Cycles' texel values on the flat-lit rig):

- 8-bit sRGB (and 8-bit Linear Rec.709) images stay bytes: straight alpha is associated in the byte domain,
  rgb = floor(rgb8 * a8 / 255), in the stored (sRGB-encoded) space; the core decodes sRGB after interpolation.
- 8-bit images in any other colour space of Blender's OCIO config (ACEScg, Linear Rec.2020, AgX Log, Filmic Log,
  Linear CIE-XYZ D65, camera log curves...) become half floats at load: rgb = half(rgb8/255 * a8/255) (straight
  alpha associated as floats), then un-premultiplied, converted to scene linear by Blender's own OCIO
  (``to_scene_linear``), premultiplied again and rounded to half — conversion before interpolation. The two half
  roundings matter: a log curve turns half's 5e-4 input steps into 4 % (AgX Log) output differences.
- 8-bit Premultiplied images: Cycles of Blender 5.2 and later reads the bytes as they are; the Cycles of 4.2, 4.5
  and 5.0 associates them again, as straight ones (measured; 5.1 not measured, taken as 5.0).
- Float images need nothing: Blender converts a float image to scene linear when it loads it, so
  ``image.pixels`` already holds what Cycles renders; straight alpha is premultiplied.
- Non-Color, Channel Packed and None are never associated (None reads alpha 1).

UDIM images (source 'TILED') are read tile by tile from their files (the ``<UDIM>`` token of the path replaced
by each tile number of ``image.tiles``); sequences (source 'SEQUENCE') read the frame Blender's image user picks
for the scene frame (start, offset, duration, cyclic: BKE_image_user_frame_get's rule), from the file whose
trailing frame digits are replaced by it. A missing or unreadable image reads magenta with one warning naming
the file.
"""
import numpy as np

from ....engine_core import Image, TiledImage, expr as E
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


def _premultiplied_bytes_reassociated():
    """Does this Blender's Cycles associate alpha of 8-bit Premultiplied images again (as straight)? (module doc)"""
    import bpy
    return bpy.app.version < (5, 2)


def _half(x):
    return np.asarray(x, np.float32).astype(np.float16).astype(np.float32)


def byte_texels(px, space, alpha_mode, is_data, warn):
    """Texels (H, W, 4) float32 and the ``srgb`` flag of an 8-bit image's pixels ``px`` (H, W, 4: byte / 255),
    as Cycles stores them at load (module doc)."""
    b = np.round(np.clip(px, 0.0, 1.0) * 255.0)
    if alpha_mode == 'NONE':
        b[..., 3] = 255.0
    associate = not is_data and (alpha_mode == 'STRAIGHT'
                                 or alpha_mode == 'PREMUL' and _premultiplied_bytes_reassociated())
    if is_data or space in SRGB_SPACES or space in LINEAR_SPACES:          # kept as bytes
        if associate:
            b[..., :3] = np.floor(b[..., :3] * b[..., 3:4] / 255.0)
        return (b / 255.0).astype(np.float32), (not is_data and space in SRGB_SPACES)
    # any other colour space: half floats, converted to scene linear at load
    a = _half(b[..., 3] / 255.0)
    rgb = _half(b[..., :3] / 255.0 * (b[..., 3:4] / 255.0)) if associate else _half(b[..., :3] / 255.0)
    partial = ((a > 0.0) & (a != 1.0))[..., None]
    straight = np.where(partial, rgb / np.where(partial, a[..., None], 1.0), rgb)
    linear = to_scene_linear(straight, space)
    if linear is None:
        warn(f"colour space '{space}' could not be converted: read as sRGB")
        return (b / 255.0).astype(np.float32), True
    linear = np.nan_to_num(linear, nan=0.0, posinf=0.0, neginf=0.0)
    linear = np.where(partial, linear * a[..., None], linear)
    texels = np.empty(b.shape, np.float32)
    texels[..., :3] = _half(linear)
    texels[..., 3] = a
    return texels, False


def image_user_frame(image_user, scene_frame):
    """The frame of a sequence an image user shows at ``scene_frame`` (Blender's BKE_image_user_frame_get)."""
    length = image_user.frame_duration
    if length == 0:
        return 0
    frame = scene_frame - image_user.frame_start + 1
    if image_user.use_cyclic:
        frame %= length
        if frame == 0:
            frame = length
    frame = min(max(frame, 0), length)
    return frame + image_user.frame_offset


def _sequence_path(filepath, frame):
    """``filepath`` with its last run of digits (in the file name) replaced by ``frame``, zero-padded alike."""
    import os
    import re
    head, name = os.path.split(filepath)
    matches = list(re.finditer(r"\d+", name))
    if not matches:
        return None
    m = matches[-1]
    digits = str(frame).zfill(len(m.group()))
    return os.path.join(head, name[:m.start()] + digits + name[m.end():])


class ImageCache:
    """Core Images of the Blender images the materials use, read once each (keyed by image and frame)."""

    def __init__(self, report, frame=None):
        self.report = report
        self.frame = frame            # the scene frame (sequences); None: the current scene's
        self.images = {}

    def get(self, b_image, problems, image_user=None):
        if b_image is None:
            return None
        frame = None
        if b_image.source == 'SEQUENCE':
            frame = self._sequence_frame(image_user)
        key = (b_image.as_pointer(), frame)
        if key not in self.images:
            self.images[key] = self._read_any(b_image, problems, frame)
        image = self.images[key]
        if image is None:
            problems.append(f"image '{b_image.name}' ({b_image.filepath or 'no file'}) is missing or unreadable: "
                            "magenta is rendered, as Cycles does")
        return image

    def _sequence_frame(self, image_user):
        import bpy
        scene_frame = self.frame if self.frame is not None else bpy.context.scene.frame_current
        if image_user is None:
            return scene_frame
        return image_user_frame(image_user, scene_frame)

    def _read_any(self, b_image, problems, frame):
        source = b_image.source
        if source == 'TILED':
            return self._read_tiled(b_image, problems)
        if source == 'SEQUENCE':
            path = _sequence_path(_abspath(b_image.filepath), frame)
            if path is None:
                return None
            return _read_file(path, b_image, problems)
        if source not in {'FILE', 'GENERATED'}:
            problems.append(f"image '{b_image.name}': source {source} is not supported yet: its first "
                            "frame is read")
        return _read(b_image, problems)

    def _read_tiled(self, b_image, problems):
        path = _abspath(b_image.filepath)
        tiles = {}
        for tile in b_image.tiles:
            number = int(tile.number)
            image = None
            if "<UDIM>" in path:
                image = _read_file(path.replace("<UDIM>", f"{number:04d}"), b_image, problems)
            elif "<UVTILE>" in path:
                u, v = (number - 1001) % 10, (number - 1001) // 10
                image = _read_file(path.replace("<UVTILE>", f"u{u + 1}_v{v + 1}"), b_image, problems)
            if image is None:
                problems.append(f"image '{b_image.name}': UDIM tile {number} is missing or unreadable: magenta "
                                "is rendered there")
                continue
            tiles[number] = image
        if not tiles:
            return None
        return TiledImage(name=b_image.name, tiles=tiles)


def _abspath(filepath):
    import bpy
    return bpy.path.abspath(filepath) if filepath else ""


def _read_file(path, like, problems):
    """The Image of the file ``path`` read with the colour space and alpha mode of Blender image ``like``."""
    import os

    import bpy
    if not path or not os.path.isfile(path):
        return None
    try:
        tmp = bpy.data.images.load(path, check_existing=False)
    except RuntimeError:
        return None
    try:
        tmp.colorspace_settings.name = like.colorspace_settings.name
        tmp.alpha_mode = like.alpha_mode
        image = _read(tmp, problems)
        if image is not None:
            image.name = like.name
        return image
    finally:
        bpy.data.images.remove(tmp)


def _read(b_image, problems):
    """The Image of a single-frame Blender image (module doc), or None when it has no pixels."""
    try:
        w, h = b_image.size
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
    packed = is_data or alpha_mode in {'CHANNEL_PACKED', 'NONE'}
    if not b_image.is_float:
        def warn(message):
            problems.append(f"image '{b_image.name}': {message}")
        texels, srgb = byte_texels(texels, space, alpha_mode, is_data, warn)
        return Image(name=b_image.name, texels=texels, srgb=srgb, is_data=packed)
    if alpha_mode == 'NONE':                     # float images are scene linear already (module doc)
        texels[..., 3] = 1.0
    if alpha_mode == 'STRAIGHT' and not packed:
        texels[..., :3] *= texels[..., 3:4]
    return Image(name=b_image.name, texels=texels, srgb=False, is_data=packed)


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
    projection = node.projection
    # unlinked: the UV map, whatever the projection (Cycles' LINK_TEXTURE_UV default)
    vector = compiler.input(ref, "Vector", 'VECTOR') if vector_sock.is_linked else uv(compiler)
    if node.image is None:                  # Cycles renders a node without an image magenta, alpha 1 (measured)
        compiler.warn(f"Image Texture node '{node.name}' has no image: magenta is rendered, as Cycles does")
        return E.const((1.0, 0.0, 1.0) if out.name == "Color" else 1.0, 3 if out.name == "Color" else 1)
    image = (compiler.images.get(node.image, compiler.problems, getattr(node, "image_user", None))
             if compiler.images is not None else None)
    unassociate = node.outputs["Alpha"].is_linked
    settings = dict(image=image, interpolation=node.interpolation, extension=node.extension,
                    unassociate=unassociate)
    if projection == 'BOX':
        compiler.need("instances")
        normal = E.apply("input.object_normal", width=3)
        rgba = E.apply("tex.image_box", vector, normal, blend=float(node.projection_blend), width=4, **settings)
    else:
        if projection not in {'FLAT', 'SPHERE', 'TUBE'}:
            compiler.warn(f"Image Texture projection {projection} is not supported: Flat is used")
            projection = 'FLAT'
        rgba = E.apply("tex.image", vector, projection=projection, width=4, **settings)
    return E.rgb_of(rgba) if out.name == "Color" else E.channel(rgba, 3)
