"""The scene as plain arrays: what the add-on's exporter hands to the core.

World space is Blender's (meters, right-handed, z up). Radiance is in Blender's units: an emitter of strength 1 and
color 1 seen directly gives a pixel value of 1 (W·sr⁻¹·m⁻² per unit of Blender's "strength").
"""
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .placement import face_normals, place


# The lobes' fields of Materials, one table (bsdfs/principled.py LOBES order): per lobe its RGB weights, the first
# the weight its scalars are averaged by when two lobes of a kind merge (addon/export/materials.py), and its scalar
# parameters with the value a row gets without one. Materials fills and cleans them, principled.prepare gathers
# them per vertex, the exporter sums and averages them.
LOBE_FIELDS = {
    "diffuse": (("albedo",), {}),
    "specular": (("specular_tint",), {"specular_alpha": 0.25, "specular_eta": 1.5, "specular_multiscatter": 0.0}),
    "metal": (("metal_f0", "metal_f90"), {"metal_alpha": 0.25, "metal_multiscatter": 0.0}),
    "glass": (("glass_tint",), {"glass_alpha": 0.0, "glass_eta": 1.5, "glass_multiscatter": 0.0}),
    "transparent": (("transparent",), {}),
    "coat": (("coat", "coat_tint"), {"coat_alpha": 0.0009, "coat_eta": 1.5, "coat_multiscatter": 0.0}),
    "sheen": (("sheen",), {"sheen_roughness": 0.5, "sheen_layer": 1.0}),
}
LOBE_RGB = tuple(name for rgb, _ in LOBE_FIELDS.values() for name in rgb)           # albedo ... sheen
LOBE_SCALARS = {name: rgb[0] for rgb, scalars in LOBE_FIELDS.values() for name in scalars}  # scalar -> its weight


@dataclass
class Materials:
    """One row per material: the weights and parameters of each lobe kind (a lobe of weight 0 is absent).

    The BSDF of a row is the sum of its lobes (bsdfs/principled.py), as Blender's Principled BSDF, Diffuse, Glossy,
    Glass, Transparent, Mix and Add shaders reduce to:
        diffuse      Lambertian, color ``albedo``
        specular     a dielectric GGX reflection layer over the diffuse lobe (Principled's specular), weight
                     ``specular_tint``, roughness alpha ``specular_alpha``, relative IOR ``specular_eta``
        metal        a GGX conductor with Schlick Fresnel from ``metal_f0`` at normal incidence to ``metal_f90`` at
                     grazing (Principled metallic: base color to white; Glossy BSDF: its color at every angle)
        glass        a GGX (or smooth) dielectric, reflection and refraction, tint ``glass_tint``
        transparent  straight through, tint ``transparent`` (Transparent BSDF, Principled alpha < 1)
        coat         a dielectric GGX reflection layer over all the others, weight ``coat``, roughness alpha
                     ``coat_alpha``, IOR ``coat_eta``; the layers below see its absorption ``coat_tint``
        sheen        Cycles' microfiber sheen (bsdfs/sheen.py) on top of all the others, weight x tint ``sheen``,
                     Blender's sheen roughness ``sheen_roughness`` (not squared); ``sheen_layer`` 1 (the
                     Principled BSDF's) takes what it reflects from the lobes below, 0 (a Sheen BSDF node) adds
    Roughness alphas are Blender's roughness squared; below 1e-4 a lobe is a delta (mirror, smooth glass).
    """
    albedo: np.ndarray      # (M, 3) float64, Lambertian reflectance rho in [0, 1]
    emission: np.ndarray    # (M, 3) float64, emitted radiance Le (two-sided), >= 0
    names: list = field(default_factory=list)  # (M,) str, for stats and warnings
    specular_tint: np.ndarray = None   # (M, 3) weight of the dielectric specular layer
    specular_alpha: np.ndarray = None  # (M,)
    specular_eta: np.ndarray = None    # (M,) IOR of the layer (relative to the outside)
    metal_f0: np.ndarray = None        # (M, 3) conductor reflectance at normal incidence (x the lobe's weight)
    metal_f90: np.ndarray = None       # (M, 3) conductor reflectance at grazing (x the lobe's weight)
    metal_alpha: np.ndarray = None     # (M,)
    glass_tint: np.ndarray = None      # (M, 3)
    glass_alpha: np.ndarray = None     # (M,)
    glass_eta: np.ndarray = None       # (M,)
    transparent: np.ndarray = None     # (M, 3)
    specular_multiscatter: np.ndarray = None  # (M,) 1: Multiscatter GGX specular layer (Blender's default), 0: GGX
    metal_multiscatter: np.ndarray = None     # (M,) 1: Multiscatter GGX metal, 0: single-scattering GGX
    glass_multiscatter: np.ndarray = None     # (M,) 1: Multiscatter GGX glass, 0: single-scattering GGX
    coat: np.ndarray = None            # (M, 3) clear coat weight (x the lobe's weight)
    coat_tint: np.ndarray = None       # (M, 3) coat tint x coat weight (so mixes average it by weight); None: white
    coat_alpha: np.ndarray = None      # (M,)
    coat_eta: np.ndarray = None        # (M,)
    coat_multiscatter: np.ndarray = None  # (M,) 1: Multiscatter GGX coat
    sheen: np.ndarray = None           # (M, 3) sheen weight x sheen tint (x the lobe's weight)
    sheen_roughness: np.ndarray = None  # (M,) Blender's Sheen Roughness in [0, 1]
    sheen_layer: np.ndarray = None     # (M,) 1: a layer over the other lobes (Principled), 0: added (Sheen BSDF)
    bump_correction: np.ndarray = None  # (M,) Bump Map Correction (on by default): 0 off, 1 Cycles 4.5+'s term,
                                        #   2 Cycles 4.2's (bsdfs/principled.py bump_shadowing)
    pass_index: np.ndarray = None      # (M,) Blender's material pass index (Material Index pass)
    programs: list = None              # (M,) nodes.Program or None: per-hit values replacing the row's fields
                                       #   (textures); a textured weight's row holds 1 (the lobe is present)

    _RGB = tuple(name for name in LOBE_RGB if name not in ("albedo", "coat_tint"))    # (albedo, coat_tint: below)
    _SCALAR = {**{name: default for _, scalars in LOBE_FIELDS.values() for name, default in scalars.items()},
               "bump_correction": 1.0}

    def __post_init__(self):
        self.albedo = np.clip(np.nan_to_num(np.asarray(self.albedo, np.float64).reshape(-1, 3)), 0.0, 1.0)
        self.emission = np.maximum(np.nan_to_num(np.asarray(self.emission, np.float64).reshape(-1, 3),
                                                 posinf=0.0), 0.0)
        m = len(self.albedo)
        for name in self._RGB:
            value = getattr(self, name)
            value = np.zeros((m, 3)) if value is None else np.asarray(value, np.float64).reshape(m, 3)
            setattr(self, name, np.clip(np.nan_to_num(value), 0.0, 1.0))
        for name, default in self._SCALAR.items():
            value = getattr(self, name)
            value = np.full(m, default) if value is None else np.asarray(value, np.float64).reshape(m)
            setattr(self, name, np.where(np.isfinite(value), value, default))
        # the tint defaults to white: a coat without one absorbs nothing (coat_tint is weighted by coat)
        tint = self.coat if self.coat_tint is None else np.asarray(self.coat_tint, np.float64).reshape(m, 3)
        self.coat_tint = np.clip(np.nan_to_num(tint), 0.0, self.coat)
        self.pass_index = (np.zeros(m) if self.pass_index is None
                           else np.nan_to_num(np.asarray(self.pass_index, np.float64).reshape(m)))
        for name in ("specular_alpha", "metal_alpha", "glass_alpha", "coat_alpha", "sheen_roughness",
                     "sheen_layer"):
            setattr(self, name, np.clip(getattr(self, name), 0.0, 1.0))
        for name in ("specular_eta", "glass_eta", "coat_eta"):
            setattr(self, name, np.clip(getattr(self, name), 1e-3, 1e3))

    @staticmethod
    def clean(name, value):
        """Per-hit values of field ``name`` (a shader program's output) held to the ranges __post_init__ gives the
        rows: weights and tints in [0, 1], emission >= 0, alphas in [0, 1], IORs in [1e-3, 1e3]."""
        value = np.asarray(value, np.float64)
        if name == "emission":
            return np.maximum(np.nan_to_num(value, nan=0.0, posinf=0.0), 0.0)
        if name.endswith("_eta"):
            return np.clip(np.nan_to_num(value, nan=1.5), 1e-3, 1e3)
        return np.clip(np.nan_to_num(value, nan=0.0), 0.0, 1.0)

    @property
    def textured(self):
        """(M,) bool: rows with a shader program."""
        return self._programs_with()

    @property
    def emissive(self):
        """(M,) bool: rows that emit, by a constant or a program's per-hit emission."""
        return (self.emission.max(axis=1) > 0.0) | self.textured_emission if len(self.albedo) else np.zeros(0, bool)

    @property
    def textured_emission(self):
        """(M,) bool: rows whose shader program sets the emission per hit (their row holds 0)."""
        return self._programs_with("emission")

    def _programs_with(self, output=None):
        return np.array([p is not None and (output is None or output in p.outputs)
                         for p in self.programs or [None] * len(self.albedo)], bool)

    def lobe_counts(self, used=None):
        """How many of the (used) materials carry each lobe kind: for the stats line and stage pruning."""
        rows = np.arange(len(self.albedo)) if used is None else np.asarray(used, np.int64)
        has = {
            "diffuse": self.albedo[rows].max(axis=1) > 0 if len(rows) else np.zeros(0, bool),
            "glossy": (self.specular_tint[rows].max(axis=1) > 0) | (self.metal_f0[rows].max(axis=1) > 0)
            | (self.metal_f90[rows].max(axis=1) > 0) | (self.coat[rows].max(axis=1) > 0)
            | (self.sheen[rows].max(axis=1) > 0),
            "glass": self.glass_tint[rows].max(axis=1) > 0,
            "transparent": self.transparent[rows].max(axis=1) > 0,
        }
        return {k: int(np.sum(v)) for k, v in has.items()}


@dataclass
class Camera:
    """A pinhole camera (image plane at z = -1 in camera space, Blender's camera looking down -z) or an
    orthographic one (rays parallel to -z from the plane z = 0, ``frame`` in meters), optionally with Cycles' thin
    lens for depth of field (camera.py): ``aperture_radius`` 0 means no depth of field, the image of a pinhole."""
    world_from_camera: np.ndarray  # (4, 4) float64, rigid transform (scale removed)
    frame: tuple                   # (x_min, x_max, y_min, y_max) of the image plane at z = -1, camera space
    width: int                     # pixels
    height: int                    # pixels
    clip_start: float = 0.0        # meters along the view axis
    clip_end: float = np.inf       # meters along the view axis
    orthographic: bool = False     # parallel rays along -z; ``frame`` is then the view's extent in meters
    aperture_radius: float = 0.0   # meters, lens radius (a polygon's circumradius); 0: no depth of field
    focus_distance: float = 10.0   # meters along the view axis to the plane in focus (used when the radius > 0)
    aperture_blades: int = 0       # polygonal aperture with this many sides; below 3: a round one
    aperture_rotation: float = 0.0  # radians, counter-clockwise turn of the polygon in camera x, y
    aperture_ratio: float = 1.0    # anamorphic bokeh: the lens's x extent is divided by this ratio
    # Panoramic cameras (Blender's camera type 'PANO', as Cycles renders them; camera.py). ``panorama`` names
    # Blender's panorama type; '' is a perspective or orthographic camera and leaves the fields below unused.
    # For a panorama ``frame`` is (u_min, u_max, v_min, v_max) of the image in the projection's unit square
    # (0, 1, 0, 1) offset by the camera shift, v up, so x = u and y = v in the mapping of the other cameras.
    panorama: str = ""             # 'EQUIRECTANGULAR', 'FISHEYE_EQUIDISTANT', 'FISHEYE_EQUISOLID', 'MIRRORBALL', ...
    latitude_range: tuple = (-np.pi / 2, np.pi / 2)  # radians, equirectangular: latitude of the bottom, top edge
    longitude_range: tuple = (-np.pi, np.pi)         # radians, equirectangular: longitude of the left, right edge
    fisheye_fov: float = np.pi     # radians, full field of view of a fisheye (the image circle's diameter)
    fisheye_lens: float = 10.5     # mm, focal length of the equisolid fisheye
    sensor: tuple = (36.0, 24.0)   # mm, the fitted sensor's width and height (equisolid and polynomial fisheyes)
    fisheye_polynomial: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)  # k0..k4: theta = -(k0 + k1 r + ... + k4 r^4), r in mm
    cylindrical_range: tuple = (-np.pi, np.pi, -1.0, 1.0)  # central cylindrical: angle (rad) and height / radius

    @property
    def position(self):
        return np.asarray(self.world_from_camera, np.float64)[:3, 3]

    @property
    def has_dof(self):
        """True when camera rays start on a lens of finite area (and so draw the two lens dimensions)."""
        return bool(np.isfinite(self.aperture_radius) and self.aperture_radius > 0.0)


@dataclass
class Instances:
    """The placed objects, for shader programs that read object space or Object Info (rows = instances)."""
    of_triangle: np.ndarray        # (T,) int64 instance row per scene triangle
    object_from_world: np.ndarray  # (I, 3, 4) float64 inverse placement (object space = unscaled mesh data)
    texspace_location: np.ndarray  # (I, 3) float64 texture space centre, object space (Generated coordinates)
    texspace_size: np.ndarray      # (I, 3) float64 texture space half extent
    location: np.ndarray           # (I, 3) float64 world-space origin (Object Info > Location)
    color: np.ndarray              # (I, 3) float64 the object's colour property (Object Info > Color)
    random: np.ndarray             # (I,) float64 in [0, 1) per instance (Object Info > Random)
    pass_index: np.ndarray         # (I,) float64 (Object Info > Object Index)
    alpha: np.ndarray = None       # (I,) float64 the object colour's alpha

    def __post_init__(self):
        if self.alpha is None:
            self.alpha = np.ones(len(self.location))


@dataclass
class Scene:
    """Triangles in world space plus materials and a constant world."""
    positions: np.ndarray      # (V, 3) float64, world-space vertex positions, meters
    triangles: np.ndarray      # (T, 3) int, vertex indices
    material_idx: np.ndarray   # (T,) int, row of ``materials`` per triangle
    materials: Materials
    world_radiance: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) float64 background radiance
    normals: np.ndarray = None  # (T, 3, 3) float32/64 world-space corner normals per triangle, or None (flat)
    lights: object = None       # lights.light_set.LightSet of Blender lights in world space (prepare rebases), or None
    world: object = None        # lights.world.World (e.g. an environment image); None: constant world_radiance
    object_index: np.ndarray = None  # (T,) Blender's object pass index per triangle (Object Index pass)
    uvs: np.ndarray = None           # (T, 3, 2) active UV map per triangle corner, or None
    attributes: dict = None          # name -> (T, 3, k) float32 per-corner data the shader programs read
                                     #   ("uv:<map>", "color:<name>", "attr:<name>"; mesh export), or None
    instances: object = None         # Instances (object space, Object Info) when a shader program reads them
    placements: object = None        # placement.Placements: copies of object-space meshes beside the triangles
                                     #   above (traced as Embree instances where the backend can, else written out)

    def __post_init__(self):
        self.positions = np.asarray(self.positions, np.float64).reshape(-1, 3)
        self.triangles = np.asarray(self.triangles, np.int64).reshape(-1, 3)
        self.material_idx = np.asarray(self.material_idx, np.int64).reshape(-1)
        self.world_radiance = np.maximum(np.nan_to_num(np.asarray(self.world_radiance, np.float64).reshape(3)), 0.0)
        if self.normals is not None:
            normals = np.asarray(self.normals)
            self.normals = normals.astype(np.float32 if normals.dtype == np.float32 else np.float64,
                                          copy=False).reshape(-1, 3, 3)
            if len(self.normals) != len(self.triangles):
                raise ValueError(f"normals has {len(self.normals)} rows for {len(self.triangles)} triangles")
            if not np.isfinite(self.normals).all():
                self.normals = np.where(np.isfinite(self.normals), self.normals, 0.0)
        if len(self.material_idx) != len(self.triangles):
            raise ValueError(f"material_idx has {len(self.material_idx)} rows for {len(self.triangles)} triangles")
        if len(self.triangles) and (self.triangles.min() < 0 or self.triangles.max() >= len(self.positions)):
            raise ValueError("triangle vertex index out of range")
        n_mat = len(self.materials.albedo)
        if len(self.material_idx) and (self.material_idx.min() < 0 or self.material_idx.max() >= n_mat):
            raise ValueError("material index out of range")
        if self.placements is not None:
            if self.attributes is not None or self.instances is not None:
                raise ValueError("placements cannot carry per-corner attributes or Instances: write them out")
            rows = self.placements.materials()
            if len(rows) and (rows.min() < 0 or rows.max() >= n_mat):
                raise ValueError("material index of a prototype out of range")

    def used_materials(self):
        """(K,) int64 the material rows the scene's triangles and placed prototypes use."""
        used = np.unique(self.material_idx) if len(self.material_idx) else np.zeros(0, np.int64)
        if self.placements is not None:
            used = np.union1d(used, self.placements.materials())
        return used

    def flattened(self, prototypes=None):
        """This scene with the copies of ``prototypes`` ((P,) bool, default all) written out as triangles after the
        scene's own (placement.place), the other copies left placed."""
        if self.placements is None:
            return self
        n_proto = len(self.placements.prototypes)
        chosen = np.ones(n_proto, bool) if prototypes is None else np.asarray(prototypes, bool)
        written, kept = self.placements.subset(chosen), self.placements.subset(~chosen)
        if written is None:
            return dataclasses.replace(self, placements=kept)
        extra = place(written.prototypes, written.proto, written.world)
        n_tri = len(self.triangles)

        def corners(own, theirs, fill):       # per-triangle arrays: one part without them gets ``fill``
            if own is None and theirs is None:
                return None
            own = fill(self.positions[None], self.triangles)[0] if own is None else own
            theirs = fill(extra["positions"][None], extra["triangles"])[0] if theirs is None else theirs
            return np.concatenate([own.astype(theirs.dtype, copy=False), theirs])

        zeros_uv = lambda positions, tri: np.zeros((1, len(tri), 3, 2), np.float32)
        own_index = np.zeros(n_tri) if self.object_index is None else self.object_index
        return dataclasses.replace(
            self, positions=np.concatenate([self.positions, extra["positions"]]),
            triangles=np.concatenate([self.triangles, extra["triangles"] + len(self.positions)]),
            material_idx=np.concatenate([self.material_idx, extra["material_idx"]]),
            normals=corners(self.normals, extra["normals"], face_normals),
            object_index=np.concatenate([own_index, extra["object_index"]]),
            uvs=corners(self.uvs, extra["uvs"], zeros_uv), placements=kept)

    def features(self):
        """What the scene needs modelled: counts of the materials and emitters its triangles use."""
        used = self.used_materials()
        emission = self.materials.emission[used]
        emissive_rows = used[emission.max(axis=1) > 0] if len(used) else used
        emissive_tri = np.isin(self.material_idx, emissive_rows) if len(used) else np.zeros(0)
        return {
            **self.materials.lobe_counts(used),
            "emissive": int(np.sum(emission.max(axis=1) > 0)) if len(used) else 0,
            "emitter_triangles": int(np.sum(emissive_tri)) + self._placed_emitter_triangles(emissive_rows),
            "world": bool(self.world_radiance.max() > 0) if self.world is None else not self.world.black,
            "environment_image": self.world is not None and self.world.image is not None,
            "lights": 0 if self.lights is None else len(self.lights),
            **self._textured(used),
            "light_kinds": {} if self.lights is None else self._light_kinds(),
            "placed": 0 if self.placements is None else len(self.placements.proto),
        }

    def _placed_emitter_triangles(self, emissive_rows):
        """Triangles of emissive materials the placed copies make (each copy's)."""
        if self.placements is None or not len(emissive_rows):
            return 0
        per_proto = np.array([np.isin(p.material_idx, emissive_rows).sum() for p in self.placements.prototypes])
        return int(per_proto[self.placements.proto].sum())

    def _textured(self, used):
        """How many used materials run a shader program, and the node labels those programs evaluate."""
        programs = [self.materials.programs[m] for m in used] if self.materials.programs else []
        programs = [p for p in programs if p is not None]
        return {"textured": len(programs), "nodes": sorted({n for p in programs for n in p.nodes})}

    def _light_kinds(self):
        from .lights.light_set import KIND_NAMES
        kinds, counts = np.unique(np.asarray(self.lights.kind, np.int64), return_counts=True)
        return {KIND_NAMES[k].lower(): int(c) for k, c in zip(kinds, counts)}

    def describe(self):
        """The stats line's account of what is modelled, e.g. "5 diffuse, 1 emissive (2 triangles), world"."""
        f = self.features()
        parts = [f"{f['diffuse']} diffuse"] + [f"{f[k]} {k}" for k in ("glossy", "glass", "transparent") if f[k]]
        if f["emissive"]:
            parts.append(f"{f['emissive']} emissive ({f['emitter_triangles']} triangles)")
        if f["placed"]:
            parts.append(f"{f['placed']:,} placed copies of {len(np.unique(self.placements.proto))} meshes")
        if f["textured"]:
            parts.append(f"{f['textured']} textured ({', '.join(f['nodes'])})")
        for kind, count in f["light_kinds"].items():
            parts.append(f"{count} {kind} light{'s' if count > 1 else ''}")
        if f["environment_image"]:
            parts.append("environment image" if f["world"] else "black environment image")
        else:
            parts.append("world" if f["world"] else "no world light")
        return ", ".join(parts)
