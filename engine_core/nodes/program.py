"""A material's compiled shader program: the expressions left after folding, in evaluation order.

    Program.run(ctx) -> {output name: (N,) or (N, 3) float64 array}

Each step is one kernel over the N hits of the material (NumPy's whole-array operations: no loop over hits); a
value used by several nodes is computed once (expressions are shared by identity). Outputs are the per-hit
parameters that replace the material's constant row (scene.Materials field names, plus ``normal``).
"""
from dataclasses import dataclass, field

import numpy as np

from .expr import KERNELS, Expr, is_const, width_of


@dataclass
class Step:
    op: str          # kernel name (expr.KERNELS)
    args: tuple      # register index (int) or ("const", value) per argument
    attrs: dict      # the kernel's keyword arguments (node settings, images)
    width: int       # 1 or 3 channels


@dataclass
class Program:
    steps: list                                   # Step, in dependency order
    outputs: dict                                 # output name -> register index (or ("const", value))
    widths: dict                                  # output name -> 1 or 3 channels
    ops: dict = field(default_factory=dict)       # kernel name -> number of steps using it
    nodes: list = field(default_factory=list)     # the Blender node labels it evaluates (the stats line)

    @property
    def all_ops(self):
        """The kernel names this program and the programs inside its steps (a Bump's height) use."""
        names = set(self.ops)
        for step in self.steps:
            for value in step.attrs.values():
                if isinstance(value, Program):
                    names |= value.all_ops
        return names

    def run(self, ctx):
        """Evaluate every step over the hits of ``ctx``; returns the outputs broadcast to (N,) or (N, 3)."""
        regs = []
        for step in self.steps:
            args = [a[1] if isinstance(a, tuple) else regs[a] for a in step.args]
            regs.append(np.asarray(KERNELS[step.op][0](ctx, *args, **step.attrs), np.float64))
        out = {}
        for name, ref in self.outputs.items():
            value = ref[1] if isinstance(ref, tuple) else regs[ref]
            shape = (ctx.n,) if self.widths[name] == 1 else (ctx.n, 3)
            out[name] = value if np.shape(value) == shape else np.broadcast_to(value, shape)
        return out


def compile_program(outputs):
    """A Program computing ``outputs`` ({name: constant or Expr}), or None when every output is constant."""
    if all(is_const(v) for v in outputs.values()):
        return None
    steps, index, ops = [], {}, {}

    def visit(value):
        if is_const(value):
            return ("const", value)
        key = id(value)
        if key in index:
            return index[key]
        stack = [(value, False)]
        while stack:                                   # iterative post-order: deep graphs do not recurse
            expr, ready = stack.pop()
            if id(expr) in index:
                continue
            pending = [a for a in expr.args if isinstance(a, Expr) and id(a) not in index]
            if not ready and pending:
                stack.append((expr, True))
                stack.extend((a, False) for a in pending)
                continue
            args = tuple(("const", a) if is_const(a) else index[id(a)] for a in expr.args)
            steps.append(Step(expr.op, args, dict(expr.attrs), expr.width))
            ops[expr.op] = ops.get(expr.op, 0) + 1
            index[id(expr)] = len(steps) - 1
        return index[key]

    refs = {name: visit(v) for name, v in outputs.items()}
    return Program(steps=steps, outputs=refs, widths={k: width_of(v) for k, v in outputs.items()}, ops=ops)
