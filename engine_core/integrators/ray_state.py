"""What a path's rays are, for the Light Path node: Cycles' path flags and bounce counters (kernel/integrator/
path_state.h, path_state_next), kept only when a shader program reads them (render.PreparedScene.uses_light_path).

A state is a dict of (N,) arrays, one row per path (so records' generic ``take`` compacts it):
    flags         bits of nodes.context.RAY_* : what the ray that reached the vertex is
    bounce        scattering events so far, transparent crossings not counted (Ray Depth)
    diffuse, glossy, transmission, transparent    the same per kind (Diffuse/Glossy/Transmission/Transparent Depth)
    length        meters from the ray's origin to the hit, through transparent crossings (Ray Length; set per hit)

Camera rays carry CAMERA. A transparent crossing keeps the flags, adds TRANSPARENT and counts a transparent bounce.
Any other scattering clears every flag and sets REFLECT or TRANSMIT by the side of wi, then DIFFUSE (diffuse and
sheen lobes), GLOSSY, or GLOSSY | SINGULAR (delta lobes); bounce += 1, and reflections count as diffuse or glossy
bounces, transmissions as transmission bounces, as Cycles' path_state_next. Shadow rays carry the vertex's state
with SHADOW added (shadows.py).
"""
import numpy as np

from ..bsdfs import principled
from ..nodes.context import (RAY_CAMERA, RAY_DIFFUSE, RAY_GLOSSY, RAY_REFLECT, RAY_SHADOW, RAY_SINGULAR,
                             RAY_TRANSMIT, RAY_TRANSPARENT)
from ..vec import dot

COUNTERS = ("bounce", "diffuse", "glossy", "transmission", "transparent")
DIFFUSE_LOBES = (principled.DIFFUSE, principled.SHEEN)


def camera(n):
    """The state of N camera rays."""
    state = {name: np.zeros(n, np.int32) for name in COUNTERS}
    state["flags"] = np.full(n, RAY_CAMERA, np.int32)
    return state


def at_hits(state, length):
    """The state a shader program sees at the rays' hits: ``state`` with each ray's length (N,) in meters."""
    return dict(state, length=np.asarray(length, np.float64))


def scattered(state, lobe, is_delta, wi, ng):
    """The state of the rays leaving the vertices: ``lobe`` (N,) the sampled lobe index (principled.LOBES, -1: none),
    is_delta (N,) bool, wi (N, 3) the new direction, ng (N, 3) the geometric normal on wo's side."""
    transparent = lobe == principled.TRANSPARENT
    reflect = dot(wi, ng) > 0.0
    diffuse = np.isin(lobe, DIFFUSE_LOBES)
    kind = np.where(diffuse, RAY_DIFFUSE, np.where(is_delta, RAY_GLOSSY | RAY_SINGULAR, RAY_GLOSSY))
    flags = np.where(reflect, RAY_REFLECT, RAY_TRANSMIT) | kind
    scatter = ~transparent
    out = {"flags": np.where(transparent, state["flags"] | RAY_TRANSPARENT, flags).astype(np.int32),
           "bounce": state["bounce"] + scatter,
           "diffuse": state["diffuse"] + (scatter & reflect & diffuse),
           "glossy": state["glossy"] + (scatter & reflect & ~diffuse),
           "transmission": state["transmission"] + (scatter & ~reflect),
           "transparent": state["transparent"] + transparent}
    return {k: v.astype(np.int32) for k, v in out.items()}


def shadow(state):
    """The state of shadow rays from the vertices of ``state``: the same, with SHADOW (no length yet)."""
    out = {name: state[name] for name in COUNTERS}
    out["flags"] = state["flags"] | RAY_SHADOW
    return out
