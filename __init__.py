# SPDX-License-Identifier: GPL-3.0-or-later
"""Kajiya: a Blender render engine solving Kajiya's rendering equation (1986).

The repository root is the extension package. Blender loads it as ``bl_ext.<repo>.kajiya``; tests may load it under
another name, so everything inside is imported relatively.
"""
from .addon import register, unregister

__all__ = ["register", "unregister"]
