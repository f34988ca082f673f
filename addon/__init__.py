# SPDX-License-Identifier: GPL-3.0-or-later
"""The Blender side of Kajiya: the only package that imports bpy.

Import ranks, one direction only: backend -> properties -> export -> output -> engine -> ui. backend registers
last: it starts compiling the kernels on a background thread (backend.py) once everything else is registered.
"""
from . import backend, engine, properties, ui

_modules = (properties, engine, ui, backend)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
