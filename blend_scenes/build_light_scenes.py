"""Build one small scene per Blender light type (a diffuse floor seen from above) and write their JSON sidecars.

Run from the repository root:

    .venv/bin/python blend_scenes/build_light_scenes.py [scene ...]

Each scene: a Lambertian floor (Diffuse BSDF, albedo 0.8, roughness 0) filling the view of a camera 3 m above it
looking straight down (+Y up in the picture), 64 x 64 pixels, a black world and exactly one light object, hidden
from camera rays, so every pixel is (0.8 / pi) x the floor irradiance averaged over its footprint: a closed form
(tests/light_closed_forms.py) that pins Blender's light units. ``tests/refs/make_refs.py`` renders each with
Cycles and records how far Cycles is from that closed form. Shared helpers come from build_scenes.py.
"""
import math
import os
import sys

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests"))
import build_scenes as bs  # noqa: E402
import light_closed_forms as cf  # noqa: E402

RESOLUTION = (64, 64)
CAMERA_HEIGHT = 3.0
FOV_DEG = 2 * math.degrees(math.atan(0.4))   # the view spans +-1.2 m of floor
ALBEDO = 0.8
SAMPLES, SEEDS = 256, list(range(1, 17))   # 16 seeds: a per-pixel stderr good enough for z-tests

# One light per scene, in Blender's own properties (what the sidecar records and the closed forms read).
LIGHTS = {
    "light_point": dict(type="POINT", location=(0.0, 0.0, 1.0), energy=100.0, radius=0.1, soft_falloff=False,
                        note="sphere light (Soft Falloff off): E = P/(4 pi) cos / d^2 exactly"),
    "light_point_soft": dict(type="POINT", location=(0.0, 0.0, 1.0), energy=100.0, radius=0.25, soft_falloff=True,
                             note="Blender's default Soft Falloff: a disk of radius r facing the shading point, "
                                  "E = P/(4 pi) cos / (d^2 + r^2)"),
    "light_spot": dict(type="SPOT", location=(0.0, 0.0, 1.2), energy=100.0, radius=0.0, spot_size=math.radians(70),
                       spot_blend=0.4, note="delta spot pointing down: E = P/(4 pi) smoothstep mask cos / d^2"),
    "light_sun": dict(type="SUN", location=(0.0, 0.0, 2.0), rotation_euler=(math.radians(30), 0.0, 0.0),
                      energy=3.0, angle=math.radians(10),
                      note="sun 30 degrees from the zenith, 10 degree disk: E = S cos 30 everywhere"),
    "light_area_rect": dict(type="AREA", location=(0.0, 0.0, 1.0), rotation_euler=(0.0, 0.0, math.radians(20)),
                            energy=50.0, shape="RECTANGLE", size=0.6, size_y=0.3,
                            note="rectangle facing down: Lambert's polygon formula, L = P / (pi A)"),
    "light_area_disk": dict(type="AREA", location=(0.0, 0.0, 0.8), energy=30.0, shape="DISK", size=0.5,
                            note="disk facing down: on axis E = pi L R^2 / (h^2 + R^2), L = P / (pi (pi/4) d^2)"),
    "light_area_spread": dict(type="AREA", location=(0.0, 0.0, 0.8), energy=30.0, shape="SQUARE", size=0.5,
                              spread=math.radians(45),
                              note="square with spread 45 degrees: Cycles' soft-box factor "
                                   "(tan(s/2) - tan t) / (tan(s/2) - s/2), by quadrature"),
}


def add_light(scene, spec):
    data = bpy.data.lights.new("Light", spec["type"])
    data.energy = spec["energy"]
    data.color = spec.get("color", (1.0, 1.0, 1.0))
    if spec["type"] in ("POINT", "SPOT"):
        data.shadow_soft_size = spec["radius"]
        data.use_soft_falloff = spec.get("soft_falloff", True)
    if spec["type"] == "SPOT":
        data.spot_size, data.spot_blend = spec["spot_size"], spec["spot_blend"]
    if spec["type"] == "SUN":
        data.angle = spec["angle"]
    if spec["type"] == "AREA":
        data.shape, data.size = spec["shape"], spec["size"]
        data.size_y = spec.get("size_y", spec["size"])
        data.spread = spec.get("spread", math.pi)
    obj = bpy.data.objects.new("Light", data)
    obj.location = spec["location"]
    obj.rotation_euler = spec.get("rotation_euler", (0.0, 0.0, 0.0))
    obj.visible_camera = False          # the picture is the floor only
    scene.collection.objects.link(obj)


def camera_looking_down(scene):
    cam_data = bpy.data.cameras.new("Camera")
    cam_data.type, cam_data.sensor_fit, cam_data.angle = 'PERSP', 'AUTO', math.radians(FOV_DEG)
    cam_data.clip_start, cam_data.clip_end = 0.01, 100.0
    cam = bpy.data.objects.new("Camera", cam_data)
    cam.location = (0.0, 0.0, CAMERA_HEIGHT)
    cam.rotation_euler = (0.0, 0.0, 0.0)      # Blender camera: looks along local -Z, +Y up
    scene.collection.objects.link(cam)
    scene.camera = cam
    return {"location": [0.0, 0.0, CAMERA_HEIGHT], "forward": [0, 0, -1], "up": [0, 1, 0], "fov_deg": FOV_DEG}


def expected_values(sidecar):
    """Analytic floor irradiance at the image centre and pixel values (centre 2 x 2 block, whole image)."""
    image = cf.floor_radiance_image(sidecar, subsamples=2 if sidecar["light"].get("spread", math.pi) < math.pi
                                    else 4)
    h, w = image.shape
    centre = image[h // 2 - 1:h // 2 + 1, w // 2 - 1:w // 2 + 1].mean()
    E0 = cf.light_irradiance(sidecar["light"], np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))[0]
    return {"floor_irradiance_at_origin": float(E0),
            "floor_radiance_at_origin": float(ALBEDO / math.pi * E0),
            "centre_2x2_pixel_value": float(centre),
            "image_mean": float(image.mean()),
            "pixel_min": float(image.min()), "pixel_max": float(image.max()),
            "formula": "pixel = albedo / pi x (floor irradiance averaged over the pixel's footprint)"}


def build(name):
    spec = dict(LIGHTS[name])
    cycles = bs.cycles_settings(samples=SAMPLES, max_bounces=2)
    scene = bs.new_scene(RESOLUTION, cycles)
    bs.set_world(scene, (0.0, 0.0, 0.0), 0.0)
    floor = bs.diffuse_material("Floor", (ALBEDO,) * 3)
    bs.mesh_object(scene, "Floor", *bs.quad((0, 0, 0), (4, 0, 0), (0, 4, 0)), floor)   # 8 x 8 m, faces +Z
    camera = camera_looking_down(scene)
    add_light(scene, spec)
    light = {k: (list(v) if isinstance(v, tuple) else v) for k, v in spec.items()}
    sidecar = {
        "name": name,
        "description": f"One {spec['type'].lower()} light over a Lambertian floor (albedo {ALBEDO}), camera "
                       f"{CAMERA_HEIGHT} m above looking straight down, black world; the light is hidden from "
                       f"camera rays. {spec['note']}. Pins Blender's light units against a closed form and Cycles.",
        "resolution": list(RESOLUTION),
        "camera": camera,
        "floor": {"albedo": ALBEDO, "z": 0.0, "half_size": 4.0},
        "light": light,
        "reference": f"tests/refs/{name}_cycles.exr",
        "cycles": {**cycles, "seeds": SEEDS},
    }
    sidecar["expected"] = expected_values(sidecar)
    bs.save(name, sidecar)


if __name__ == "__main__":
    for scene_name in sys.argv[1:] or list(LIGHTS):
        build(scene_name)
    bs.addon_loader.exit_process(0)
