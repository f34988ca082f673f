"""Build Kajiya's test scenes from an empty file and write their JSON sidecars.

Run from the repository root:

    .venv/bin/python blend_scenes/build_scenes.py [scene ...]

Each scene function builds one scene with bpy, saves ``blend_scenes/<name>.blend`` and writes
``blend_scenes/<name>.json`` (what the scene tests, its analytic values, and the Cycles settings that
``tests/refs/make_refs.py`` uses for the reference).  Nothing here is random.

Conventions shared by every scene, chosen so that Cycles and Kajiya model the same physics:
- materials are a bare Diffuse BSDF (roughness 0, i.e. Lambertian) or Emission, never Principled;
- no light objects: emission comes from meshes or the world only;
- meshes are flat shaded and their faces point into the space the camera sees;
- the camera looks along world +Y (Blender camera: local -Z forward, local +Y up, rotation (90°, 0, 0));
- Cycles' Emission shader emits from both sides of a face.

Measured Cycles values (``cycles_measured``) are written into the sidecars by tests/refs/make_refs.py; this
script keeps that block when it rewrites a sidecar, so re-run tests/refs/make_refs.py after changing a scene.
"""

import json
import math
import os
import sys

import bpy
import bmesh  # only importable after bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tools"))
import addon_loader  # noqa: E402  (the repository as the Kajiya extension, so the files open with Kajiya selected)

compat = addon_loader.compat()  # version helpers: this script runs on every supported Blender

WHITE = (0.73, 0.73, 0.73)
RED = (0.63, 0.065, 0.05)
GREEN = (0.14, 0.45, 0.091)

# Cube corners indexed by bits (x, y, z): i = x + 2y + 4z; faces wound counter-clockwise seen from outside.
CUBE_FACES_OUTWARD = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]


# --- Cycles settings for the references (applied to the saved scene and recorded in the sidecar) ---

def cycles_settings(samples, max_bounces, **overrides):
    """Cycles as a plain path tracer: box filter one pixel wide, no denoiser, no adaptive sampling, no clamping,
    no glossy blur, caustics on, per-type bounce limits far above max_bounces so only max_bounces truncates."""
    settings = {
        "device": "CPU",
        "samples": samples,
        "seed": 0,
        "use_animated_seed": False,
        "sampling_pattern": "TABULATED_SOBOL",  # Owen-scrambled Sobol: each seed is an independent scramble
        "pixel_filter_type": "BOX",
        "filter_width": 1.0,
        "use_denoising": False,
        "use_adaptive_sampling": False,
        "time_limit": 0.0,
        "sample_clamp_direct": 0.0,
        "sample_clamp_indirect": 0.0,
        "light_sampling_threshold": 0.0,  # 0 = never drop light samples
        "blur_glossy": 0.0,
        "caustics_reflective": True,
        "caustics_refractive": True,
        "use_light_tree": True,
        "use_guiding": False,
        "direct_light_sampling_type": "MULTIPLE_IMPORTANCE_SAMPLING",
        "min_light_bounces": 0,  # Russian roulette from the first bounce (unbiased)
        "max_bounces": max_bounces,
        "diffuse_bounces": 64,
        "glossy_bounces": 64,
        "transmission_bounces": 64,
        "volume_bounces": 64,
        "transparent_max_bounces": 64,
        "film_exposure": 1.0,
    }
    settings.update(overrides)
    return settings


# --- Small builders ---

def new_scene(resolution, cycles):
    """Reset to an empty file and set the render options every scene shares."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = 'CYCLES'
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.render.use_motion_blur = False
    scene.frame_start = scene.frame_end = scene.frame_current = 1
    scene.view_settings.view_transform = 'Standard'
    scene.view_settings.look = 'None'
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    for key, value in cycles.items():
        setattr(scene.cycles, key, value)
    # Saved with Kajiya selected and Cycles' bounce limit, so both engines render the same light paths.
    addon_loader.register()
    scene.render.engine = 'KAJIYA'
    scene.kajiya.max_bounces = cycles["max_bounces"]
    return scene


def set_world(scene, color, strength):
    """World = one Background node; color (r, g, b), strength in radiance units (W/m²/sr)."""
    world = bpy.data.worlds.new("World")
    tree = compat.ensure_node_tree(world)
    tree.nodes.clear()
    nodes, links = tree.nodes, tree.links
    background = nodes.new("ShaderNodeBackground")
    background.inputs["Color"].default_value = (*color, 1.0)
    background.inputs["Strength"].default_value = strength
    out = nodes.new("ShaderNodeOutputWorld")
    links.new(background.outputs["Background"], out.inputs["Surface"])
    scene.world = world


def _new_material(name):
    mat = bpy.data.materials.new(name)
    tree = compat.ensure_node_tree(mat)
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    return mat, tree.nodes, tree.links, out


def _diffuse_node(nodes, color):
    node = nodes.new("ShaderNodeBsdfDiffuse")
    node.inputs["Color"].default_value = (*color, 1.0)
    node.inputs["Roughness"].default_value = 0.0  # Lambertian, not Oren-Nayar
    return node


def _emission_node(nodes, color, strength):
    node = nodes.new("ShaderNodeEmission")
    node.inputs["Color"].default_value = (*color, 1.0)
    node.inputs["Strength"].default_value = strength  # radiance = color * strength
    return node


def diffuse_material(name, color):
    mat, nodes, links, out = _new_material(name)
    links.new(_diffuse_node(nodes, color).outputs["BSDF"], out.inputs["Surface"])
    return mat


def emission_material(name, color, strength):
    mat, nodes, links, out = _new_material(name)
    links.new(_emission_node(nodes, color, strength).outputs["Emission"], out.inputs["Surface"])
    return mat


def diffuse_plus_emission_material(name, albedo, radiance):
    """Add Shader(Diffuse BSDF albedo, Emission color 1 strength radiance)."""
    mat, nodes, links, out = _new_material(name)
    add = nodes.new("ShaderNodeAddShader")
    links.new(_diffuse_node(nodes, albedo).outputs["BSDF"], add.inputs[0])
    links.new(_emission_node(nodes, (1.0, 1.0, 1.0), radiance).outputs["Emission"], add.inputs[1])
    links.new(add.outputs["Shader"], out.inputs["Surface"])
    return mat


def mesh_object(scene, name, verts, faces, material, location=(0, 0, 0), rotation_z_deg=0.0):
    """A flat-shaded mesh object from vertex and face lists (object space) with one material."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(map(float, v)) for v in verts], [], [tuple(f) for f in faces])
    mesh.validate()
    mesh.shade_flat()
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    obj.rotation_euler = (0.0, 0.0, math.radians(rotation_z_deg))
    scene.collection.objects.link(obj)
    return obj


def quad(center, u, v):
    """Vertices and face of the quad center ± u ± v; its normal points along u × v."""
    c, u, v = (np.asarray(a, float) for a in (center, u, v))
    return [c - u - v, c + u - v, c + u + v, c - u + v], [(0, 1, 2, 3)]


def ceiling_with_hole(z, half, hole_half):
    """A square ceiling [-half, half]^2 at height z with a centered square hole; faces point down (-Z)."""
    outer = [(-half, -half), (half, -half), (half, half), (-half, half)]
    inner = [(-hole_half, -hole_half), (hole_half, -hole_half), (hole_half, hole_half), (-hole_half, hole_half)]
    verts = [(x, y, z) for x, y in outer + inner]
    # ring of four quads between the outer (0..3) and inner (4..7) loops, wound clockwise seen from below
    faces = [(i, 4 + i, 4 + (i + 1) % 4, (i + 1) % 4) for i in range(4)]
    return verts, faces


def box(size, inward=False):
    """Axis-aligned box centered at the origin; faces point outward (or inward for a room)."""
    half = np.asarray(size, float) / 2
    verts = [((i & 1) * 2 - 1, ((i >> 1) & 1) * 2 - 1, ((i >> 2) & 1) * 2 - 1) * half for i in range(8)]
    faces = [f[::-1] for f in CUBE_FACES_OUTWARD] if inward else CUBE_FACES_OUTWARD
    return verts, faces


def camera_looking_plus_y(scene, location, fov_deg):
    """Perspective camera at location looking along +Y, up +Z; fov is the full angle of the square frame."""
    cam_data = bpy.data.cameras.new("Camera")
    cam_data.type = 'PERSP'
    cam_data.sensor_fit = 'AUTO'
    cam_data.angle = math.radians(fov_deg)
    cam_data.clip_start = 0.01
    cam_data.clip_end = 100.0
    cam = bpy.data.objects.new("Camera", cam_data)
    cam.location = location
    cam.rotation_euler = (math.radians(90.0), 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    return {"location": list(location), "forward": [0, 1, 0], "up": [0, 0, 1], "fov_deg": fov_deg}


def save(name, sidecar):
    """Save blend_scenes/<name>.blend and its sidecar, keeping measured Cycles values already in the sidecar."""
    blend_path = os.path.join(HERE, name + ".blend")
    json_path = os.path.join(HERE, name + ".json")
    if os.path.exists(blend_path):
        os.remove(blend_path)  # no .blend1 backup next to the committed file
    bpy.ops.wm.save_as_mainfile(filepath=blend_path, compress=True)
    if os.path.exists(json_path):
        with open(json_path) as f:
            old = json.load(f)
        if "cycles_measured" in old:
            sidecar["cycles_measured"] = old["cycles_measured"]
    with open(json_path, "w") as f:
        json.dump(sidecar, f, indent=2)
        f.write("\n")
    print(f"wrote {os.path.relpath(blend_path)} and {os.path.relpath(json_path)}")


# --- Scenes ---

def build_cornell_box():
    """Classic Cornell box, 2 m room, open front at y = -1, an emissive quad filling a hole in the ceiling.

    The light sits flush in an opening (as in the original Cornell box) rather than just below the ceiling: a quad
    hanging 1 cm below would light the ceiling above it through its back face (mesh emission is two-sided), and
    that bright patch, seen only through the 1 cm slit, makes rare fireflies that no per-pixel test can average.
    """
    name, resolution = "cornell_box", (256, 256)
    cycles = cycles_settings(samples=256, max_bounces=8)
    scene = new_scene(resolution, cycles)
    set_world(scene, (0.0, 0.0, 0.0), 0.0)
    white, red, green = (diffuse_material(n, c) for n, c in (("White", WHITE), ("Red", RED), ("Green", GREEN)))
    light_color, light_strength = (1.0, 0.85, 0.6), 15.0
    light = emission_material("Light", light_color, light_strength)

    # Room x in [-1, 1], y in [-1, 1], z in [0, 2]; every wall faces the inside.
    mesh_object(scene, "Floor", *quad((0, 0, 0), (1, 0, 0), (0, 1, 0)), white)
    mesh_object(scene, "Ceiling", *ceiling_with_hole(2.0, 1.0, 0.25), white)
    mesh_object(scene, "BackWall", *quad((0, 1, 1), (1, 0, 0), (0, 0, 1)), white)
    mesh_object(scene, "LeftWall", *quad((-1, 0, 1), (0, 1, 0), (0, 0, 1)), red)
    mesh_object(scene, "RightWall", *quad((1, 0, 1), (0, 0, 1), (0, 1, 0)), green)
    mesh_object(scene, "Light", *quad((0, 0, 2.0), (0, 0.25, 0), (0.25, 0, 0)), light)  # 0.5 x 0.5 m, faces -Z
    mesh_object(scene, "ShortBox", *box((0.6, 0.6, 0.6)), white, location=(0.33, -0.25, 0.3), rotation_z_deg=-18.0)
    mesh_object(scene, "TallBox", *box((0.6, 0.6, 1.2)), white, location=(-0.33, 0.3, 0.6), rotation_z_deg=17.0)
    camera = camera_looking_plus_y(scene, (0.0, -3.9, 1.0), 39.3)

    save(name, {
        "name": name,
        "description": "Classic Cornell box (diffuse walls, red left, green right, two white boxes, one emissive "
                       "ceiling quad, black world). Tests global illumination, colour bleeding and absolute "
                       "radiance against a Cycles reference; the red wall is on the left of the picture and the "
                       "light at the top (pins image orientation).",
        "resolution": list(resolution),
        "camera": camera,
        "emitter": {"object": "Light", "radiance": [c * light_strength for c in light_color], "area_m2": 0.25,
                    "normal": [0, 0, -1], "two_sided": True,
                    "note": "Cycles' Emission is two-sided: the back of the quad emits up, out of the room"},
        "expected": {"emitter_pixels_rgb": [c * light_strength for c in light_color]},  # camera sees the front
        "reference": "tests/refs/cornell_box_cycles.exr",
        "cycles": {**cycles, "seeds": [1, 2, 3, 4]},
    })


def furnace_pixel_classes(resolution, fov_deg, distance, r_inscribed, r_circumscribed):
    """Rows (top to bottom) of '#' (pixel wholly on the sphere), '.' (wholly background), '+' (silhouette).

    The sphere is centered on the optical axis, so its silhouette in the tan-plane (z = 1) is a disk of radius
    tan(asin(r / distance)); a pixel's footprint reaches at most half its diagonal from its center."""
    w, h = resolution
    t = math.tan(math.radians(fov_deg) / 2)
    pixel = 2 * t / w
    x = ((np.arange(w) + 0.5) / w * 2 - 1) * t
    y = ((np.arange(h) + 0.5) / h * 2 - 1) * t * h / w
    rho = np.hypot(x[None, :], y[:, None])
    reach = pixel * math.sqrt(2) / 2
    r_in = math.tan(math.asin(r_inscribed / distance))
    r_out = math.tan(math.asin(r_circumscribed / distance))
    classes = np.full((h, w), "+")
    classes[rho + reach < r_in] = "#"
    classes[rho - reach > r_out] = "."
    return ["".join(row) for row in classes]


def build_furnace():
    """Open white furnace: a diffuse 0.8 ico sphere under a uniform white world."""
    name, resolution = "furnace", (64, 64)
    cycles = cycles_settings(samples=16, max_bounces=8, direct_light_sampling_type="FORWARD_PATH_TRACING")
    scene = new_scene(resolution, cycles)
    set_world(scene, (1.0, 1.0, 1.0), 1.0)
    albedo = 0.8

    bm = bmesh.new()
    bmesh.ops.create_icosphere(bm, subdivisions=3, radius=1.0)
    verts = [tuple(v.co) for v in bm.verts]
    faces = [tuple(v.index for v in f.verts) for f in bm.faces]
    # Inscribed radius of the polyhedron: the smallest distance from the center to a face plane.
    r_inscribed = min(abs(f.normal.dot(f.verts[0].co)) for f in bm.faces)
    r_circumscribed = max(v.co.length for v in bm.verts)
    bm.free()
    mesh_object(scene, "Sphere", verts, faces, diffuse_material("Grey", (albedo,) * 3))

    distance = 5.0
    fov_deg = 2 * math.degrees(math.atan(2 * math.tan(math.asin(1 / distance))))  # sphere spans half the frame
    camera = camera_looking_plus_y(scene, (0.0, -distance, 0.0), fov_deg)
    classes = furnace_pixel_classes(resolution, fov_deg, distance, r_inscribed, r_circumscribed)

    save(name, {
        "name": name,
        "description": "Open white furnace: a convex Lambertian sphere of albedo 0.8 (ico sphere, 3 subdivisions, "
                       "radius 1) under a constant world of radiance 1. Every path leaves the sphere after one "
                       "reflection, so a sphere pixel is exactly 0.8 and a background pixel exactly 1.0 (with BSDF "
                       "sampling only the estimate is exact at 1 spp). Tests world lighting, the BSDF sampling "
                       "weight and energy conservation.",
        "resolution": list(resolution),
        "camera": camera,
        "sphere": {"radius": 1.0, "inscribed_radius": r_inscribed, "circumscribed_radius": r_circumscribed,
                   "faces": len(faces)},
        "expected": {
            "sphere": albedo,
            "background": 1.0,
            "pixel_classes": classes,
            "pixel_classes_legend": "rows top to bottom; '#' pixel wholly on the sphere (expects 0.8), "
                                    "'.' wholly background (expects 1.0), '+' silhouette (between)",
        },
        "reference": None,
        "cycles": cycles,
    })


def build_closed_box():
    """Camera at the center of a closed cube whose faces are all diffuse 0.8 plus emission 0.2."""
    name, resolution = "closed_box", (32, 32)
    # Forward path tracing (no light sampling) and no Russian roulette: the estimate is exact at any spp.
    cycles = cycles_settings(samples=4, max_bounces=4, direct_light_sampling_type="FORWARD_PATH_TRACING",
                             min_light_bounces=64)
    scene = new_scene(resolution, cycles)
    set_world(scene, (0.0, 0.0, 0.0), 0.0)
    albedo, radiance = 0.8, 0.2
    mesh_object(scene, "Box", *box((2.0, 2.0, 2.0), inward=True),
                diffuse_plus_emission_material("GlowingWall", (albedo,) * 3, radiance))
    camera = camera_looking_plus_y(scene, (0.0, 0.0, 0.0), 90.0)

    series = [0, 1, 2, 4, 12]
    # Cycles' max_bounces = N keeps paths of up to N + 1 reflections (checked by tests/refs/make_refs.py):
    # L = sum_{k=0}^{N+1} Le rho^k = Le (1 - rho^(N+2)) / (1 - rho).
    per_n = {str(n): round(radiance * (1 - albedo ** (n + 2)) / (1 - albedo), 12) for n in series}
    save(name, {
        "name": name,
        "description": "Camera inside a closed cube (size 2, faces pointing inward), every face Diffuse 0.8 + "
                       "Emission 0.2. Each pixel is a geometric series in the path depth, so the image pins the "
                       "max-bounces convention: with BSDF sampling only, every pixel is exact at any spp.",
        "resolution": list(resolution),
        "camera": camera,
        "expected": {
            "albedo": albedo,
            "emitted_radiance": radiance,
            "convention": "Cycles: max_bounces = N keeps paths of up to N+1 reflections",
            "formula": "Le * (1 - rho^(N+2)) / (1 - rho)",
            "per_max_bounces": per_n,
            "infinite_bounces": round(radiance / (1 - albedo), 12),
        },
        "reference": None,
        "cycles": {**cycles, "max_bounces_series": [0, 1, 2, 4]},
    })


def _node_material(name, node_type, **inputs):
    """A material whose surface is one shader node of ``node_type`` with the given inputs (and attributes)."""
    mat, nodes, links, out = _new_material(name)
    node = nodes.new(node_type)
    for key, value in inputs.items():
        if key in node.inputs:
            node.inputs[key].default_value = value
        else:
            setattr(node, key, value)
    links.new(node.outputs[0], out.inputs["Surface"])
    return mat


def smooth_sphere(scene, name, location, radius, material):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=radius, location=location)
    obj = bpy.context.active_object
    obj.name = name
    obj.data.shade_smooth()
    obj.data.materials.append(material)
    return obj


def build_spheres():
    """Mirror, glass and glossy spheres on a diffuse floor before a wall, under one rectangular area light."""
    name, resolution = "spheres", (128, 96)
    cycles = cycles_settings(samples=1024, max_bounces=8)
    scene = new_scene(resolution, cycles)
    set_world(scene, (0.05, 0.05, 0.05), 1.0)
    floor = diffuse_material("Floor", (0.6, 0.6, 0.6))
    wall = diffuse_material("Wall", (0.5, 0.55, 0.7))
    mesh_object(scene, "Floor", *quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), floor)
    mesh_object(scene, "Wall", *quad((0, 1.5, 1.5), (3, 0, 0), (0, 0, 1.5)), wall)
    # GGX (single scattering) everywhere, the microfacet model Kajiya implements
    mirror = _node_material("Mirror", "ShaderNodeBsdfGlossy", Color=(0.9, 0.9, 0.9, 1.0), Roughness=0.0,
                            distribution='GGX')
    glass = _node_material("Glass", "ShaderNodeBsdfGlass", Color=(1.0, 1.0, 1.0, 1.0), Roughness=0.0, IOR=1.5,
                           distribution='GGX')
    glossy = _node_material("Glossy", "ShaderNodeBsdfPrincipled", **{
        "Base Color": (0.8, 0.3, 0.1, 1.0), "Metallic": 1.0, "Roughness": 0.35, "distribution": 'GGX'})
    smooth_sphere(scene, "MirrorBall", (-1.1, 0.2, 0.5), 0.5, mirror)
    smooth_sphere(scene, "GlassBall", (0.0, -0.2, 0.5), 0.5, glass)
    smooth_sphere(scene, "GlossyBall", (1.1, 0.2, 0.5), 0.5, glossy)
    light_data = bpy.data.lights.new("Area", 'AREA')
    light_data.shape = 'RECTANGLE'
    light_data.size, light_data.size_y = 1.5, 0.75
    light_data.energy = 300.0
    light = bpy.data.objects.new("Area", light_data)
    light.location = (0.3, -0.6, 2.6)
    light.rotation_euler = (math.radians(-15.0), 0.0, 0.0)
    scene.collection.objects.link(light)
    camera = camera_looking_plus_y(scene, (0.0, -4.2, 1.0), 40.0)
    bpy.data.objects["Camera"].rotation_euler = (math.radians(84.0), 0.0, 0.0)
    save(name, {
        "name": name,
        "description": "Mirror (Glossy BSDF, roughness 0), clear glass (Glass BSDF, IOR 1.5) and rough copper-like "
                       "metal (Principled, metallic 1, roughness 0.35) smooth-shaded spheres on a diffuse floor "
                       "before a wall, lit by one 300 W rectangular area light and a dim world. Tests delta lobes, "
                       "refraction, GGX, smooth shading and area-light MIS against Cycles (mean and relMSE).",
        "resolution": list(resolution),
        "camera": camera,
        "expected": {},
        "reference": "tests/refs/spheres_cycles.exr",
        "cycles": {**cycles, "seeds": [1, 2, 3, 4]},
    })


SCENES = {"cornell_box": build_cornell_box, "furnace": build_furnace, "closed_box": build_closed_box,
          "spheres": build_spheres}

if __name__ == "__main__":
    names = sys.argv[1:] or list(SCENES)
    for scene_name in names:
        SCENES[scene_name]()
    addon_loader.exit_process(0)
