"""Blender shader nodes -> core expressions (engine_core.nodes): the exporter half of the node evaluator.

``Compiler.input(ref, name)`` gives the value feeding a node's input socket: the socket's own value when nothing
is linked, else the value of the linked node's output, compiled by that node type's handler (HANDLERS, filled by
the modules of this package, one per node family) and converted to the socket's type as Blender converts
(colour -> float by luminance, vector -> float by the mean, float -> grey). A node output used twice is compiled
once. Constant subgraphs fold to constants (engine_core.nodes.expr.apply), so an untextured material reduces to
the constants it always had. A node type without a handler falls back to the socket's own value with one warning
naming it (no silent drop).

Adding a node: a kernel in engine_core/nodes/<family>.py (array semantics of Cycles' SVM node), a handler here
in <family>.py registered with @handler('NODE_TYPE'), a row in the README's node table, and a test against a
Cycles render of the node's output through an Emission shader (tests/addon/test_nodes_cycles.py).
"""
import numpy as np

from ....engine_core import expr as E

HANDLERS = {}          # node.type -> function(compiler, ref, out_socket) -> value


def handler(*types):
    def register(function):
        for t in types:
            HANDLERS[t] = function
        return function
    return register


class Ref:
    """A node seen through the node groups that contain it (outermost first)."""
    __slots__ = ("node", "groups")

    def __init__(self, node, groups):
        self.node, self.groups = node, groups

    @property
    def type(self):
        return self.node.type

    @property
    def inputs(self):
        return self.node.inputs

    def key(self, out=None):
        return (self.node.as_pointer(), tuple(g.as_pointer() for g in self.groups),
                None if out is None else out.identifier)


def group_output(tree):
    outs = [n for n in tree.nodes if n.type == 'GROUP_OUTPUT']
    return next((n for n in outs if n.is_active_output), outs[0] if outs else None)


def step(sock, groups):
    """One hop up a link from input socket ``sock``: ("node", node, output socket, groups), ("socket", the next input
    socket to follow (through reroutes and into or out of node groups), groups), or None when unlinked or muted."""
    if not sock.is_linked:
        return None
    link = sock.links[0]
    if getattr(link, "is_muted", False) or not getattr(link, "is_valid", True):
        return None
    node, out = link.from_node, link.from_socket
    if node.type == 'REROUTE':
        return ("socket", node.inputs[0], groups)
    if node.type == 'GROUP' and node.node_tree is not None:
        inner = group_output(node.node_tree)
        if inner is None:
            return None
        return ("socket", inner.inputs[list(node.outputs).index(out)], groups + (node,))
    if node.type == 'GROUP_INPUT':
        if not groups:
            return None
        outer = groups[-1]
        return ("socket", outer.inputs[list(node.outputs).index(out)], groups[:-1])
    return ("node", node, out, groups)


def follow(sock, groups):
    """(Ref, output socket) of the node whose output feeds input ``sock`` (through reroutes and node groups), or
    (None, the input socket whose own value applies) when nothing does."""
    hop = step(sock, groups)
    while hop is not None and hop[0] == "socket":
        sock, groups = hop[1], hop[2]
        hop = step(sock, groups)
    return (None, sock) if hop is None else (Ref(hop[1], hop[3]), hop[2])


def socket_kind(sock):
    """'VALUE' (float, int, bool), 'RGBA', 'VECTOR' or 'SHADER' (and others Blender has, e.g. 'STRING')."""
    t = sock.type
    return 'VALUE' if t in {'VALUE', 'INT', 'BOOLEAN'} else t


def default_value(sock):
    """A socket's own value as a constant: float, or (3,) for colours (alpha dropped) and vectors."""
    kind = socket_kind(sock)
    if kind == 'VALUE':
        return E.const(float(sock.default_value), 1)
    if kind in {'RGBA', 'VECTOR'}:
        return E.const(tuple(sock.default_value)[:3], 3)
    return E.const(0.0, 1)


def convert(value, from_kind, to_kind):
    """Blender's implicit conversion of a value between socket kinds."""
    if to_kind == 'VALUE':
        return E.as_float(value, 'COLOR' if from_kind == 'RGBA' else 'VECTOR')
    if to_kind in {'RGBA', 'VECTOR'}:
        return E.as_color(value)
    return value


class Compiler:
    """Compiles the value of input sockets of one material's node tree; ``problems`` collects warnings."""

    def __init__(self, problems, images=None):
        self.problems = problems
        self.images = images          # the exporter's image cache (textures.ImageCache), shared across materials
        self.memo = {}
        self.used = set()             # node labels compiled into per-hit expressions (the stats line)
        self.needs = set()            # mesh data the expressions read: "uv:<map>", "color:<name>", "instances"...

    def need(self, what):
        self.needs.add(what)

    def warn(self, message):
        self.problems.append(message)

    def input(self, ref, name, kind=None):
        """The value feeding input ``name`` (a socket name or index) of node ``ref``, as ``kind`` (default: the
        socket's own kind)."""
        sock = ref.inputs[name]
        return self.socket(sock, ref.groups, kind)

    def input_id(self, ref, identifier, kind=None):
        """The value feeding the input whose identifier is ``identifier`` (nodes such as Mix repeat names)."""
        sock = next(s for s in ref.inputs if s.identifier == identifier)
        return self.socket(sock, ref.groups, kind)

    def socket(self, sock, groups, kind=None):
        kind = kind or socket_kind(sock)
        src, out = follow(sock, groups)
        if src is None:
            return convert(default_value(out), socket_kind(out), kind)
        value = self.output(src, out)
        if value is None:                     # an unsupported node: the socket's own value (warned once)
            return convert(default_value(sock), socket_kind(sock), kind)
        return convert(value, socket_kind(out), kind)

    def output(self, ref, out):
        """The value of output socket ``out`` of node ``ref`` (compiled once per node output)."""
        key = ref.key(out)
        if key not in self.memo:
            self.memo[key] = self._compile(ref, out)
        return self.memo[key]

    def _compile(self, ref, out):
        node = ref.node
        if getattr(node, "mute", False):
            return self._muted(ref, out)
        function = HANDLERS.get(node.type)
        if function is None:
            self.warn(f"{node.bl_label} node is not supported yet: the value of the socket it feeds is used")
            return None
        value = function(self, ref, out)
        if not E.is_const(value):
            self.used.add(node.bl_label)
        return value

    def _muted(self, ref, out):
        """A muted node passes its first input of the output's kind through (Blender's internal links)."""
        for link in getattr(ref.node, "internal_links", ()):
            if link.to_socket == out:
                return self.socket(link.from_socket, ref.groups, socket_kind(out))
        return default_value(out)


# the node families register their handlers on import
from . import converters, inputs, procedural, textures, vectors  # noqa: E402,F401
