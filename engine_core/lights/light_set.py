"""Blender's light objects as one record of arrays (point, spot, sun, area), and the record a light sample returns.

The exporter converts Blender's properties to the radiometric quantity Cycles renders with, so the core never
sees watts (Cycles: ``scene/light.cpp`` device_update_lights, ``blender/light.cpp`` sync_light). With
P = color x energy x 2^exposure (x temperature color) and Blender's default "Normalize" on:

    point / spot, radius 0     intensity  I = P / (4 pi)             W sr^-1  (a delta light; a spot masks it)
    point / spot, radius r > 0 radiance   L = P / (4 pi^2 r^2)       W sr^-1 m^-2 of the sphere (or disk) surface
    sun, angle 0               irradiance E = S                      W m^-2 on a surface facing the sun
    sun, angle = 2a > 0        radiance   L = S / (pi sin^2 a)       over a cone of half-angle a
    area, area A               radiance   L = P / (pi A)             one-sided, along the light's local -Z

(with Normalize off Cycles drops the area: I = P / pi, L = P / pi, sun L = S; ``le_from_power`` folds both in.)
``Le`` holds that one quantity per light; ``is_delta`` says which meaning a row has.
"""
from dataclasses import dataclass, field, fields

import numpy as np

from ..vec import LUMINANCE

POINT, SPOT, SUN, AREA = 0, 1, 2, 3                    # kind codes
KIND_NAMES = ("POINT", "SPOT", "SUN", "AREA")
SQUARE, RECTANGLE, DISK, ELLIPSE = 0, 1, 2, 3           # area shapes (Blender's AreaLight.shape)
SHAPE_NAMES = ("SQUARE", "RECTANGLE", "DISK", "ELLIPSE")


@dataclass
class LightSet:
    """K lights of every kind, one row each: in world space in a Scene, in the accelerator's rebased frame (world -
    origin) once render.prepare has rebased them."""
    kind: np.ndarray          # (K,) int8 POINT | SPOT | SUN | AREA
    position: np.ndarray      # (K, 3) float64, position in meters (world, or world - origin); unused for the sun
    frame: np.ndarray         # (K, 3, 3) float64, columns = unit world directions of the light's local x, y, z;
                              #   light travels along -z (spot axis, sun direction, area normal side)
    local_from_world: np.ndarray  # (K, 3, 3) float64, inverse of the object's 3x3 (with scale): a scaled spot's
                              #   cone is an elliptic cone, as in Cycles (spot_light_to_local)
    Le: np.ndarray            # (K, 3) float64, I (delta point/spot), L (sphere/disk/sun cone/area) or E (delta sun)
    radius: np.ndarray        # (K,) float64, point/spot radius (Blender shadow_soft_size, not scaled by the object)
    soft_falloff: np.ndarray  # (K,) bool, point/spot: True = a disk facing the shading point (Blender's default
                              #   "Soft Falloff"), False = a sphere
    spot_cos_half: np.ndarray  # (K,) float64, cos(spot_size / 2); spot_size is Blender's full cone angle
    spot_smooth: np.ndarray   # (K,) float64, 1 / ((1 - cos_half) spot_blend); inf for a hard edge (blend 0)
    sun_half_angle: np.ndarray  # (K,) float64, half of Blender's sun angle (an angular diameter), radians
    shape: np.ndarray         # (K,) int8 SQUARE | RECTANGLE | DISK | ELLIPSE
    size_u: np.ndarray        # (K,) float64, area extent along local x in meters (size x object scale)
    size_v: np.ndarray        # (K,) float64, area extent along local y in meters (size_y, or size for square/disk)
    spread: np.ndarray        # (K,) float64, area spread angle in radians, (0, pi]; pi = Lambertian
    power: np.ndarray         # (K,) float64, luminance-weighted emitted power for light selection (W; the sun: W/m^2)
    visible_camera: np.ndarray = None   # (K,) bool, camera rays may hit it (Cycles ray visibility)
    visible_diffuse: np.ndarray = None  # (K,) bool
    visible_glossy: np.ndarray = None   # (K,) bool
    cast_shadow: np.ndarray = None      # (K,) bool, Blender use_shadow: False = no shadow ray needed
    use_mis: np.ndarray = None          # (K,) bool, Cycles' per-light "Multiple Importance" (BSDF rays hit it)
    names: list = field(default_factory=list)  # (K,) str, for stats and warnings

    def __post_init__(self):
        k = len(self.kind)
        for name in ("visible_camera", "visible_diffuse", "visible_glossy", "cast_shadow", "use_mis"):
            if getattr(self, name) is None:
                setattr(self, name, np.ones(k, bool))

    def __len__(self):
        return len(self.kind)

    @staticmethod
    def empty():
        return LightSet(kind=np.zeros(0, np.int8), position=np.zeros((0, 3)), frame=np.zeros((0, 3, 3)),
                        local_from_world=np.zeros((0, 3, 3)), Le=np.zeros((0, 3)), radius=np.zeros(0),
                        soft_falloff=np.zeros(0, bool), spot_cos_half=np.zeros(0), spot_smooth=np.zeros(0),
                        sun_half_angle=np.zeros(0), shape=np.zeros(0, np.int8), size_u=np.zeros(0),
                        size_v=np.zeros(0), spread=np.zeros(0), power=np.zeros(0))

    @staticmethod
    def concatenate(sets):
        """One LightSet holding the rows of every set in ``sets`` in order."""
        sets = list(sets)
        if not sets:
            return LightSet.empty()
        out = {}
        for f in fields(LightSet):
            values = [getattr(s, f.name) for s in sets]
            out[f.name] = sum(values, []) if f.name == "names" else np.concatenate(values)
        return LightSet(**out)

    @property
    def is_area_ellipse(self):
        """(K,) bool: disk and ellipse area lights."""
        return (self.shape == DISK) | (self.shape == ELLIPSE)

    @property
    def area(self):
        """(K,) float64 area of each area light in m^2 (pi/4 u v for disk and ellipse, as Cycles' Light::area)."""
        return self.size_u * self.size_v * np.where(self.is_area_ellipse, np.pi / 4.0, 1.0)

    @property
    def is_delta(self):
        """(K,) bool: lights no ray can hit (radius-0 point/spot, angle-0 sun, spread-0 area)."""
        return (((self.kind == POINT) | (self.kind == SPOT)) & (self.radius <= 0.0)) | \
            ((self.kind == SUN) & (self.sun_half_angle <= 0.0)) | ((self.kind == AREA) & (self.spread <= 0.0))

    @property
    def emission_dir(self):
        """(K, 3) unit direction light travels in: the light's local -z."""
        return -self.frame[:, :, 2]


def make_light(kind, Le, world_from_light=np.eye(4), origin=np.zeros(3), radius=0.0, soft_falloff=True,
               spot_size=np.pi / 4, spot_blend=0.15, sun_angle=0.0, shape=SQUARE, size=1.0, size_y=1.0,
               spread=np.pi, name=""):
    """A one-row LightSet from Blender-like parameters (sizes before object scale) and a 4x4 world matrix.

    ``Le`` is already Cycles' quantity (see the module docstring; ``le_from_power`` converts watts).
    """
    m = np.asarray(world_from_light, np.float64)
    lin = m[:3, :3]
    scale = np.linalg.norm(lin, axis=0)
    # Orthonormal frame from the object axes: z from the matrix, x re-orthogonalised (shear is not modelled).
    z = lin[:, 2] / scale[2] if scale[2] > 0 else np.array([0.0, 0.0, 1.0])
    x = lin[:, 0] - z * (lin[:, 0] @ z)
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 0 else np.array([1.0, 0.0, 0.0])
    frame = np.stack([x, np.cross(z, x), z], axis=1)
    try:
        local_from_world = np.linalg.inv(lin)
    except np.linalg.LinAlgError:
        local_from_world = frame.T
    Le = np.maximum(np.nan_to_num(np.broadcast_to(np.asarray(Le, np.float64), (3,)), posinf=0.0), 0.0)
    cos_half = np.cos(spot_size / 2.0)
    spot_smooth = np.inf if spot_blend <= 0.0 else 1.0 / max((1.0 - cos_half) * spot_blend, 1e-300)
    size_u = size * scale[0]
    size_v = (size if shape in (SQUARE, DISK) else size_y) * scale[1]
    one = LightSet(kind=np.array([kind], np.int8), position=(m[:3, 3] - origin)[None], frame=frame[None],
                   local_from_world=local_from_world[None], Le=Le[None].copy(), radius=np.array([float(radius)]),
                   soft_falloff=np.array([bool(soft_falloff)]), spot_cos_half=np.array([cos_half]),
                   spot_smooth=np.array([spot_smooth]), sun_half_angle=np.array([sun_angle / 2.0]),
                   shape=np.array([shape], np.int8), size_u=np.array([size_u]), size_v=np.array([size_v]),
                   spread=np.array([float(np.clip(spread, 0.0, np.pi))]), power=np.zeros(1), names=[name])
    one.power = estimate_power(one)
    return one


def blender_light(kind, power, world_from_light, normalize=True, name="", **params):
    """A one-row LightSet in world space from Blender's quantities, with Cycles' Le (module docstring).

    ``kind`` is Blender's Light.type ('POINT' | 'SPOT' | 'SUN' | 'AREA', KIND_NAMES), ``power`` (3,) float64 is
    P = color x energy x 2^exposure (W; the sun: W/m^2), ``world_from_light`` the (4, 4) world matrix, ``normalize``
    Blender's "Normalize"; ``params`` are make_light's keywords for that kind (an area light's ``shape`` by
    Blender's name, SHAPE_NAMES). An area light's Le is taken over its area after the object's scale: a zero-size
    one gets Le = 0 and area 0 (Cycles renders nothing; the caller decides whether to keep it).
    """
    code = KIND_NAMES.index(kind)
    if code != AREA:
        Le = le_from_power(code, power, radius=params.get("radius", 0.0), sun_angle=params.get("sun_angle", 0.0),
                           normalize=normalize)
        return make_light(code, Le, world_from_light, name=name, **params)
    params["shape"] = SHAPE_NAMES.index(params.get("shape", "SQUARE"))
    row = make_light(code, np.zeros(3), world_from_light, name=name, **params)
    row.Le[0] = le_from_power(code, power, area=row.area[0], normalize=normalize)
    row.power = estimate_power(row)
    return row


def le_from_power(kind, power_rgb, radius=0.0, sun_angle=0.0, area=1.0, normalize=True):
    """Cycles' Le (3,) from Blender's power P = color x energy (W; the sun: W/m^2), as device_update_lights does."""
    p = np.asarray(power_rgb, np.float64)
    if kind in (POINT, SPOT):
        sphere_area = 4.0 * np.pi * radius * radius if radius > 0.0 else 4.0   # Light::area: 4 for radius 0
        return p / (np.pi * (sphere_area if normalize else 1.0))
    if kind == SUN:
        half = sun_angle / 2.0
        disk = np.pi * np.sin(half) ** 2 if half > 0.0 else 1.0
        return p / (disk if normalize else 1.0)
    return p / (np.pi * (area if normalize else 1.0)) if area > 0.0 else np.zeros(3)


def estimate_power(lights):
    """(K,) luminance-weighted power, the selection weight: emitted watts for local lights, W/m^2 for the sun.

    A spot counts its cone only (a masked point light); an area light counts its spread-limited hemisphere, which
    Cycles' spread normalisation keeps at pi L A. Non-finite or negative values give 0 (never selected).
    """
    lum = lights.Le @ LUMINANCE
    r2 = lights.radius ** 2
    point_like = np.where(lights.radius > 0.0, 4.0 * np.pi * np.pi * r2, 4.0 * np.pi) * lum
    cone = 0.5 * (1.0 - lights.spot_cos_half)
    sun = np.where(lights.sun_half_angle > 0.0, np.pi * np.sin(lights.sun_half_angle) ** 2, 1.0) * lum
    power = np.select([lights.kind == POINT, lights.kind == SPOT, lights.kind == SUN],
                      [point_like, point_like * cone, sun], np.pi * lights.area * lum)
    return np.where(np.isfinite(power) & (power > 0.0), power, 0.0)


@dataclass
class LightSample:
    """One sampled direction toward a chosen light per shading point."""
    wi: np.ndarray        # (N, 3) float64, unit direction from the shading point toward the light
    dist: np.ndarray      # (N,) float64, distance to the sampled light point (inf for the sun)
    Li: np.ndarray        # (N, 3) float64, incident radiance W sr^-1 m^-2; for delta lights the value with
                          #   E = Li |cos| (I / r^2 for a point light), so f |cos| Li / pdf is right with pdf = 1
    pdf: np.ndarray       # (N,) float64, solid-angle pdf of wi for this light (1 for delta lights; 0 = no sample)
    is_delta: np.ndarray  # (N,) bool

    @staticmethod
    def zeros(n):
        return LightSample(wi=np.zeros((n, 3)), dist=np.zeros(n), Li=np.zeros((n, 3)), pdf=np.zeros(n),
                           is_delta=np.zeros(n, bool))
