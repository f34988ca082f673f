"""What a shader program reads at its hits: the surface record, interpolated mesh attributes, the instance.

Directions and normals follow Cycles' shader conventions: Normal and True Normal face the side the ray came from
(a back face's are flipped), Incoming points back along the ray (wo), world space. Positions are world space
(meters): the accelerator's rebased points plus its origin.
"""
import numpy as np

from ..vec import take

# What a ray is (Cycles' PATH_RAY_* flags, for the Light Path node; integrators/ray_state.py sets them)
RAY_CAMERA, RAY_REFLECT, RAY_TRANSMIT, RAY_DIFFUSE, RAY_GLOSSY, RAY_SINGULAR, RAY_TRANSPARENT, RAY_SHADOW = (
    1 << k for k in range(8))


class HitContext:
    """The N hits of one material: lazily expanded inputs, each computed once per program run."""

    def __init__(self, scene, si, rows=None):
        self.scene, self.si = scene, si
        self.rows = rows                       # indices into si, or None: every row
        self.n = len(si.p) if rows is None else len(rows)
        self._cache = {}

    def _field(self, name):
        value = getattr(self.si, name)
        return value if self.rows is None else take(value, self.rows)

    def cached(self, key, make):
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    @property
    def position(self):
        return self.cached("P", lambda: self._field("p") + self.scene.accel.origin)

    @property
    def normal(self):
        """The shading normal before any normal map: the interpolated corner normals (flat: ng)."""
        return self.cached("N", lambda: self._field("ns"))

    @property
    def true_normal(self):
        return self.cached("Ng", lambda: self._field("ng"))

    @property
    def incoming(self):
        return self.cached("I", lambda: self._field("wo"))

    @property
    def backfacing(self):
        return self.cached("back", lambda: np.where(self._field("front"), 0.0, 1.0))

    @property
    def footprint(self):
        """(N,) float64 m: the ray cone's width at the hits (Cycles' compact dP), or None where rays carry no cones."""
        if getattr(self.si, "footprint", None) is None:
            return None
        return self.cached("dP", lambda: self._field("footprint"))

    def ray(self, name):
        """A field of the hits' ray state (integrators/ray_state.py: flags, bounce, ..., length) as an (N,) array;
        zeros where the hits carry none (e.g. an emitter evaluated for light sampling)."""
        state = getattr(self.si, "ray_state", None)
        if state is None or name not in state:
            return np.zeros(self.n, np.float64 if name == "length" else np.int32)
        return self.cached(("ray", name), lambda: self._field_of(state[name]))

    def _field_of(self, value):
        return value if self.rows is None else take(value, self.rows)

    @property
    def prim(self):
        return self.cached("prim", lambda: self._field("prim"))

    @property
    def barycentrics(self):
        """(b0, b1, b2), each (N, 1) float64: the weights of the triangle's three corners at the hit."""
        def make():
            b1 = self._field("b1").astype(np.float64)[:, None]
            b2 = self._field("b2").astype(np.float64)[:, None]
            return 1.0 - b1 - b2, b1, b2
        return self.cached("bary", make)

    def corner_attribute(self, name, width):
        """A per-corner mesh attribute interpolated at the hits: (N, width) float64; zeros on meshes without it."""
        def make():
            table = (self.scene.attributes or {}).get(name)
            if table is None:
                return np.zeros((self.n, width))
            corners = take(table, self.prim).astype(np.float64)          # (N, 3, k)
            b0, b1, b2 = self.barycentrics
            value = b0 * corners[:, 0] + b1 * corners[:, 1] + b2 * corners[:, 2]
            if value.shape[1] < width:
                value = np.concatenate([value, np.zeros((self.n, width - value.shape[1]))], axis=1)
            return value[:, :width]
        return self.cached(("attr", name, width), make)

    def instance_field(self, name):
        """A per-instance array (scene.instances) at the hits' instances, e.g. object_from_world (N, 3, 4)."""
        def make():
            inst = self.scene.instances
            return take(getattr(inst, name), take(inst.of_triangle, self.prim))
        return self.cached(("inst", name), make)
