"""Input nodes: Value, RGB, Geometry, Texture Coordinate, UV Map, Color Attribute / Attribute, Object Info.

Attribute names: a UV map is read as the corner attribute "uv:<name>" (the render-active map for ""), a colour
attribute as "color:<name>" (the render-active one for ""), any other attribute as "attr:<name>" (mesh.py exports
what the materials ask for).
"""
from ....engine_core import LIGHT_PATH_OUTPUTS, expr as E
from . import handler


def uv(compiler, name=""):
    compiler.need(f"uv:{name}")
    return E.apply("input.attribute", name=f"uv:{name}", channels=3, width=3)


@handler('VALUE')
def value(compiler, ref, out):
    return E.const(float(out.default_value), 1)


@handler('RGB')
def rgb(compiler, ref, out):
    return E.const(tuple(out.default_value)[:3], 3)


_GEOMETRY = {"Position": "input.position", "Normal": "input.normal", "True Normal": "input.true_normal",
             "Incoming": "input.incoming", "Backfacing": "input.backfacing"}


@handler('NEW_GEOMETRY')
def geometry(compiler, ref, out):
    if out.name == "Normal" and getattr(compiler, "surface_normal", None) is not None:
        return compiler.surface_normal          # bent by the Material Output's Displacement (Cycles' sd->N)
    op = _GEOMETRY.get(out.name)
    if op is None:
        compiler.warn(f"Geometry node output '{out.name}' is not supported yet: 0 is used")
        return E.const(0.0, 1 if out.type == 'VALUE' else 3)
    return E.apply(op, width=1 if op == "input.backfacing" else 3)


@handler('TEX_COORD')
def texture_coordinate(compiler, ref, out):
    name = out.name
    if name == "UV":
        return uv(compiler)
    if name in {"Generated", "Object"}:
        compiler.need("instances")
        if name == "Object" and getattr(ref.node, "object", None) is not None:
            compiler.warn("Texture Coordinate node's Object field (another object's space) is not supported yet: "
                          "the hit object's own space is used")
        return E.apply("input.generated" if name == "Generated" else "input.object", width=3)
    if name == "Normal":
        compiler.need("instances")
        return E.apply("input.object_normal", width=3)
    if name == "Reflection":
        return E.apply("input.reflection", width=3)
    if name in {"Camera", "Window"}:
        return E.apply(f"input.{name.lower()}", width=3)
    compiler.warn(f"Texture Coordinate output '{name}' is not supported yet: (0, 0, 0) is used")
    return E.const(0.0, 3)


@handler('UVMAP')
def uv_map(compiler, ref, out):
    if getattr(ref.node, "from_instancer", False):
        compiler.warn("UV Map node 'From Instancer' is not supported: the mesh's own UV map is used")
    return uv(compiler, ref.node.uv_map)


@handler('VERTEX_COLOR')
def color_attribute(compiler, ref, out):
    name = f"color:{ref.node.layer_name}"
    compiler.need(name)
    if out.name == "Alpha":
        return E.apply("input.attribute_alpha", name=name)
    return E.apply("input.attribute", name=name, channels=3, width=3)


@handler('ATTRIBUTE')
def attribute(compiler, ref, out):
    node = ref.node
    if node.attribute_type != 'GEOMETRY':
        compiler.warn(f"Attribute node of type {node.attribute_type} is not supported yet: 0 is used")
        return E.const(0.0, 1 if out.name in {"Fac", "Alpha"} else 3)
    name = node.attribute_name
    key = f"attr:{name}"
    compiler.need(key)
    if out.name == "Alpha":
        return E.apply("input.attribute_alpha", name=key)
    if out.name == "Fac":
        return E.apply("input.attribute", name=key, channels=1)
    return E.apply("input.attribute", name=key, channels=3, width=3)


@handler('OBJECT_INFO')
def object_info(compiler, ref, out):
    if out.name == "Material Index":
        return E.apply("input.material_index")
    fields = {"Location": ("location", 3), "Color": ("color", 3), "Random": ("random", 1),
              "Object Index": ("pass_index", 1), "Alpha": ("alpha", 1)}
    if out.name not in fields:
        compiler.warn(f"Object Info output '{out.name}' is not supported yet: 0 is used")
        return E.const(0.0, 1)
    compiler.need("instances")
    field, width = fields[out.name]
    return E.apply("input.object_info", field=field, width=width)


@handler('LIGHT_PATH')
def light_path(compiler, ref, out):
    if out.name not in LIGHT_PATH_OUTPUTS:
        compiler.warn(f"Light Path output '{out.name}' is not supported (Kajiya has no volumes or portals): 0 is used")
        return E.const(0.0, 1)
    return E.apply("input.light_path", output=out.name)
