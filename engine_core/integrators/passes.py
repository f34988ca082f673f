"""What a wave of paths writes besides the Combined radiance: the Neumann-series terms and first-hit data.

    Bounce i     the seed's series term by term: light that reflected i times before reaching the camera
                 (emission seen directly is term 0, direct light term 1, ...); the last pass holds every higher
                 term, so the terms sum to Combined
    Depth        distance from the camera plane along the view axis (Blender's Z), 1e10 where the world is seen
    Position     world-space hit point; Normal: world-space shading normal (both 0 where the world is seen)
    UV           the active UV map at the hit (u, v, 1)
    Object Index, Material Index   Blender's pass_index of the object / material hit
    Emission     emission seen directly (surfaces and lights); Environment: the world seen directly
    Diffuse Color, Glossy Color, Transmission Color   the first hit's lobe weights (albedo-like colors)
    Denoising Normal, Denoising Albedo   the first hit's shading normal and total albedo, for the Denoise node
"""
from dataclasses import dataclass, field

import numpy as np

AOV_CHANNELS = {
    "Depth": 1, "Position": 3, "Normal": 3, "UV": 3, "Object Index": 1, "Material Index": 1,
    "Emission": 3, "Environment": 3, "Diffuse Color": 3, "Glossy Color": 3, "Transmission Color": 3,
    "Denoising Normal": 3, "Denoising Albedo": 3,
}
BACKGROUND_DEPTH = 1.0e10


def bounce_pass_names(k):
    """Names of the k Neumann-term passes: Bounce 0 .. Bounce k-2 and "Bounce (k-1)+" holding the rest."""
    return [f"Bounce {i}" for i in range(k - 1)] + [f"Bounce {k - 1}+"] if k > 0 else []


@dataclass
class PassRequest:
    aovs: tuple = ()          # names from AOV_CHANNELS
    bounces: int = 0          # number of Neumann-term passes (0 = none)
    eye: np.ndarray = field(default_factory=lambda: np.zeros(3))       # camera position, accelerator frame
    forward: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))  # view axis (unit)
    transparent: bool = False  # Blender's Film > Transparent: the world seen directly is alpha 0, not in Combined

    @property
    def empty(self):
        return not self.aovs and not self.bounces and not self.transparent


class Accumulator:
    """Per-camera-ray radiance, its series terms and first-hit data for one wave."""

    def __init__(self, n, request):
        self.request = request
        self.L = np.zeros((n, 3))
        self.alpha = np.ones(n)                 # coverage: 0 where the camera ray saw the (transparent) world
        k = request.bounces
        self.terms = np.zeros((n, k, 3)) if k else None
        self.aov = {name: np.zeros((n, AOV_CHANNELS[name])) for name in request.aovs}
        if "Depth" in self.aov:
            self.aov["Depth"][:] = BACKGROUND_DEPTH

    def first_rows(self, n, request):
        """An Accumulator for ``request`` (the same bounces and passes as this one's) in this one's first n rows
        (views of its arrays, n <= its rows), set to the values a new one starts with: for a caller that reuses one
        Accumulator's memory wave after wave."""
        if request.bounces != self.request.bounces or tuple(request.aovs) != tuple(self.request.aovs):
            raise ValueError("first_rows: another request's bounces or passes")
        acc = Accumulator.__new__(Accumulator)
        acc.request = request
        acc.L = self.L[:n]
        acc.L.fill(0.0)
        acc.alpha = self.alpha[:n]
        acc.alpha.fill(1.0)
        acc.terms = None if self.terms is None else self.terms[:n]
        if acc.terms is not None:
            acc.terms.fill(0.0)
        acc.aov = {name: value[:n] for name, value in self.aov.items()}
        for name, value in acc.aov.items():
            value.fill(BACKGROUND_DEPTH if name == "Depth" else 0.0)
        return acc

    def add(self, rows, value, term):
        """L[rows] += value, filed under Neumann term ``term`` (the number of reflections it took)."""
        self.L[rows] += value
        if self.terms is not None:
            self.terms[rows, min(term, self.request.bounces - 1)] += value

    def set(self, name, rows, value):
        if name in self.aov:
            self.aov[name][rows] = np.reshape(value, (len(rows), -1))

    def wants(self, *names):
        return any(n in self.aov for n in names)
