"""Per-corner mesh data the shader programs read (UV maps, colour attributes, generic attributes) and the
texture space of Generated coordinates, read with foreach_get only for what some material asks for.

Names (nodes/inputs.py): "uv:<map>" (the render-active map for ""), "color:<name>" (the render colour attribute for
""), "attr:<name>" (any attribute; a UV map or colour attribute of that name too, as Cycles' Attribute node finds
them), "tangent:<map>" (MikkTSpace tangent and bitangent sign of a UV map, for tangent-space normal maps). Point,
corner and face domains map to the loop triangles' corners; a missing one is left out (reads 0).
"""
import numpy as np

_WIDTH = {'FLOAT': 1, 'INT': 1, 'BOOLEAN': 1, 'INT8': 1, 'FLOAT2': 2, 'INT32_2D': 2, 'FLOAT_VECTOR': 3,
          'FLOAT_COLOR': 4, 'BYTE_COLOR': 4, 'QUATERNION': 4}
_FIELD = {'FLOAT': "value", 'INT': "value", 'BOOLEAN': "value", 'INT8': "value", 'FLOAT2': "vector",
          'INT32_2D': "value", 'FLOAT_VECTOR': "vector", 'FLOAT_COLOR': "color", 'BYTE_COLOR': "color",
          'QUATERNION': "value"}


def _loops(b_mesh, nt, loops):
    if loops is None:
        loops = np.empty(nt * 3, np.int32)
        b_mesh.loop_triangles.foreach_get("loops", loops)
    return loops


def _uv_layer(b_mesh, name):
    layers = b_mesh.uv_layers
    if name:
        return layers.get(name)
    return next((l for l in layers if l.active_render), layers.active)


def _color_attribute(b_mesh, name):
    colors = getattr(b_mesh, "color_attributes", None)
    if colors is None:
        return None
    if name:
        return colors.get(name)
    index = getattr(colors, "render_color_index", -1)
    return colors[index] if 0 <= index < len(colors) else colors.active_color


def _corner_values(b_mesh, attribute, tri, loops):
    """(T, 3, k) float32 of a mesh attribute at the loop triangles' corners, or None (unsupported domain)."""
    width, field = _WIDTH.get(attribute.data_type), _FIELD.get(attribute.data_type)
    if width is None:
        return None
    n = len(attribute.data)
    flat = np.empty(n * width, np.float32)
    attribute.data.foreach_get(field, flat)
    values = flat.reshape(n, width)
    nt = len(tri) // 3
    domain = attribute.domain
    if domain == 'POINT':
        index = tri
    elif domain == 'CORNER':
        index = _loops(b_mesh, nt, loops)
    elif domain == 'FACE':
        poly = np.empty(nt, np.int32)
        b_mesh.loop_triangles.foreach_get("polygon_index", poly)
        index = np.repeat(poly, 3)
    else:
        return None
    return np.take(values, index, axis=0).reshape(nt, 3, width)


def read(b_mesh, needs, tri, loops=None, warn=None):
    """{name: (T, 3, k) float32} for the "uv:", "color:", "attr:" and "tangent:" names in ``needs`` the mesh has;
    ``warn(message)`` hears of tangents that cannot be computed (n-gons)."""
    out = {}
    nt = len(tri) // 3
    for name in sorted(n for n in needs if n.startswith(("uv:", "color:", "attr:", "tangent:"))):
        kind, _, key = name.partition(":")
        if kind == "tangent":
            values = tangents(b_mesh, key, nt, loops)
            if values is None and warn is not None:
                warn(f"Mesh '{b_mesh.name}': " + (
                    f"no UV map '{key}' for a tangent-space normal map" if _uv_layer(b_mesh, key) is None else
                    "tangents need faces of 3 or 4 corners (MikkTSpace; triangulate it to keep the map)")
                    + ": the unperturbed normal is used, as Cycles does")
            if values is not None:
                out[name] = values
            continue
        if kind == "uv":
            layer = _uv_layer(b_mesh, key)
            if layer is None:
                continue
            uv = np.empty(len(b_mesh.loops) * 2, np.float32)
            layer.uv.foreach_get("vector", uv)
            out[name] = np.take(uv.reshape(-1, 2), _loops(b_mesh, nt, loops), axis=0).reshape(nt, 3, 2)
            continue
        attribute = (_color_attribute(b_mesh, key) if kind == "color"
                     else b_mesh.attributes.get(key))
        if attribute is None and kind == "attr":
            layer = _uv_layer(b_mesh, key) if key else None
            if layer is not None:
                uv = np.empty(len(b_mesh.loops) * 2, np.float32)
                layer.uv.foreach_get("vector", uv)
                out[name] = np.take(uv.reshape(-1, 2), _loops(b_mesh, nt, loops), axis=0).reshape(nt, 3, 2)
            continue
        if attribute is None:
            continue
        values = _corner_values(b_mesh, attribute, tri, loops)
        if values is not None:
            out[name] = values
    return out


def tangents(b_mesh, uv_map, nt, loops=None):
    """(T, 3, 4) float32 at the loop triangles' corners: the MikkTSpace tangent (object space, unit) and the
    bitangent sign of UV map ``uv_map`` ("" the render-active one), as Blender computes them
    (Mesh.calc_tangents), or None: no such UV map, or faces of more than four corners, which MikkTSpace in Blender
    refuses (Cycles then renders the normal map as the unperturbed normal; the exporter names the mesh)."""
    layer = _uv_layer(b_mesh, uv_map)
    if layer is None:
        return None
    try:
        b_mesh.calc_tangents(uvmap=layer.name)
    except RuntimeError:
        return None
    n = len(b_mesh.loops)
    tangent, sign = np.empty(n * 3, np.float32), np.empty(n, np.float32)
    b_mesh.loops.foreach_get("tangent", tangent)
    b_mesh.loops.foreach_get("bitangent_sign", sign)
    corner = np.concatenate([tangent.reshape(n, 3), sign[:, None]], axis=1)
    return np.take(corner, _loops(b_mesh, nt, loops), axis=0).reshape(nt, 3, 4)


def texspace(b_mesh, co):
    """(location, size) of the mesh's texture space: Blender's auto texture space is its bounding box (a flat
    extent taken as 1, as Blender does); a manual one is read from the mesh."""
    if b_mesh is not None and not getattr(b_mesh, "use_auto_texspace", True):
        return (np.array(b_mesh.texspace_location, np.float64), np.array(b_mesh.texspace_size, np.float64))
    lo, hi = co.min(axis=0).astype(np.float64), co.max(axis=0).astype(np.float64)
    size = (hi - lo) * 0.5
    size = np.where(size == 0.0, 1.0, np.maximum(size, 1e-5))
    return (lo + hi) * 0.5, size
