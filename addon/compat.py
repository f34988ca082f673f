# SPDX-License-Identifier: GPL-3.0-or-later
"""The few places where Blender 4.2 LTS, 4.5 LTS, 5.0, 5.2 LTS and 5.3 differ in the API Kajiya touches.

Each helper hides one difference behind the newest spelling, decided by what the running Blender offers (a
feature test where one exists, ``bpy.app.version`` where the old spelling still exists but means something else).
The tests, the scene builders and the add-on call these instead of either spelling. This module imports nothing
of Kajiya's, so scripts may load it on its own.

| what                         | 4.2 / 4.5                                | 5.0 and later                                 |
|------------------------------|------------------------------------------|-----------------------------------------------|
| compositor node tree         | ``scene.use_nodes``, ``scene.node_tree`` | ``scene.compositing_node_group`` (made by us) |
|                              |                                          | 5.3: a ``scene.compositor_effects`` entry      |
| compositor output            | Composite node                           | Group Output with an interface socket         |
| multilayer EXR               | ``file_format = 'OPEN_EXR_MULTILAYER'``  | ``media_type = 'MULTI_LAYER_IMAGE'``          |
| node tree of new data        | none until ``use_nodes = True``          | made at creation                              |
| lights with nodes            | ``Light.use_nodes`` (up to 5.1)          | 5.2: deprecated, "removed in 6.0"; the tree   |
| node groups flattened        | followed by the exporter                 | ``inline_shader_nodes()``                     |
"""
import bpy

VERSION = tuple(bpy.app.version[:2])

# 5.2 deprecated Light.use_nodes ("removed in 6.0") and made every light's node tree count.
LIGHT_USE_NODES_DEPRECATED = VERSION >= (5, 2)


def ensure_node_tree(b_id):
    """The shader node tree of a Material, World or Light, made if absent (4.x makes none until ``use_nodes``).

    Only sets ``use_nodes`` where the data has no tree yet, so no deprecated property is written on 5.x."""
    if getattr(b_id, "node_tree", None) is None:
        b_id.use_nodes = True
    return b_id.node_tree


def light_node_tree(b_light):
    """The node tree Cycles renders a light with, or None.

    Up to 5.1 a light's tree counts only while ``use_nodes`` is on (toggling it off keeps the tree but Cycles
    ignores it); from 5.2 the flag is deprecated and the tree itself decides."""
    tree = getattr(b_light, "node_tree", None)
    if tree is None:
        return None
    if not LIGHT_USE_NODES_DEPRECATED and not getattr(b_light, "use_nodes", False):
        return None
    return tree


def compositor_tree(b_scene, name="Kajiya compositing"):
    """A compositor node tree attached to ``b_scene`` (a new, empty one on 5.x; the scene's own, emptied, on 4.x).

    5.3 deprecates ``Scene.compositing_node_group`` ("removed in 6.0") for a stack of compositor effects, each
    with its node group: there the tree is the node group of a new effect enabled for final renders."""
    if hasattr(b_scene, "compositor_effects"):
        tree = bpy.data.node_groups.new(name, "CompositorNodeTree")
        effect = b_scene.compositor_effects.new(name)
        effect.node_group = tree
        effect.enable_for_render = True
        return tree
    if hasattr(b_scene, "compositing_node_group"):
        tree = bpy.data.node_groups.new(name, "CompositorNodeTree")
        b_scene.compositing_node_group = tree
        return tree
    b_scene.use_nodes = True
    tree = b_scene.node_tree
    tree.nodes.clear()
    return tree


def compositor_output(tree, socket_name="Image"):
    """The input socket whose image becomes the render result: a Composite node (4.x) or the tree's Group Output
    through an interface socket (5.x, where the Composite node no longer exists)."""
    if hasattr(tree, "interface") and not hasattr(bpy.types, "CompositorNodeComposite"):
        if socket_name not in [s.name for s in tree.interface.items_tree if getattr(s, "in_out", "") == 'OUTPUT']:
            tree.interface.new_socket(socket_name, in_out='OUTPUT', socket_type='NodeSocketColor')
        node = tree.nodes.new("NodeGroupOutput")
        return node.inputs[socket_name]
    node = tree.nodes.new("CompositorNodeComposite")
    return node.inputs["Image"]


def set_multilayer_exr(image_settings):
    """Write every pass of every view layer into one OpenEXR multilayer file."""
    if hasattr(image_settings, "media_type"):
        image_settings.media_type = 'MULTI_LAYER_IMAGE'
    else:
        image_settings.file_format = 'OPEN_EXR_MULTILAYER'


def set_image_format(image_settings, file_format):
    """A single-image format ('OPEN_EXR', 'PNG', ...), leaving multilayer mode where 5.x keeps it separately."""
    if hasattr(image_settings, "media_type"):
        image_settings.media_type = 'IMAGE'
    image_settings.file_format = file_format
