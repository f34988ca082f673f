"""Input kernels: what the hit point offers a shader (Cycles' Geometry, Texture Coordinate, UV Map, Attribute).

World space, meters; normals unit and facing the ray's side (context.py). A mesh without the named attribute
reads zeros, as Cycles does.
"""
import numpy as np

from .context import (RAY_CAMERA, RAY_DIFFUSE, RAY_GLOSSY, RAY_REFLECT, RAY_SHADOW, RAY_SINGULAR, RAY_TRANSMIT)
from .expr import kernel


def _hit_field(name):
    def read(ctx):
        return getattr(ctx, name)
    read.__doc__ = f"Geometry > {name.replace('_', ' ').title()}: context.HitContext.{name} at the hits."
    return read


for _op, _field in (("input.position", "position"), ("input.normal", "normal"), ("input.true_normal", "true_normal"),
                    ("input.incoming", "incoming"), ("input.backfacing", "backfacing")):
    kernel(_op, reads_hit=True)(_hit_field(_field))


@kernel("input.attribute", reads_hit=True)
def attribute(ctx, name, channels):
    """A per-corner attribute (colour attribute, UV map, float/vector attribute) interpolated at the hit: its
    first channel (channels = 1) or first three (3; a UV map's third is 0)."""
    value = ctx.corner_attribute(name, 3)
    return value[:, 0] if channels == 1 else value


@kernel("input.attribute_alpha", reads_hit=True)
def attribute_alpha(ctx, name):
    """The fourth channel of a colour attribute (1 where the mesh has none)."""
    if name not in (ctx.scene.attributes or {}):
        return np.ones(ctx.n)
    return ctx.corner_attribute(name, 4)[:, 3]


def _object_from_world(ctx):
    m = ctx.instance_field("object_from_world")                     # (N, 3, 4)
    return m[:, :, :3], m[:, :, 3]


@kernel("input.object", reads_hit=True)
def object_position(ctx):
    """Texture Coordinate > Object: the hit in the object's own space (meters of the unscaled object)."""
    def make():
        linear, offset = _object_from_world(ctx)
        return np.einsum("nij,nj->ni", linear, ctx.position) + offset
    return ctx.cached("object_P", make)


@kernel("input.generated", reads_hit=True)
def generated(ctx):
    """Texture Coordinate > Generated: the object-space hit mapped by the mesh's texture space (its bounding box
    by default) to [0, 1]^3: (P_object - (loc - size)) / (2 size)."""
    loc, size = ctx.instance_field("texspace_location"), ctx.instance_field("texspace_size")
    p = object_position(ctx)
    size = np.where(np.abs(size) > 1e-12, size, 1.0)
    return (p - (loc - size)) / (2.0 * size)


@kernel("input.object_normal", reads_hit=True)
def object_normal(ctx):
    """Texture Coordinate > Normal: the shading normal in object space (the normal transform), unit."""
    linear, _ = _object_from_world(ctx)
    # normals map by the inverse transpose of world_from_object, i.e. the transpose of object_from_world
    n = np.einsum("nji,nj->ni", np.linalg.inv(linear), ctx.normal)
    length = np.sqrt(np.einsum("ij,ij->i", n, n))
    return n / np.where(length > 0.0, length, 1.0)[:, None]


@kernel("input.reflection", reads_hit=True)
def reflection(ctx):
    """Texture Coordinate > Reflection: wo mirrored about the shading normal, world space."""
    n, wo = ctx.normal, ctx.incoming
    return 2.0 * np.einsum("ij,ij->i", n, wo)[:, None] * n - wo


def _camera_space(ctx):
    """The hits in Blender's camera space (x right, y up, the view along -z; meters, scale removed)."""
    m = np.asarray(ctx.scene.camera.world_from_camera, np.float64)
    return (ctx.position - m[:3, 3]) @ m[:3, :3]


@kernel("input.camera", reads_hit=True)
def camera_position(ctx):
    """Texture Coordinate > Camera: the hit in Cycles' camera space, Blender's with z negated (z > 0 in front)."""
    return _camera_space(ctx) * np.array([1.0, 1.0, -1.0])


@kernel("input.window", reads_hit=True)
def window(ctx):
    """Texture Coordinate > Window: where the hit projects on the image, (0, 0) its bottom-left corner and (1, 1)
    its top right (the camera's whole frame, shift included), z = 0. Perspective: the image-plane point
    (x, y) / -z; orthographic: (x, y) in meters. Panoramic cameras: (0, 0, 0) (not modelled)."""
    cam = ctx.scene.camera
    if cam.panorama:
        return np.zeros((ctx.n, 3))
    p = _camera_space(ctx)
    if not cam.orthographic:
        depth = -p[:, 2]
        p = p / np.where(np.abs(depth) > 0.0, depth, 1e-30)[:, None]
    x0, x1, y0, y1 = cam.frame
    return np.stack([(p[:, 0] - x0) / (x1 - x0), (p[:, 1] - y0) / (y1 - y0), np.zeros(ctx.n)], axis=1)


@kernel("input.material_index", reads_hit=True)
def material_index(ctx):
    """Object Info > Material Index: the pass index of the hit's material (Blender's Material > Pass Index)."""
    return ctx.cached("material_index", lambda: np.take(ctx.scene.materials.pass_index, ctx._field("material")))


@kernel("input.object_info", reads_hit=True)
def object_info(ctx, field):
    """Object Info: location (3), color (3), random (1), pass index (1) of the hit's instance."""
    return ctx.instance_field(field)


_RAY_FLAGS = {"Is Camera Ray": RAY_CAMERA, "Is Shadow Ray": RAY_SHADOW, "Is Diffuse Ray": RAY_DIFFUSE,
              "Is Glossy Ray": RAY_GLOSSY, "Is Singular Ray": RAY_SINGULAR, "Is Reflection Ray": RAY_REFLECT,
              "Is Transmission Ray": RAY_TRANSMIT}
_RAY_COUNTERS = {"Diffuse Depth": "diffuse", "Glossy Depth": "glossy", "Transmission Depth": "transmission",
                 "Transparent Depth": "transparent"}
LIGHT_PATH_OUTPUTS = (*_RAY_FLAGS, "Ray Length", "Ray Depth", *_RAY_COUNTERS)


@kernel("input.light_path", reads_hit=True)
def light_path(ctx, output):
    """Light Path node (Cycles' svm_node_light_path): 1 or 0 for the ray-kind outputs, meters for Ray Length (from
    the ray's origin, through transparent crossings), counts for the depths. Ray Depth counts the scattering
    events before this vertex, one more for a shadow ray (Cycles: a shadow ray is a bounce further)."""
    if output in _RAY_FLAGS:
        return ((ctx.ray("flags") & _RAY_FLAGS[output]) != 0).astype(np.float64)
    if output == "Ray Length":
        return ctx.ray("length")
    if output == "Ray Depth":
        return (ctx.ray("bounce") + ((ctx.ray("flags") & RAY_SHADOW) != 0)).astype(np.float64)
    return ctx.ray(_RAY_COUNTERS[output]).astype(np.float64)
