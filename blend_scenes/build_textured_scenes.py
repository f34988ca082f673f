"""Build the textured test scenes (images generated here, procedural textures, normal maps, colour attributes,
alpha cut-outs) and write their JSON sidecars.

Run from the repository root, with the oldest supported Blender so that every line opens the files:

    ./kajiya python --blender 4.2 blend_scenes/build_textured_scenes.py [scene ...]

Scenes (small, so the Cycles references of tests/refs/make_refs.py are cheap):
- textured_room: a room with an image-textured floor (a generated sRGB image, Linear, tiled by a Mapping node),
  a procedural back wall (Noise, Checker and Voronoi into a Principled base colour and roughness), a cube coloured
  by a corner-domain byte Color Attribute, lit by an area light under the ceiling.
- normal_mapped: a smooth UV sphere with a tangent-space normal map (generated Non-Color image) on a plane whose
  normal map feeds a Bump node driven by a Wave texture; a sun and a blue-grey world.
- alpha_leaves: three leaf planes whose Principled Base Color and Alpha come from a generated leaf image (alpha
  cut-outs) in front of a diffuse backdrop, lit by an area light (the leaves cast shadows through their cut-outs).

Every image is made from NumPy arrays here (no outside assets) and packed into the .blend (image.pack()), so the
files are self-contained. Nothing here is random but fixed-seed generators. Shared helpers come from
build_scenes.py; the sidecar keeps the "cycles_measured" block written by the reference script.
"""
import math
import os
import sys

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import build_scenes as bs  # noqa: E402

compat = bs.compat
SAMPLES, SEEDS, FLOOR_SEED, FLOOR_SPP = 1024, [1, 2, 3, 4], 101, 64


# --- Images, generated ---------------------------------------------------------------------------------------------

def packed_image(name, pixels, colorspace):
    """A byte image from (H, W, 4) values in [0, 1] (rows bottom to top, as Blender stores them), packed."""
    h, w = pixels.shape[:2]
    img = bpy.data.images.new(name, w, h, alpha=True, float_buffer=False)
    img.colorspace_settings.name = colorspace
    img.alpha_mode = 'STRAIGHT'
    img.pixels.foreach_set(np.ascontiguousarray(np.clip(pixels, 0.0, 1.0), np.float32).ravel())
    img.pack()
    return img


def tile_image(size=64):
    """Floor tiles: 4 x 4 tiles of three clay colours with grout lines and a soft per-tile gradient (sRGB)."""
    rng = np.random.default_rng(12)
    palette = np.array([[0.72, 0.45, 0.30], [0.55, 0.33, 0.22], [0.80, 0.66, 0.48]])
    tiles = rng.integers(0, 3, (4, 4))
    y, x = np.mgrid[0:size, 0:size] + 0.5
    t = size / 4
    ti, tj = (y // t).astype(int), (x // t).astype(int)
    fy, fx = (y % t) / t, (x % t) / t
    colour = palette[tiles[ti, tj]] * (0.85 + 0.3 * fx[..., None] * fy[..., None])
    grout = (np.minimum(fx, 1 - fx) < 0.06) | (np.minimum(fy, 1 - fy) < 0.06)
    colour[grout] = (0.25, 0.24, 0.22)
    return np.concatenate([colour, np.ones((size, size, 1))], axis=-1)


def normal_image(height, du, dv, strength):
    """A tangent-space normal map (Non-Color) from a height field sampled on the texel centres:
    n = normalize(-strength dh/du, -strength dh/dv, 1), encoded 0.5 n + 0.5 (rows bottom to top = v upward)."""
    dh_dv, dh_du = np.gradient(height, dv, du)
    n = np.stack([-strength * dh_du, -strength * dh_dv, np.ones_like(height)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.concatenate([0.5 * n + 0.5, np.ones(height.shape + (1,))], axis=-1)


def sphere_normal_image(w=128, h=64):
    """Bumps for the UV sphere: periodic in u (the seam), fading at the poles."""
    v, u = (np.mgrid[0:h, 0:w] + 0.5) / np.array([h, w])[:, None, None]
    height = 0.02 * np.sin(2 * math.pi * 8 * u) * np.sin(math.pi * 6 * v) * np.sin(math.pi * v)
    return normal_image(height, 1.0 / w, 1.0 / h, strength=4.0)


def plane_normal_image(size=64):
    """Bevelled squares: a pyramid-frustum height per tile (one tile per image)."""
    v, u = (np.mgrid[0:size, 0:size] + 0.5) / size
    edge = np.minimum(np.minimum(u, 1 - u), np.minimum(v, 1 - v))
    height = 0.05 * np.clip(edge / 0.15, 0.0, 1.0)
    return normal_image(height, 1.0 / size, 1.0 / size, strength=1.0)


def leaf_image(w=64, h=64):
    """A leaf along v: alpha 1 inside |u - 0.5| < 0.38 sin(pi v)^0.8 (with a stem), green with a lighter midrib."""
    v, u = (np.mgrid[0:h, 0:w] + 0.5) / np.array([h, w])[:, None, None]
    half_width = 0.38 * np.sin(math.pi * np.clip((v - 0.08) / 0.9, 0.0, 1.0)) ** 0.8
    blade = np.abs(u - 0.5) < half_width
    stem = (np.abs(u - 0.5) < 0.03) & (v < 0.12)
    alpha = (blade | stem).astype(float)
    veins = np.exp(-((u - 0.5) / 0.025) ** 2) + 0.5 * np.exp(-((np.abs(u - 0.5) - 0.8 * (v - 0.3) % 0.18) / 0.02) ** 2)
    colour = np.stack([0.18 + 0.25 * veins, 0.45 + 0.3 * veins + 0.15 * v, 0.10 + 0.1 * veins], axis=-1)
    return np.concatenate([np.clip(colour, 0, 1), alpha[..., None]], axis=-1)


# --- Meshes and materials -------------------------------------------------------------------------------------------

def uv_mesh_object(scene, name, verts, faces, uvs, material, location=(0, 0, 0), rotation=(0, 0, 0)):
    """A flat-shaded mesh with one UV layer ``UVMap`` (uvs: one (u, v) per face corner, in face order)."""
    obj = bs.mesh_object(scene, name, verts, faces, material, location)
    obj.rotation_euler = rotation
    layer = obj.data.uv_layers.new(name="UVMap")
    layer.data.foreach_set("uv", np.asarray(uvs, np.float32).ravel())
    return obj


QUAD_UV = [(0, 0), (1, 0), (1, 1), (0, 1)]


def principled(name):
    """A material with a Principled BSDF wired to the output; returns (material, tree, bsdf)."""
    mat, nodes, links, out = bs._new_material(name)
    bsdf = nodes.new("ShaderNodeBsdfPrincipled")
    links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat, mat.node_tree, bsdf


def image_node(tree, image, interpolation='Linear', uv_scale=None):
    """An Image Texture node reading ``image`` at the UVs (through a Mapping node when uv_scale is given)."""
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation, tex.extension = image, interpolation, 'REPEAT'
    if uv_scale is not None:
        coord = tree.nodes.new("ShaderNodeTexCoord")
        mapping = tree.nodes.new("ShaderNodeMapping")
        mapping.vector_type = 'POINT'
        mapping.inputs["Scale"].default_value = (uv_scale, uv_scale, 1.0)
        tree.links.new(coord.outputs["UV"], mapping.inputs["Vector"])
        tree.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    return tex


def area_light(scene, name, location, rotation, size, energy, size_y=None):
    data = bpy.data.lights.new(name, 'AREA')
    data.shape = 'RECTANGLE'
    data.size, data.size_y = size, size if size_y is None else size_y
    data.energy = energy
    obj = bpy.data.objects.new(name, data)
    obj.location, obj.rotation_euler = location, rotation
    scene.collection.objects.link(obj)
    return obj


def base_sidecar(name, description, resolution, camera, cycles, checks):
    return {
        "name": name,
        "description": description,
        "resolution": list(resolution),
        "camera": camera,
        "checks": checks,
        "reference": f"tests/refs/{name}_cycles.exr",
        "cycles": {**cycles, "seeds": SEEDS, "noise_floor_seed": FLOOR_SEED, "noise_floor_samples": FLOOR_SPP},
    }


# --- Scenes ---------------------------------------------------------------------------------------------------------

def build_textured_room():
    name, resolution = "textured_room", (96, 64)
    cycles = bs.cycles_settings(samples=SAMPLES, max_bounces=6)
    scene = bs.new_scene(resolution, cycles)
    bs.set_world(scene, (0.0, 0.0, 0.0), 0.0)

    # floor: generated tiles, sRGB, Linear, tiled 3 x 3 by a Mapping node; roughness 0.5
    floor_mat, tree, bsdf = principled("TiledFloor")
    tex = image_node(tree, packed_image("floor_tiles", tile_image(), "sRGB"), 'Linear', uv_scale=3.0)
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.5

    # back wall: Checker colours mixed by Noise, roughness from Voronoi distance through Map Range
    wall_mat, tree, bsdf = principled("ProceduralWall")
    nodes, links = tree.nodes, tree.links
    coord = nodes.new("ShaderNodeTexCoord")
    checker = nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 4.0
    checker.inputs["Color1"].default_value = (0.70, 0.68, 0.55, 1.0)
    checker.inputs["Color2"].default_value = (0.35, 0.45, 0.60, 1.0)
    noise = nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 3.0
    noise.inputs["Detail"].default_value = 3.0
    mix = nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type = 'RGBA', 'MULTIPLY'
    voronoi = nodes.new("ShaderNodeTexVoronoi")
    voronoi.inputs["Scale"].default_value = 5.0
    map_range = nodes.new("ShaderNodeMapRange")
    map_range.inputs["To Min"].default_value, map_range.inputs["To Max"].default_value = 0.25, 0.9
    for tex_node in (checker, noise, voronoi):
        links.new(coord.outputs["Object"], tex_node.inputs["Vector"])
    links.new(noise.outputs["Fac"], mix.inputs["Factor"])
    links.new(checker.outputs["Color"], mix.inputs["A"])
    mix.inputs["B"].default_value = (0.4, 0.3, 0.2, 1.0)
    links.new(mix.outputs["Result"], bsdf.inputs["Base Color"])
    links.new(voronoi.outputs["Distance"], map_range.inputs["Value"])
    links.new(map_range.outputs["Result"], bsdf.inputs["Roughness"])

    white = bs.diffuse_material("White", (0.75, 0.75, 0.75))
    red = bs.diffuse_material("Red", (0.6, 0.12, 0.08))
    # room x in [-1.5, 1.5], y in [-1, 1.5], z in [0, 2], open at y = -1
    uv_mesh_object(scene, "Floor", *bs.quad((0, 0.25, 0), (1.5, 0, 0), (0, 1.25, 0)), QUAD_UV, floor_mat)
    uv_mesh_object(scene, "BackWall", *bs.quad((0, 1.5, 1), (1.5, 0, 0), (0, 0, 1)), QUAD_UV, wall_mat)
    bs.mesh_object(scene, "Ceiling", *bs.quad((0, 0.25, 2), (0, 1.25, 0), (1.5, 0, 0)), white)
    bs.mesh_object(scene, "LeftWall", *bs.quad((-1.5, 0.25, 1), (0, 1.25, 0), (0, 0, 1)), red)
    bs.mesh_object(scene, "RightWall", *bs.quad((1.5, 0.25, 1), (0, 0, 1), (0, 1.25, 0)), white)

    # vertex-coloured cube: a byte Color Attribute in the corner domain (each face corner its own colour)
    cube_mat, tree, bsdf = principled("VertexColour")
    attr_node = tree.nodes.new("ShaderNodeVertexColor")
    attr_node.layer_name = "Col"
    tree.links.new(attr_node.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.6
    cube = bs.mesh_object(scene, "ColourCube", *bs.box((0.7, 0.7, 0.7)), cube_mat, location=(0.45, 0.55, 0.35),
                          rotation_z_deg=-25.0)
    attr = cube.data.color_attributes.new("Col", 'BYTE_COLOR', 'CORNER')
    corners = np.arange(len(attr.data))
    colours = np.stack([0.5 + 0.45 * np.sin(1.7 * corners), 0.5 + 0.45 * np.sin(2.3 * corners + 1.0),
                        0.5 + 0.45 * np.sin(3.1 * corners + 2.0), np.ones(len(corners))], axis=-1)
    attr.data.foreach_set("color", colours.astype(np.float32).ravel())   # linear values, stored as sRGB bytes
    cube.data.color_attributes.active_color = attr
    cube.data.color_attributes.render_color_index = 0

    area_light(scene, "Area", (0.0, 0.3, 1.95), (0.0, 0.0, 0.0), 0.8, 80.0)
    camera = bs.camera_looking_plus_y(scene, (0.0, -3.3, 1.0), 50.0)
    bs.save(name, base_sidecar(
        name, "A room (open front) with an image-textured floor (generated 64 x 64 sRGB tiles, Linear, tiled 3 x 3 "
              "by a Mapping node, Principled roughness 0.5), a procedural back wall (Checker x Noise into Base "
              "Color, Voronoi distance through Map Range into Roughness, Object coordinates), a cube coloured by a "
              "corner-domain byte Color Attribute, diffuse side walls and ceiling, one 80 W area light.",
        resolution, camera, cycles,
        {"negative_control": {"material": "TiledFloor", "unlink": "Base Color",
                              "note": "the floor's image unlinked: the socket's default grey"}}))


def build_normal_mapped():
    name, resolution = "normal_mapped", (64, 64)
    cycles = bs.cycles_settings(samples=SAMPLES, max_bounces=4)
    scene = bs.new_scene(resolution, cycles)
    bs.set_world(scene, (0.12, 0.15, 0.22), 1.0)

    sphere_mat, tree, bsdf = principled("NormalMappedSphere")
    bsdf.inputs["Base Color"].default_value = (0.8, 0.55, 0.3, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.35
    tex = image_node(tree, packed_image("sphere_normals", sphere_normal_image(), "Non-Color"), 'Linear')
    nmap = tree.nodes.new("ShaderNodeNormalMap")
    nmap.space, nmap.uv_map = 'TANGENT', "UVMap"
    nmap.inputs["Strength"].default_value = 1.0
    tree.links.new(tex.outputs["Color"], nmap.inputs["Color"])
    tree.links.new(nmap.outputs["Normal"], bsdf.inputs["Normal"])
    bs.smooth_sphere(scene, "Sphere", (0.0, 0.0, 0.6), 0.6, sphere_mat)

    plane_mat, tree, bsdf = principled("BumpedPlane")
    bsdf.inputs["Base Color"].default_value = (0.55, 0.6, 0.65, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.45
    nodes, links = tree.nodes, tree.links
    tex = image_node(tree, packed_image("plane_normals", plane_normal_image(), "Non-Color"), 'Linear', uv_scale=4.0)
    nmap = nodes.new("ShaderNodeNormalMap")
    nmap.space, nmap.uv_map = 'TANGENT', "UVMap"
    wave = nodes.new("ShaderNodeTexWave")
    wave.wave_type, wave.bands_direction = 'BANDS', 'DIAGONAL'
    wave.inputs["Scale"].default_value = 2.0
    wave.inputs["Distortion"].default_value = 0.0
    coord = nodes.new("ShaderNodeTexCoord")
    bump = nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = 0.6
    bump.inputs["Distance"].default_value = 0.05
    links.new(tex.outputs["Color"], nmap.inputs["Color"])
    links.new(coord.outputs["Object"], wave.inputs["Vector"])
    links.new(wave.outputs["Fac"], bump.inputs["Height"])
    links.new(nmap.outputs["Normal"], bump.inputs["Normal"])
    links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    uv_mesh_object(scene, "Plane", *bs.quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), QUAD_UV, plane_mat)

    sun = bpy.data.lights.new("Sun", 'SUN')
    sun.energy, sun.angle = 3.0, math.radians(5.0)
    sun_obj = bpy.data.objects.new("Sun", sun)
    sun_obj.location = (0.0, 0.0, 3.0)
    sun_obj.rotation_euler = (math.radians(45.0), 0.0, math.radians(-35.0))
    scene.collection.objects.link(sun_obj)
    camera = bs.camera_looking_plus_y(scene, (0.0, -3.0, 1.4), 40.0)
    bpy.data.objects["Camera"].rotation_euler = (math.radians(75.0), 0.0, 0.0)
    tilt = math.radians(75.0)
    camera.update(forward=[0.0, math.sin(tilt), -math.cos(tilt)], up=[0.0, math.cos(tilt), math.sin(tilt)],
                  rotation_euler_deg=[75.0, 0.0, 0.0])
    bs.save(name, base_sidecar(
        name, "A smooth UV sphere (48 x 24) with a tangent-space normal map (generated 128 x 64 Non-Color image, "
              "Linear, MikkTSpace tangents of UVMap) and a 4 x 4 m plane whose tiled normal map (4 x 4 by a Mapping "
              "node) feeds a Bump node driven by a diagonal Wave texture; Principled (roughness 0.35 and 0.45), "
              "lit by a 3 W/m^2 sun and a blue-grey world.",
        resolution, camera, cycles,
        {"negative_control": {"material": "NormalMappedSphere", "unlink": "Normal",
                              "also": {"material": "BumpedPlane", "unlink": "Normal"},
                              "note": "the normal maps and the bump unlinked: the interpolated normal"}}))


def build_alpha_leaves():
    name, resolution = "alpha_leaves", (64, 64)
    cycles = bs.cycles_settings(samples=SAMPLES, max_bounces=4)
    scene = bs.new_scene(resolution, cycles)
    bs.set_world(scene, (0.05, 0.05, 0.05), 1.0)

    leaf_mat, tree, bsdf = principled("Leaf")
    tex = image_node(tree, packed_image("leaf", leaf_image(), "sRGB"), 'Linear')
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    tree.links.new(tex.outputs["Alpha"], bsdf.inputs["Alpha"])
    bsdf.inputs["Roughness"].default_value = 0.5
    backdrop = bs.diffuse_material("Backdrop", (0.7, 0.68, 0.62))
    bs.mesh_object(scene, "Backdrop", *bs.quad((0, 1.0, 1.0), (1.5, 0, 0), (0, 0, 1.5)), backdrop)
    bs.mesh_object(scene, "Ground", *bs.quad((0, 0.0, 0.0), (1.5, 0, 0), (0, 1.0, 0)), backdrop)
    # leaves: 0.8 x 1.0 m quads in x-z facing the camera (-Y), at different depths, tilted
    leaf_quad = bs.quad((0, 0, 0), (0.4, 0, 0), (0, 0, 0.5))
    uvs = QUAD_UV                                          # x cross z = -Y: the leaves face the camera
    for i, (loc, rot) in enumerate([((-0.45, 0.2, 0.9), (0.0, math.radians(20), 0.0)),
                                    ((0.35, 0.45, 1.05), (math.radians(10), math.radians(-35), 0.0)),
                                    ((0.05, -0.1, 0.6), (math.radians(-15), math.radians(80), 0.0))]):
        uv_mesh_object(scene, f"Leaf{i}", *leaf_quad, uvs, leaf_mat, location=loc, rotation=rot)
    area_light(scene, "Area", (-0.8, -1.6, 2.4), (math.radians(45.0), 0.0, math.radians(-25.0)), 0.6, 150.0)
    camera = bs.camera_looking_plus_y(scene, (0.0, -3.0, 0.95), 42.0)
    bs.save(name, base_sidecar(
        name, "Three leaf quads whose Principled Base Color and Alpha come from a generated 64 x 64 sRGB leaf "
              "image (alpha 0/1, straight, Linear filtering) in front of a diffuse backdrop and ground, lit by a "
              "150 W area light: the backdrop shows through the cut-outs and the leaves' shadows have leaf "
              "shapes.",
        resolution, camera, cycles,
        {"negative_control": {"material": "Leaf", "unlink": "Alpha",
                              "note": "the alpha unlinked: opaque quads"}}))


SCENES = {"textured_room": build_textured_room, "normal_mapped": build_normal_mapped,
          "alpha_leaves": build_alpha_leaves}

if __name__ == "__main__":
    for scene_name in sys.argv[1:] or list(SCENES):
        SCENES[scene_name]()
    bs.addon_loader.exit_process(0)
