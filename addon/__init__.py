# SPDX-License-Identifier: GPL-3.0-or-later
"""The Blender side of Kajiya: the only package that imports bpy.

Import ranks, one direction only: properties -> export -> output -> engine -> ui.
"""
from . import engine, properties, ui

_modules = (properties, engine, ui)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
