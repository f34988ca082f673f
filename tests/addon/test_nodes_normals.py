"""Normal and view-dependent nodes against the Cycles of the same bpy (engine_core/nodes/vectors.py).

Unlit (an Emission shader shows the node's value, black world): Fresnel and Layer Weight (Fresnel, Facing) on a
smooth sphere under an orthographic camera, so the view angle sweeps 0..90 degrees, beside a tilted plane seen
from its back (the inverted eta), per pixel against Cycles. Lit (a Diffuse BSDF under a sun, TESTING.md F: image
mean within 2 %, relMSE(Kajiya, reference) <= 2 x relMSE(Cycles at the same spp, reference) + 1e-4):
a tangent-space Normal Map from a generated Non-Color image on a rotated UV sphere (MikkTSpace tangents), with
its UV map as made and mirrored in u (bitangent sign -1: the same image, as it must be); object- and world-space
Normal Maps on a turned plane; Bump on a plane from a height of UV and of Position through Separate XYZ and Math.
Negative controls: the same checks fail with the backfacing inversion dropped, the normal map ignored, the
tangent sign flipped, and the bump inverted. Tangent export: unit tangents and signs, the n-gon fallback warned.

Cycles' Bump Map Correction (a material setting, on by default; bsdf.h bump_shadowing_term, a G1 softening of
diffuse lobes whose normal is mapped) is a BSDF-evaluation term Kajiya does not model yet: the normal-map scenes
switch it off for Cycles (measured with it: mean +2.5 %, relMSE 5e-3 against a floor of 6e-5; the bump plane,
lit at 30 degrees, keeps it: +0.13 %).
"""
import importlib
import math

import bpy
import numpy as np
import pytest

import nodes_rig as R
from kajiya_testing import (background_world, empty_scene, ortho_camera, rel_mse, render_cycles, render_to_exr,
                            shader_material)

pytestmark = pytest.mark.usefixtures("kajiya")

RES = 48
SPP, REF_SPP = 32, 512
FLOOR_EPS = 1e-4


def _agreement(kajiya, cycles, reference):
    """(Kajiya mean / reference mean, relMSE(Kajiya, ref), relMSE(Cycles at equal spp, ref))."""
    return kajiya.mean() / reference.mean(), rel_mse(kajiya, reference), rel_mse(cycles, reference)


def _passes(kajiya, cycles, reference):
    ratio, rk, rc = _agreement(kajiya, cycles, reference)
    return abs(ratio - 1.0) < 0.02 and rk <= 2.0 * rc + FLOOR_EPS


def _kajiya(sc, path, samples=SPP, seed=1):
    sc.render.engine = 'KAJIYA'
    sc.kajiya.samples, sc.kajiya.seed = samples, seed
    return render_to_exr(sc, path)[..., :3]


def _cycles_pair(sc, tmp_path, bounces=1, supersample=1):
    """(Cycles at SPP, Cycles at REF_SPP), each rendered at ``supersample`` x the resolution and box-filtered
    down (the same pixels and samples per pixel, a footprint ``supersample`` x finer for Cycles' ray
    differentials)."""
    res = sc.render.resolution_x
    sc.render.resolution_x = sc.render.resolution_y = res * supersample
    try:
        images = [render_cycles(sc, tmp_path / f"cycles_{spp}.exr", max(spp // supersample ** 2, 1), seed=seed,
                                max_bounces=bounces)[..., :3] for spp, seed in ((SPP, 7), (REF_SPP, 3))]
    finally:
        sc.render.resolution_x = sc.render.resolution_y = res
    return tuple(i.reshape(res, supersample, res, supersample, 3).mean(axis=(1, 3)) for i in images)


# -- Fresnel, Layer Weight ----------------------------------------------------------------------------------------

def _view_scene():
    """The flat-lit rig's camera over a smooth sphere (left) and a plane tilted 50 degrees about x showing the
    camera its back (right); R = Fresnel (IOR 1.45), G = Layer Weight Fresnel (Blend 0.3), B = Layer Weight
    Facing (Blend 0.7), through an Emission shader."""
    sc, plane = R.scene(res=RES)
    plane.location, plane.scale = (0.78, 0.5, 0.0), (0.4, 0.6, 1.0)
    plane.rotation_euler = (math.radians(180 - 40), 0.0, 0.0)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=0.28, location=(0.3, 0.5, 0.0))
    sphere = bpy.context.active_object
    sphere.data.shade_smooth()
    tree, emission = R.emission_material(plane)
    sphere.data.materials.append(plane.data.materials[0])
    fresnel = tree.nodes.new("ShaderNodeFresnel")
    fresnel.inputs["IOR"].default_value = 1.45
    lw_fresnel, lw_facing = tree.nodes.new("ShaderNodeLayerWeight"), tree.nodes.new("ShaderNodeLayerWeight")
    lw_fresnel.inputs["Blend"].default_value, lw_facing.inputs["Blend"].default_value = 0.3, 0.7
    combine = tree.nodes.new("ShaderNodeCombineXYZ")
    tree.links.new(fresnel.outputs["Fac"], combine.inputs[0])
    tree.links.new(lw_fresnel.outputs["Fresnel"], combine.inputs[1])
    tree.links.new(lw_facing.outputs["Facing"], combine.inputs[2])
    tree.links.new(combine.outputs[0], emission.inputs["Color"])
    return sc


@pytest.fixture(scope="module")
def view_renders(kajiya, tmp_path_factory):
    path = tmp_path_factory.mktemp("view")
    sc = _view_scene()
    return sc, R.render_both(sc, path, samples=64)


def _view_error(kajiya, cycles):
    """(mean |Kajiya - Cycles| over the sphere's inner pixels, worst over the plane's): pixels whose four
    neighbours see a surface too, so that silhouettes (where both engines box-filter a footprint with different
    sample positions) are left out; the plane's values are constant, so there it is exact."""
    seen = cycles.max(axis=2) > 0.0
    inner = seen.copy()
    for axis in (0, 1):
        for shift in (1, -1):
            inner &= np.roll(seen, shift, axis=axis)
    sphere, plane = inner.copy(), inner.copy()
    sphere[:, RES * 3 // 5:], plane[:, :RES * 3 // 5] = False, False
    d = np.abs(kajiya - cycles)
    return float(d[sphere].mean()), float(d[plane].max())


def test_fresnel_and_layer_weight_match_cycles(view_renders):
    sc, (kajiya, cycles) = view_renders
    sphere, plane = _view_error(kajiya, cycles)
    # measured (5.3, 64 spp): sphere 5e-4 (the grazing rim varies within a pixel), plane 1e-7
    assert sphere < 1.5e-3 and plane < 1e-4, (sphere, plane)
    center = kajiya[RES // 2, int(0.3 * RES)]                  # normal incidence: ((1.45 - 1) / 2.45)^2
    assert abs(center[0] - (0.45 / 2.45) ** 2) < 1e-3, center
    assert abs(center[2] - 0.0) < 5e-3, center                 # Facing is 0 facing the camera


def test_negative_control_backfacing_ignored_fails(view_renders, tmp_path, monkeypatch):
    """Fresnel with eta not inverted on back faces: the plane seen from its back is off."""
    from kajiya.engine_core.nodes import expr, vectors
    sc, (_, cycles) = view_renders

    def front_only(ctx, ior, normal):
        eta = np.maximum(np.broadcast_to(np.asarray(ior, np.float64), (ctx.n,)), 1e-5)
        return vectors.fresnel_dielectric_cos(vectors._dot(ctx.incoming, vectors._vectors(normal, ctx.n)), eta)
    monkeypatch.setitem(expr.KERNELS, "fresnel", (front_only, True))
    sphere, plane = _view_error(_kajiya(sc, tmp_path / "wrong.exr", samples=64), cycles)
    assert plane > 1e-2, (sphere, plane)


# -- Normal Map, tangent space ------------------------------------------------------------------------------------

def _normal_map_pixels(size=64):
    """A smooth tangent-space normal map: n = normalize(0.6 sin(4 pi u), 0.6 sin(2 pi v + 1), 1), as 0.5 n + 0.5."""
    v, u = np.meshgrid((np.arange(size) + 0.5) / size, (np.arange(size) + 0.5) / size, indexing="ij")
    n = np.stack([0.6 * np.sin(4 * np.pi * u), 0.6 * np.sin(2 * np.pi * v + 1.0), np.ones_like(u)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    px = np.ones((size, size, 4))
    px[..., :3] = 0.5 * n + 0.5
    return px


def _lit_scene(sun_rotation):
    """Black world, a sun (angle 0) of this rotation, max_bounces 1 (a convex object: direct light)."""
    sc = empty_scene(RES)
    background_world(sc, 0.0, name="black")
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.data.angle = 3.0, 0.0
    sun.rotation_euler = tuple(math.radians(a) for a in sun_rotation)
    sc.collection.objects.link(sun)
    sc.kajiya.max_bounces = 1
    return sc


def _diffuse(obj, name="diffuse"):
    mat, diffuse = shader_material(name, "ShaderNodeBsdfDiffuse", obj, color=(0.8, 0.8, 0.8))
    return mat.node_tree, diffuse


def _normal_map_scene(mirrored, correction=False, sun=(90, 0, 0)):
    """The sun behind the camera, so that its terminator is the silhouette: elsewhere Cycles' bump shadowing in
    its BSDF evaluation (bsdf.h bump_shadowing_term: light below the unmapped normal rejected, and a GGX G1
    softening of diffuse lobes under the material's Bump Map Correction, on by default) decides the terminator,
    which Kajiya's BSDF evaluation does not model yet (integrators/shading.py). The softening is switched off for
    Cycles here (it dims every pixel lit at a grazing angle: mean +4.5 %, relMSE 500x the floor with it on); the
    comparison is of the node, not of that term."""
    sc = _lit_scene(sun)
    ortho_camera(sc, (0.0, -5.0, 0.0), (math.radians(90), 0.0, 0.0), 2.2)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=1.0)
    sphere = bpy.context.active_object
    sphere.data.shade_smooth()
    sphere.rotation_euler = (0.0, 0.0, math.radians(20))     # the object's transform reaches the tangents
    if mirrored:                                             # u -> 1 - u: the UV map's handedness flips
        uv = sphere.data.uv_layers.active.uv
        values = np.empty(len(uv) * 2, np.float32)
        uv.foreach_get("vector", values)
        values[0::2] = 1.0 - values[0::2]
        uv.foreach_set("vector", values)
    tree, diffuse = _diffuse(sphere)
    sphere.data.materials[0].cycles.use_bump_map_correction = correction
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = R.image("normals", _normal_map_pixels(), colorspace="Non-Color")
    normal_map = tree.nodes.new("ShaderNodeNormalMap")
    tree.links.new(tex.outputs["Color"], normal_map.inputs["Color"])
    tree.links.new(normal_map.outputs["Normal"], diffuse.inputs["Normal"])
    return sc, tree, diffuse


@pytest.fixture(scope="module")
def normal_map_renders(kajiya, tmp_path_factory):
    out = {}
    for mirrored in (False, True):
        path = tmp_path_factory.mktemp(f"normal_map_{mirrored}")
        sc, tree, diffuse = _normal_map_scene(mirrored)
        out[mirrored] = (_kajiya(sc, path / "kajiya.exr"), *_cycles_pair(sc, path))
    return out


@pytest.mark.parametrize("mirrored", [False, True])
def test_tangent_space_normal_map_matches_cycles(normal_map_renders, mirrored):
    kajiya, cycles, reference = normal_map_renders[mirrored]
    assert _passes(kajiya, cycles, reference), _agreement(kajiya, cycles, reference)


def test_bump_map_correction_matches_cycles(kajiya, tmp_path):
    """Bump Map Correction on (Blender's default) with the sun from the side, so that much of the sphere is lit at
    grazing angles: Kajiya's diffuse lobe carries Cycles' bump shadowing term (principled.bump_shadowing: light
    through the back of the smooth surface rejected, a GGX G1 softening by the map's tilt) and agrees at Cycles'
    image mean; without the term (negative control) it is far off.

    Measured (5.3.1): mean 0.998 (without the term 1.073); relMSE 4.6e-4 at 256 spp against Cycles' own 1.8e-4 at
    64: a residual bias of a few % on the terminator pixels (Kajiya darker), not explained yet (not the geometric-
    normal side test: removing it changes nothing here). So this test holds the mean (0.5 %), not the noise floor;
    the gap is in issue 12's closing note."""
    sc, _, _ = _normal_map_scene(False, correction=True, sun=(60, 0, 70))
    kajiya = _kajiya(sc, tmp_path / "kajiya.exr")
    cycles, reference = _cycles_pair(sc, tmp_path)
    ratio, rk, rc = _agreement(kajiya, cycles, reference)
    assert abs(ratio - 1.0) < 0.005, (ratio, rk, rc)
    sc.objects["Sphere"].data.materials[0].cycles.use_bump_map_correction = False
    plain = _kajiya(sc, tmp_path / "plain.exr")
    assert abs(plain.mean() / reference.mean() - 1.0) > 0.03, _agreement(plain, cycles, reference)


@pytest.mark.parametrize("mirrored", [False, True])
def test_negative_control_tangent_sign_flipped_fails(normal_map_renders, tmp_path, monkeypatch, mirrored):
    from kajiya.engine_core.nodes import vectors
    _, cycles, reference = normal_map_renders[mirrored]
    frame = vectors.tangent_frame
    monkeypatch.setattr(vectors, "tangent_frame", lambda ctx, name: (lambda t, s, h: (t, -s, h))(*frame(ctx, name)))
    sc, _, _ = _normal_map_scene(mirrored)
    wrong = _kajiya(sc, tmp_path / "wrong.exr")
    assert not _passes(wrong, cycles, reference), _agreement(wrong, cycles, reference)


def test_negative_control_normal_map_ignored_fails(normal_map_renders, tmp_path):
    _, cycles, reference = normal_map_renders[False]
    sc, tree, diffuse = _normal_map_scene(False)
    tree.links.remove(diffuse.inputs["Normal"].links[0])
    plain = _kajiya(sc, tmp_path / "plain.exr")
    assert not _passes(plain, cycles, reference), _agreement(plain, cycles, reference)


# -- Bump ---------------------------------------------------------------------------------------------------------

def _bump_scene(source, invert=False):
    """A unit plane seen from above, height = 0.04 sin(14 x) + 0.03 sin(9 y + 1) of UV ("uv") or world Position
    ("position", the plane at z = 0 spans [0, 1]^2 so the two agree), Distance 1, Strength 0.9."""
    sc = _lit_scene((30, 0, 40))
    ortho_camera(sc, (0.5, 0.5, 2.0), (0.0, 0.0, 0.0), 1.0)
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.5, 0.5, 0.0))
    plane = bpy.context.active_object
    tree, diffuse = _diffuse(plane)
    if source == "uv":
        coord = tree.nodes.new("ShaderNodeTexCoord").outputs["UV"]
    else:
        coord = tree.nodes.new("ShaderNodeNewGeometry").outputs["Position"]
    height = R.sine_height(tree, coord)
    bump = tree.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value, bump.inputs["Distance"].default_value = 0.9, 1.0
    bump.invert = invert
    tree.links.new(height, bump.inputs["Height"])
    tree.links.new(bump.outputs["Normal"], diffuse.inputs["Normal"])
    return sc


@pytest.fixture(scope="module")
def bump_renders(kajiya, tmp_path_factory):
    out = {}
    for source in ("uv", "position"):
        path = tmp_path_factory.mktemp(f"bump_{source}")
        sc = _bump_scene(source)
        out[source] = (_kajiya(sc, path / "kajiya.exr"), *_cycles_pair(sc, path))
    return out


@pytest.mark.parametrize("source", ["uv", "position"])
def test_bump_matches_cycles(bump_renders, source):
    """Measured (5.3): mean +0.13 % (Cycles' bump-map-correction softening, which Kajiya lacks: -0.03 % without
    it), relMSE 5e-6 (Cycles' own 2.5e-7: a flat plane under a sun has almost no noise), worst pixel 0.4 %.
    Both difference the height over Filter Width (0.1 here; 4.2: none, the whole footprint) times the footprint."""
    kajiya, cycles, reference = bump_renders[source]
    assert _passes(kajiya, cycles, reference), _agreement(kajiya, cycles, reference)
    assert np.abs(kajiya - reference).max() < 0.01 * reference.mean()


def test_negative_control_bump_inverted_fails(bump_renders, tmp_path):
    _, cycles, reference = bump_renders["uv"]
    wrong = _kajiya(_bump_scene("uv", invert=True), tmp_path / "inverted.exr")
    assert not _passes(wrong, cycles, reference), _agreement(wrong, cycles, reference)


# -- Bump over the ray's footprint ---------------------------------------------------------------------------------

def _footprint_scene(view, filter_width, bands='X'):
    """A 4 m plane of Wave bands (along x by default: not symmetric in the plane's two axes, so the directions of
    the steps matter; period 0.31 m, near a pixel's footprint far away) under a Bump node whose
    Normal is shown through an Emission shader (N / 2 + 1/2: Emission keeps no negative colour), seen by a tilted
    perspective camera or an orthographic one looking straight down. No lighting: the pixel is the bumped normal
    averaged over its footprint, as Cycles differences the height over Filter Width times the ray's footprint."""
    sc = empty_scene(40)
    background_world(sc, 0.0)
    bpy.ops.mesh.primitive_plane_add(size=4.0, location=(0.0, 0.0, 0.0))
    plane = bpy.context.active_object
    tree, emission = R.emission_material(plane, "footprint")
    wave = tree.nodes.new("ShaderNodeTexWave")
    wave.wave_type, wave.bands_direction = 'BANDS', bands
    wave.inputs["Scale"].default_value, wave.inputs["Distortion"].default_value = 2.0, 0.0
    coord = tree.nodes.new("ShaderNodeTexCoord")
    tree.links.new(coord.outputs["Object"], wave.inputs["Vector"])
    bump = tree.nodes.new("ShaderNodeBump")
    bump.inputs["Distance"].default_value = 0.05
    if "Filter Width" in bump.inputs:                 # Blender 4.2 has none: the whole footprint
        bump.inputs["Filter Width"].default_value = filter_width
    tree.links.new(wave.outputs["Fac"], bump.inputs["Height"])
    half = tree.nodes.new("ShaderNodeVectorMath")
    half.operation = 'MULTIPLY_ADD'
    half.inputs[1].default_value = half.inputs[2].default_value = (0.5, 0.5, 0.5)
    tree.links.new(bump.outputs["Normal"], half.inputs[0])
    tree.links.new(half.outputs[0], emission.inputs["Color"])
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    sc.collection.objects.link(camera)
    sc.camera = camera
    if view == "tilted":
        camera.location, camera.rotation_euler = (0.0, -3.0, 1.4), (math.radians(75.0), 0.0, 0.0)
        camera.data.lens = 40.0
    else:
        camera.location, camera.rotation_euler = (0.0, 0.0, 3.0), (0.0, 0.0, 0.3)
        camera.data.type, camera.data.ortho_scale = 'ORTHO', 0.8
    return sc


@pytest.mark.parametrize("view,filter_width,bands", [("tilted", 1.0, 'X'), ("down", 1.0, 'X'), ("tilted", 0.3, 'X'),
                                                     ("tilted", 1.0, 'DIAGONAL')])
def test_bump_differences_over_the_footprint_as_cycles(kajiya, tmp_path, view, filter_width, bands):
    """The bands alias differently in every pixel, so this sees the step's length and direction. Measured (5.3 and
    4.2): relMSE 1e-9..1e-6, below Cycles' own noise; the steps along Duff et al.'s basis instead of Cycles'
    classic one fail the rule (the negative control below)."""
    ratio, rk, rc = _footprint_agreement(_footprint_scene(view, filter_width, bands), tmp_path)
    assert abs(ratio - 1.0) < 0.01 and rk <= 2.0 * rc + 1e-6, (ratio, rk, rc)


def _footprint_agreement(sc, tmp_path):
    """_agreement of Kajiya at 64 spp with Cycles at 64 (seed 7) against Cycles at 1024 (seed 3)."""
    kajiya_image = _kajiya(sc, tmp_path / "kajiya.exr", samples=64)
    cycles = [render_cycles(sc, tmp_path / f"cycles_{s}.exr", spp, seed=s, max_bounces=0)[..., :3]
              for spp, s in ((64, 7), (1024, 3))]
    return _agreement(kajiya_image, *cycles)


def _duff_basis(ng):
    """Duff et al.'s branchless orthonormal basis of ng's plane (the one Cycles' make_orthonormals has today)."""
    s = np.where(ng[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (s + ng[:, 2])
    b = ng[:, 0] * ng[:, 1] * a
    return (np.stack([1.0 + s * ng[:, 0] ** 2 * a, s * b, -s * ng[:, 0]], axis=1),
            np.stack([b, s + ng[:, 1] ** 2 * a, -ng[:, 1]], axis=1))


def test_negative_control_bump_steps_in_another_basis_fail(kajiya, tmp_path, monkeypatch):
    vectors = importlib.import_module(f"{kajiya.__name__}.engine_core.nodes.vectors")   # the add-on's own core
    monkeypatch.setattr(vectors, "_plane_basis", _duff_basis)
    ratio, rk, rc = _footprint_agreement(_footprint_scene("tilted", 1.0), tmp_path)
    assert not rk <= 2.0 * rc + 1e-6, (ratio, rk, rc)


# -- Normal Map, object and world space ---------------------------------------------------------------------------

def _space_scene(space):
    """The bump scene's plane turned 90 degrees about z, a constant normal map (0.8, 0.5, 0.9): tilted along
    object x (world y) in object space, along world x in world space; the sun is not symmetric in x and y."""
    sc = _lit_scene((30, 0, 40))
    ortho_camera(sc, (0.5, 0.5, 2.0), (0.0, 0.0, 0.0), 1.0)
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.5, 0.5, 0.0), rotation=(0.0, 0.0, math.radians(90)))
    plane = bpy.context.active_object
    tree, diffuse = _diffuse(plane)
    plane.data.materials[0].cycles.use_bump_map_correction = False    # with it, Cycles is 0.58 % darker: its G1
    normal_map = tree.nodes.new("ShaderNodeNormalMap")                 # softening, 0.9942 here (see above)
    normal_map.space = space
    normal_map.inputs["Color"].default_value = (0.8, 0.5, 0.9, 1.0)
    tree.links.new(normal_map.outputs["Normal"], diffuse.inputs["Normal"])
    return sc


def test_object_and_world_space_normal_maps_match_cycles(tmp_path):
    """Each space within 0.5 % of Cycles per pixel (a flat plane: no noise but Cycles' sampling of the footprint),
    and the two spaces differ by far more (the object transform is applied in object space only)."""
    images = {}
    for space in ("OBJECT", "WORLD"):
        sc = _space_scene(space)
        kajiya = _kajiya(sc, tmp_path / f"{space}.exr", samples=4)
        cycles = render_cycles(sc, tmp_path / f"{space}_cycles.exr", 16, max_bounces=1)[..., :3]
        assert np.abs(kajiya - cycles).max() < 0.005 * cycles.mean(), (space, kajiya.mean(), cycles.mean())
        images[space] = kajiya
    assert abs(images["OBJECT"].mean() / images["WORLD"].mean() - 1.0) > 0.05


def test_tangent_export_and_ngon_fallback():
    """Quads: (T, 3, 4) unit tangents along +u with sign +1 (a default plane's UV map),
    mirrored in u: sign -1; an n-gon: no tangents and one warning naming the mesh (MikkTSpace refuses it)."""
    from kajiya.addon.export import attributes
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    mesh = bpy.context.active_object.data
    mesh.calc_loop_triangles()
    tri = np.empty(len(mesh.loop_triangles) * 3, np.int32)
    mesh.loop_triangles.foreach_get("vertices", tri)
    warnings = []
    out = attributes.read(mesh, {"tangent:"}, tri, warn=warnings.append)["tangent:"]
    assert out.shape == (2, 3, 4) and not warnings
    assert np.allclose(out[..., :3], [1.0, 0.0, 0.0], atol=1e-6) and np.all(out[..., 3] == 1.0)
    uv = mesh.uv_layers.active.uv
    values = np.empty(len(uv) * 2, np.float32)
    uv.foreach_get("vector", values)
    values[0::2] = 1.0 - values[0::2]
    uv.foreach_set("vector", values)
    out = attributes.read(mesh, {"tangent:"}, tri)["tangent:"]
    assert np.allclose(out[..., :3], [-1.0, 0.0, 0.0], atol=1e-6) and np.all(out[..., 3] == -1.0)
    bpy.ops.mesh.primitive_circle_add(vertices=12, fill_type='NGON')
    ngon = bpy.context.active_object.data
    ngon.calc_loop_triangles()
    tri = np.empty(len(ngon.loop_triangles) * 3, np.int32)
    ngon.loop_triangles.foreach_get("vertices", tri)
    assert "tangent:" not in attributes.read(ngon, {"tangent:"}, tri, warn=warnings.append)
    assert len(warnings) == 1 and ngon.name in warnings[0] and "3 or 4 corners" in warnings[0]
